"""Camera poses in Drake's (and OpenCV's) camera frame convention: +z optical axis, +x right, +y down."""

import numpy as np
from numpy.typing import ArrayLike

from .dh import translation


def look_at(p_camera: ArrayLike, p_target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> np.ndarray:
    """Pose X_WC (4, 4) of a camera at p_camera [m] whose optical axis points at p_target [m].

    The image's up direction is as close to `up` as possible; `up` must not be parallel to
    the optical axis.
    """
    p_camera = np.asarray(p_camera, dtype=np.float64)
    z = np.asarray(p_target, dtype=np.float64) - p_camera
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise ValueError(f"up: expected a direction not parallel to the optical axis {z}, got {up}")
    x /= np.linalg.norm(x)
    X = translation(p_camera)
    X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    return X
