"""Test doubles for the test suite and benchmarks (pure standard library, no compiled extension)."""
