"""Benchmark commands. Each prints a table; nothing here is asserted by tests."""
