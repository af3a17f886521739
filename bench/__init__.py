"""rtcore's benchmarks (``rtcore bench``, or ``python bench/run.py``): see docs/benchmarks.md."""
