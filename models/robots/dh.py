"""Standard Denavit–Hartenberg chains: batched numpy forward kinematics and URDF joint origins.

A joint i carries the standard DH transform
``A_i(q) = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, with ``theta_i += q_i`` for a
revolute joint and ``d_i += q_i`` for a prismatic one, so DH frame i is
``X_0i = A_1 ... A_i`` in DH frame 0 (the base).

URDF needs each joint's axis through its child link's origin, so the link frames used by
our description files (and by Universal Robots' ``ur_description``) are
``L_i = X_0(i-1) Rz(theta_i) Tz(d_i) [joint motion]``: origin on joint i's axis, z along
it; DH frame i is then the fixed frame ``L_i Tx(a_i) Rx(alpha_i)``.
Lengths in m, angles in rad.
"""

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

JOINT_KINDS = ("revolute", "prismatic")


@dataclass(frozen=True)
class DHJoint:
    """One joint of a standard DH chain: its kind and the offsets theta [rad], d [m], a [m], alpha [rad]."""

    kind: str
    theta: float
    d: float
    a: float
    alpha: float

    def __post_init__(self) -> None:
        if self.kind not in JOINT_KINDS:
            raise ValueError(f"DHJoint.kind: expected one of {JOINT_KINDS}, got {self.kind!r}")


def rot_x(angle: ArrayLike) -> np.ndarray:
    """Homogeneous rotations about x for an array of angles [rad]: shape (..., 4, 4)."""
    return _rotation(np.asarray(angle, dtype=np.float64), 1, 2)


def rot_z(angle: ArrayLike) -> np.ndarray:
    """Homogeneous rotations about z for an array of angles [rad]: shape (..., 4, 4)."""
    return _rotation(np.asarray(angle, dtype=np.float64), 0, 1)


def _rotation(angle: np.ndarray, i: int, j: int) -> np.ndarray:
    T = np.broadcast_to(np.eye(4), angle.shape + (4, 4)).copy()
    c, s = np.cos(angle), np.sin(angle)
    T[..., i, i], T[..., i, j], T[..., j, i], T[..., j, j] = c, -s, s, c
    return T


def translation(p: ArrayLike) -> np.ndarray:
    """Homogeneous translations by an array of vectors [m] of shape (..., 3): shape (..., 4, 4)."""
    p = np.asarray(p, dtype=np.float64)
    T = np.broadcast_to(np.eye(4), p.shape[:-1] + (4, 4)).copy()
    T[..., :3, 3] = p
    return T


def along_z(length: ArrayLike) -> np.ndarray:
    """Homogeneous translations along z by an array of lengths [m]: shape (..., 4, 4)."""
    length = np.asarray(length, dtype=np.float64)
    return translation(np.stack([np.zeros_like(length), np.zeros_like(length), length], axis=-1))


def joint_motion(joint: DHJoint, q: ArrayLike) -> np.ndarray:
    """Motion of `joint` at positions q (T,) [rad or m]: Rz(q) or Tz(q), shape (T, 4, 4)."""
    return rot_z(q) if joint.kind == "revolute" else along_z(q)


def link_origin(joint: DHJoint) -> np.ndarray:
    """Fixed part ``Rz(theta) Tz(d)`` placing link frame L_i on DH frame i-1 (4, 4)."""
    return rot_z(joint.theta) @ along_z(joint.d)


def dh_tip(joint: DHJoint) -> np.ndarray:
    """Fixed part ``Tx(a) Rx(alpha)`` from link frame L_i to DH frame i (4, 4)."""
    return translation([joint.a, 0.0, 0.0]) @ rot_x(joint.alpha)


def joint_origin(parent: DHJoint | None, joint: DHJoint) -> np.ndarray:
    """Pose of `joint`'s zero-position frame in its parent link frame (4, 4); None for the base."""
    tip = np.eye(4) if parent is None else dh_tip(parent)
    return tip @ link_origin(joint)


def link_frames(joints: Sequence[DHJoint], q: ArrayLike) -> np.ndarray:
    """Link frames L_1..L_n in DH frame 0 at positions q (T, n): shape (T, n, 4, 4)."""
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != len(joints):
        raise ValueError(f"q: expected shape (T, {len(joints)}), got {q.shape}")
    X = np.broadcast_to(np.eye(4), (q.shape[0], 4, 4))
    frames, parent = [], None
    for i, joint in enumerate(joints):
        X = X @ joint_origin(parent, joint) @ joint_motion(joint, q[:, i])
        frames.append(X)
        parent = joint
    return np.stack(frames, axis=1) if frames else np.zeros((q.shape[0], 0, 4, 4))


def dh_frames(joints: Sequence[DHJoint], q: ArrayLike) -> np.ndarray:
    """DH frames 1..n in DH frame 0 at positions q (T, n): shape (T, n, 4, 4)."""
    tips = np.stack([dh_tip(j) for j in joints]) if joints else np.zeros((0, 4, 4))
    return link_frames(joints, q) @ tips


def xyz_rpy(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation [m] and roll-pitch-yaw [rad] (URDF convention R = Rz Ry Rx) of a pose X (4, 4)."""
    R = X[:3, :3]
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if np.hypot(R[0, 0], R[1, 0]) < 1e-12:                     # gimbal lock: put all yaw in roll
        return X[:3, 3].copy(), np.array([np.arctan2(-R[1, 2], R[1, 1]), pitch, 0.0])
    roll = np.arctan2(R[2, 1], R[2, 2])
    yaw = np.arctan2(R[1, 0], R[0, 0])
    return X[:3, 3].copy(), np.array([roll, pitch, yaw])
