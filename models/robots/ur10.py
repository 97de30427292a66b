"""Universal Robots UR10 (CB3): published kinematics and masses, and the URDF generator.

Standard DH (UR convention), lengths in m, angles in rad:
d1 = 0.1273, a2 = -0.612, a3 = -0.5723, d4 = 0.163941, d5 = 0.1157, d6 = 0.0922;
alpha = pi/2, 0, 0, pi/2, -pi/2, 0; all theta offsets 0.

Link frames (see `dh`): link_0 is DH frame 0 (the base, z up); link_i (i = 1..6) has
its origin on joint i's axis, z along it, as in ``ur_description``. Universal Robots'
centres of mass are given in these frames; DH frame i is the URDF frame ``dh_i`` on
link_i. Each link carries one AprilTag 36h11 (tag id = link index) whose marker frame
``marker_<id>`` sits on the tag face: x right, y up, z out of the tag (OpenCV's frame).
The tags face a camera at UR10_CAMERA_POSITION when the arm is at UR10_Q_REF.
"""

import numpy as np
from numpy.typing import ArrayLike

from . import _urdf
from .camera import look_at
from .dh import DHJoint, dh_frames, link_frames, translation
from .tags import TAG_PLATE_SIZE

UR10_DH = (
    DHJoint("revolute", 0.0, 0.1273, 0.0, np.pi / 2),
    DHJoint("revolute", 0.0, 0.0, -0.612, 0.0),
    DHJoint("revolute", 0.0, 0.0, -0.5723, 0.0),
    DHJoint("revolute", 0.0, 0.163941, 0.0, np.pi / 2),
    DHJoint("revolute", 0.0, 0.1157, 0.0, -np.pi / 2),
    DHJoint("revolute", 0.0, 0.0922, 0.0, 0.0),
)
UR10_MASSES = (7.1, 12.7, 4.27, 2.0, 2.0, 0.365)                        # links 1..6 [kg]
UR10_COMS = (                                                           # in link_i [m]
    (0.021, -0.027, 0.0),
    (-0.232, 0.0, 0.158),
    (-0.3323, 0.0, 0.068),
    (0.0, -0.018, 0.007),
    (0.0, 0.018, -0.007),
    (0.0, 0.0, -0.026),
)
UR10_POSITION_LIMIT = 2 * np.pi                                         # ± [rad]
UR10_VELOCITY_LIMITS = (2.094, 2.094, 3.14, 3.14, 3.14, 3.14)           # [rad/s]
UR10_EFFORT_LIMITS = (330.0, 330.0, 150.0, 54.0, 54.0, 54.0)            # [N·m]
UR10_BASE_MASS = 4.0                                                    # [kg], welded in use
UR10_MARKER_IDS = (0, 1, 2, 3, 4, 5, 6)                                 # tag id on link_0..link_6
UR10_Q_REF = np.array([-2.83, -1.96, 1.55, 1.83, 0.89, 2.0])              # [rad]
UR10_CAMERA_TARGET = np.array([0.0, 0.0, 0.55])                         # [m], in DH frame 0
UR10_CAMERA_POSITION = UR10_CAMERA_TARGET + 2.0 * np.array(             # 2 m away [m]
    [np.cos(-0.6) * np.cos(0.3), np.sin(-0.6) * np.cos(0.3), np.sin(0.3)]
)

# Solid-cylinder approximation of each link's inertia about its centre of mass:
# (radius [m], length [m], axis in link_i). The arm and forearm are tubes along x,
# the shoulder and wrists short cylinders along their joint axis.
_INERTIA_CYLINDERS = (
    (0.08, 0.20, (0, 0, 1)),
    (0.06, 0.612, (1, 0, 0)),
    (0.045, 0.5723, (1, 0, 0)),
    (0.05, 0.12, (0, 0, 1)),
    (0.05, 0.12, (0, 0, 1)),
    (0.045, 0.045, (0, 0, 1)),
)
# Visual/collision cylinders (p0, p1, radius) [m] in link_0..link_6.
_SHAPES = (
    (((0, 0, 0), (0, 0, 0.08), 0.095),),
    (((0, 0, -0.05), (0, 0, 0.07), 0.08), ((0, 0, 0), (0, -0.22, 0), 0.08)),
    (((0, 0, 0.16), (-0.612, 0, 0.16), 0.06), ((-0.612, 0, 0.06), (-0.612, 0, 0.22), 0.065)),
    (((0, 0, 0.06), (-0.5723, 0, 0.06), 0.045),),
    (((0, 0, -0.11), (0, 0, 0.06), 0.05), ((0, 0, 0), (0, -0.06, 0), 0.045)),
    (((0, 0, -0.06), (0, 0, 0.06), 0.05), ((0, 0, 0), (0, 0.05, 0), 0.045)),
    (((0, 0, -0.045), (0, 0, 0.04), 0.045),),
)
# Marker mounts: (point on the mounting cylinder's axis [m], axis, cylinder radius [m],
# spin of the tag about its normal [rad]) in link_0..link_6.
_MARKER_MOUNTS = (
    ((0, 0, 0.04), (0, 0, 1), 0.095, 0.35),
    ((0, -0.16, 0), (0, 1, 0), 0.08, -0.6),
    ((-0.306, 0, 0.16), (1, 0, 0), 0.06, 0.9),
    ((-0.286, 0, 0.06), (1, 0, 0), 0.045, -0.3),
    ((0, 0, -0.025), (0, 0, 1), 0.05, 0.5),
    ((0, 0, 0), (0, 0, 1), 0.05, -0.8),
    ((0, 0, 0.06), (0, 0, 1), 0.045, 0.45),
)
_COLOURS = ((0.25, 0.27, 0.3, 1.0), (0.62, 0.66, 0.7, 1.0))


def dh_forward_kinematics(q: ArrayLike) -> np.ndarray:
    """DH frames 1..6 of the UR10 in its base frame at joint angles q (6,) or (T, 6) [rad].

    Returns (6, 4, 4) or (T, 6, 4, 4) homogeneous transforms [m]; index 5 is the flange
    (DH frame 6).
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (6,) or q.ndim > 2:
        raise ValueError(f"q: expected shape (6,) or (T, 6) [rad], got {q.shape}")
    frames = dh_frames(UR10_DH, q.reshape(-1, 6))
    return frames[0] if q.ndim == 1 else frames


def ur10_link_frames(q: ArrayLike) -> np.ndarray:
    """URDF link frames link_0..link_6 in the base frame at q (T, 6) [rad]: (T, 7, 4, 4)."""
    q = np.asarray(q, dtype=np.float64)
    base = np.broadcast_to(np.eye(4), (q.shape[0], 1, 4, 4))
    return np.concatenate([base, link_frames(UR10_DH, q)], axis=1)


def ur10_camera_pose() -> np.ndarray:
    """X_WC (4, 4) of a camera 2 m in front of the arm looking at it (world = DH frame 0)."""
    return look_at(UR10_CAMERA_POSITION, UR10_CAMERA_TARGET)


def ur10_marker_poses() -> np.ndarray:
    """Pose X_LM of each marker in its link frame link_0..link_6: (7, 4, 4) [m].

    Each tag stands off its mounting cylinder on the side that faces the reference camera
    at UR10_Q_REF, normal towards the camera, spun about its normal.
    """
    X_WL = ur10_link_frames(UR10_Q_REF[None])[0]
    poses = []
    for X, (point, axis, radius, spin) in zip(X_WL, _MARKER_MOUNTS):
        point, axis = np.asarray(point, dtype=np.float64), np.asarray(axis, dtype=np.float64)
        p_W = X[:3, :3] @ point + X[:3, 3]
        n = X[:3, :3].T @ (UR10_CAMERA_POSITION - p_W)
        n /= np.linalg.norm(n)
        radial = n - (n @ axis) * axis
        radial /= np.linalg.norm(radial)
        standoff = radius + 0.01 + TAG_PLATE_SIZE / 2 * abs(n @ axis)
        poses.append(_plate_frame(point + standoff * radial, n, spin))
    return np.stack(poses)


def _plate_frame(centre: np.ndarray, normal: np.ndarray, spin: float) -> np.ndarray:
    helper = np.array([0.0, 0.0, 1.0]) if abs(normal[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, normal)
    x /= np.linalg.norm(x)
    y = np.cross(normal, x)
    c, s = np.cos(spin), np.sin(spin)
    X = translation(centre)
    X[:3, :3] = np.column_stack([c * x + s * y, -s * x + c * y, normal])
    return X


def ur10_urdf_text(markers: bool = True, tag_directory: str = "tags") -> str:
    """URDF of the UR10; with `markers`, textured tags from `tag_directory` (relative to the file)."""
    marker_poses = ur10_marker_poses()
    bodies, frames = [], []
    for i in range(7):
        body = [_link_inertial(i)] + [
            _urdf.cylinder(p0, p1, r, _COLOURS[(i + k) % 2]) for k, (p0, p1, r) in enumerate(_SHAPES[i])
        ]
        if markers:
            tag = UR10_MARKER_IDS[i]
            body.append(_urdf.tag_plate(marker_poses[i], f"{tag_directory}/tag36h11_{tag}.png"))
            frames.append(_urdf.frame(f"marker_{tag}", f"link_{i}", marker_poses[i]))
        bodies.append("\n  ".join(body))
    limits = [
        (-UR10_POSITION_LIMIT, UR10_POSITION_LIMIT, v, e) for v, e in zip(UR10_VELOCITY_LIMITS, UR10_EFFORT_LIMITS)
    ]
    return _urdf.serial_chain("ur10", UR10_DH, bodies, limits, frames, _HEADER)


_HEADER = (
    "UR10 (CB3), generated by robogp.models.robots.ur10: do not edit by hand. "
    "Standard DH: d1=0.1273 a2=-0.612 a3=-0.5723 d4=0.163941 d5=0.1157 d6=0.0922 m, "
    "alpha=pi/2 0 0 pi/2 -pi/2 0 rad. link_i frames as in ur_description (origin on joint i, "
    "z along it); frames dh_i are the DH frames, marker_<id> the tag frames (x right, y up, "
    "z out). Masses 7.1 12.7 4.27 2.0 2.0 0.365 kg, centres of mass from Universal Robots; "
    "inertias approximate each link as a solid cylinder of its mass about its centre of mass "
    "(radius, length: 0.08 0.2; 0.06 0.612; 0.045 0.5723; 0.05 0.12; 0.05 0.12; 0.045 0.045 m). "
    "Limits from the UR10 data sheet: +-2pi rad; 2.094 2.094 3.14 3.14 3.14 3.14 rad/s; "
    "330 330 150 54 54 54 N m. Base link 4 kg (welded in use). "
    "Tags: AprilTag 36h11, black square 0.12 m on a 0.15 m plate."
)


def _link_inertial(i: int) -> str:
    if i == 0:
        inertia = _urdf.solid_cylinder_inertia(UR10_BASE_MASS, 0.095, 0.08, (0, 0, 1))
        return _urdf.inertial(UR10_BASE_MASS, (0, 0, 0.04), inertia)
    radius, length, axis = _INERTIA_CYLINDERS[i - 1]
    mass = UR10_MASSES[i - 1]
    return _urdf.inertial(mass, UR10_COMS[i - 1], _urdf.solid_cylinder_inertia(mass, radius, length, axis))

