"""The bench runners of ``robogp bench``, one module a bench with its figures beside it,
the harness that writes their JSON, the Monte Carlo runner and ``robogp report``."""
