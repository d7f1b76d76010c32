"""The evaluation harness, the episode record, its summary and scores, and the parallel runner."""
