"""Argument checks shared at the boundary of the models (numpy only)."""

import numpy as np


def check_seed(seed: object) -> int:
    """`seed` as an int; ValueError for anything else (a float, a str, None, a bool)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed: expected an int, got {seed!r} ({type(seed).__name__})")
    return int(seed)
