"""Benchmark commands: each prints a table (median of several runs, GL_RENDERER named)."""
