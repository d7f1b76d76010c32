"""Scripted agents: the paper's procedures and stronger scripted explorers."""
