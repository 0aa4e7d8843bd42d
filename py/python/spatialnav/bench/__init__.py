"""Benchmarks that print a table, each with a reference implementation measured in the same run.

- :mod:`spatialnav.bench.discrete`: graph-only agent-steps per second on R2R val_unseen against a
  networkx reference (``spatialnav bench discrete [--json]``).
"""
