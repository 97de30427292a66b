"""What we know about a robot: GP models, kernels and the math of each algorithm (no Drake systems)."""
