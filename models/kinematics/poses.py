"""Pose helpers of thesis §2.2–2.3: validation, relative marker poses, yaw-pitch-roll.

Orientation o = [γ, β, α] (yaw, pitch, roll) with R = R_z(γ) R_y(β) R_x(α) [rad]. The
thesis' (2.20) gives the same three arctangents but swaps the names α and γ; here the
names follow its definition of o (§2.2).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

ORTHONORMAL_TOLERANCE = 1e-3        # max |RᵀR − I| of a measured rotation


def check_marker_poses(marker_poses: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """marker_poses (T, M, 4, 4) [m] as float64 and its mask (T, M) of seen poses.

    A pose is unseen when all 16 entries are NaN; a partly NaN, infinite or
    non-rigid pose raises ValueError.
    """
    poses = np.asarray(marker_poses, dtype=np.float64)
    if poses.ndim != 4 or poses.shape[2:] != (4, 4):
        raise ValueError(f"marker_poses: expected shape (T, M, 4, 4) [m], got {poses.shape}")
    nan = np.isnan(poses).reshape(*poses.shape[:2], 16)
    seen = ~nan.any(-1)
    partial = nan.any(-1) & ~nan.all(-1)
    if partial.any():
        t, m = np.argwhere(partial)[0]
        raise ValueError(f"marker_poses[{t}, {m}]: expected a full pose or all NaN (unseen), got a partly NaN pose")
    good = poses[seen]
    if not np.isfinite(good).all():
        raise ValueError("marker_poses: expected finite poses or NaN where unseen, got inf entries")
    rotation_error = np.abs(np.swapaxes(good[:, :3, :3], -1, -2) @ good[:, :3, :3] - np.eye(3)).max(initial=0.0)
    bottom_error = np.abs(good[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(initial=0.0)
    if rotation_error > ORTHONORMAL_TOLERANCE or bottom_error > ORTHONORMAL_TOLERANCE:
        raise ValueError("marker_poses: expected rigid transforms (orthonormal rotation, last row "
                         f"[0 0 0 1]), got deviations {rotation_error:.3g} and {bottom_error:.3g}")
    return poses, seen


def relative_poses(X_C1: np.ndarray, X_C2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """l_{M2}^{M1} (T, 3) [m] and R_{M2}^{M1} (T, 3, 3) from two marker poses in the camera (T, 4, 4)."""
    R1t = np.swapaxes(X_C1[:, :3, :3], -1, -2)
    l = np.einsum("tij,tj->ti", R1t, X_C2[:, :3, 3] - X_C1[:, :3, 3])
    return l, R1t @ X_C2[:, :3, :3]


def rotation_to_ypr(R: ArrayLike) -> np.ndarray:
    """[γ, β, α] (…, 3) [rad] of rotations R (…, 3, 3) by the arctangents of (2.20)."""
    R = np.asarray(R)
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    pitch = np.arctan2(-R[..., 2, 0], np.hypot(R[..., 2, 1], R[..., 2, 2]))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    return np.stack([yaw, pitch, roll], axis=-1)


def ypr_to_rotation(o: ArrayLike) -> np.ndarray:
    """R_z(γ) R_y(β) R_x(α) (…, 3, 3) of angles o = [γ, β, α] (…, 3) [rad]."""
    o = np.asarray(o, dtype=np.float64)
    c, s = np.cos(o), np.sin(o)
    (cg, cb, ca), (sg, sb, sa) = (c[..., 0], c[..., 1], c[..., 2]), (s[..., 0], s[..., 1], s[..., 2])
    R = np.empty(o.shape[:-1] + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -sb, cb * sa, cb * ca
    return R


def rot_z(angle: ArrayLike) -> np.ndarray:
    """R_z(angle) (…, 3, 3) [rad]."""
    angle = np.asarray(angle, dtype=np.float64)
    c, s, zero, one = np.cos(angle), np.sin(angle), np.zeros_like(angle), np.ones_like(angle)
    return np.stack([np.stack([c, -s, zero], -1), np.stack([s, c, zero], -1),
                     np.stack([zero, zero, one], -1)], -2)


def wrap_angle(angle: ArrayLike) -> np.ndarray | float:
    """mod(angle + π, 2π) − π in [−π, π): the angle residual of (2.19) [rad]."""
    return angle - 2 * np.pi * np.floor((np.asarray(angle) + np.pi) / (2 * np.pi))
