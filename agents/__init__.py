"""The shipped policies and the shield at the root; evaluation/ and training/ (imports nothing
heavy at load time)."""
