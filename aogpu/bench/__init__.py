"""Benchmarks (``aogpu bench ...``) and the baselines they compare against. Each prints a
table (median of several runs, GL_RENDERER named); nothing here is asserted by tests."""
