"""Benchmarks of the rabbit toolkit (make bench); not part of the test suite."""
