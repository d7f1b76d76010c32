"""Agents, the evaluation harness and the command line (imports nothing heavy at load time)."""
