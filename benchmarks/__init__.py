"""Benchmarks (``make bench``): ``python benchmarks/run_all.py [names]``, see run_all."""
