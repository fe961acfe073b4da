"""Benchmarks (``aogpu bench ...``) and the baselines they compare against."""
