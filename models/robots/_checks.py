"""Argument checks at the boundary of the robot generators."""

import numpy as np


def require_seed(seed):
    """Return `seed` as an int; raise ValueError unless it is an int (bool excluded)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed: expected an int, got {type(seed).__name__} {seed!r}")
    return int(seed)
