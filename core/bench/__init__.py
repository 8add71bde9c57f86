"""Benchmarks that ship with the library, run by `tcopt bench` (they need core alone).

The benchmarks of the service and the comparisons behind results/benchmarks.md, which need a
checkout, running servers or the tests' helpers, stay in the repository's bench/ folder.
"""
