"""Benchmarks that print figures (`myolink bench ...`)."""
