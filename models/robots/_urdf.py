"""Small URDF text builders shared by the generated description files (SI units, rad)."""

from typing import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from .dh import DHJoint, dh_tip, joint_origin, translation, xyz_rpy
from .tags import TAG_PLATE_SIZE, TAG_PLATE_THICKNESS


def num(x: float) -> str:
    """A float written so that parsing it back gives the same float64."""
    return repr(float(x)) if x != 0 else "0"


def vec(v: Iterable[float]) -> str:
    return " ".join(num(x) for x in v)


def origin(X: np.ndarray) -> str:
    """``<origin>`` of a pose X (4, 4)."""
    xyz, rpy = xyz_rpy(X)
    return f'<origin xyz="{vec(xyz)}" rpy="{vec(rpy)}"/>'


def solid_cylinder_inertia(mass: float, radius: float, length: float, axis: ArrayLike) -> np.ndarray:
    """Inertia [kg·m²] about the centre of a solid cylinder along the unit vector `axis` (3, 3)."""
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    along = mass * radius**2 / 2
    across = mass * (3 * radius**2 + length**2) / 12
    return across * np.eye(3) + (along - across) * np.outer(axis, axis)


def inertial(mass: float, com: Iterable[float], inertia: ArrayLike) -> str:
    """``<inertial>`` block: mass [kg], centre of mass [m] and inertia about it [kg·m²] in the link frame."""
    I = np.asarray(inertia, dtype=np.float64)
    return (
        f'<inertial><origin xyz="{vec(com)}" rpy="0 0 0"/><mass value="{num(mass)}"/>'
        f'<inertia ixx="{num(I[0, 0])}" ixy="{num(I[0, 1])}" ixz="{num(I[0, 2])}" '
        f'iyy="{num(I[1, 1])}" iyz="{num(I[1, 2])}" izz="{num(I[2, 2])}"/></inertial>'
    )


def segment_pose(p0: ArrayLike, p1: ArrayLike) -> np.ndarray:
    """Pose whose z axis runs from p0 to p1 [m], origin at their midpoint (4, 4)."""
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    z = (p1 - p0) / np.linalg.norm(p1 - p0)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    X = translation((p0 + p1) / 2)
    X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    return X


def cylinder(p0: ArrayLike, p1: ArrayLike, radius: float, rgba: Iterable[float], collision: bool = True) -> str:
    """Visual (and collision) cylinder of `radius` [m] from p0 to p1 [m] in the link frame."""
    o = origin(segment_pose(p0, p1))
    length = num(np.linalg.norm(np.subtract(p1, p0)))
    shape = f'<geometry><cylinder radius="{num(radius)}" length="{length}"/></geometry>'
    text = f'<visual>{o}{shape}<material><color rgba="{vec(rgba)}"/></material></visual>'
    if collision:
        text += f"<collision>{o}{shape}</collision>"
    return text


def tag_plate(X_LM: np.ndarray, texture: str) -> str:
    """Thin box showing a tag texture on its +z face; X_LM is the marker frame on that face.

    Drake's VTK renderer maps the image onto the +z face with image right = +x and
    image up = +y, so the marker frame M is OpenCV's tag frame (x right, y up, z out).
    """
    X = X_LM @ translation([0.0, 0.0, -TAG_PLATE_THICKNESS / 2])
    size = vec([TAG_PLATE_SIZE, TAG_PLATE_SIZE, TAG_PLATE_THICKNESS])
    return (
        f'<visual>{origin(X)}<geometry><box size="{size}"/></geometry>'
        f'<material><color rgba="1 1 1 1"/><texture filename="{texture}"/></material></visual>'
    )


def frame(name: str, link: str, X: np.ndarray) -> str:
    """Drake's ``<frame>`` extension: a fixed frame at pose X (4, 4) on `link`."""
    xyz, rpy = xyz_rpy(X)
    return f'<frame name="{name}" link="{link}" xyz="{vec(xyz)}" rpy="{vec(rpy)}"/>'


def serial_chain(robot: str, joints: Sequence[DHJoint], bodies: Sequence[str], limits: Sequence[Sequence[float]],
                 frames: Sequence[str] = (), header: str = "") -> str:
    """URDF of a DH chain: links link_0..link_n, joints joint_1..joint_n (each with an
    actuator whose effort limit is the joint's), DH frames dh_0..dh_n.

    `bodies` holds the inner XML of each of the n + 1 links; `limits` one
    (lower, upper, velocity, effort) per joint [rad or m, rad/s or m/s, N·m or N];
    `frames` extra ``<frame>`` lines.
    """
    parts = ['<?xml version="1.0"?>']
    if header:
        parts.append(f"<!-- {header} -->")
    parts.append(f'<robot name="{robot}">')
    parents = (None,) + tuple(joints)
    for i, body in enumerate(bodies):
        parts.append(f'<link name="link_{i}">\n  {body}\n</link>')
        if i > 0:
            parts.append(_joint(i, parents[i - 1], joints[i - 1], limits[i - 1]))
            parts.append(_transmission(i))
        parts.append(frame(f"dh_{i}", f"link_{i}", np.eye(4) if i == 0 else dh_tip(joints[i - 1])))
    parts.extend(frames)
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def _joint(i: int, parent: DHJoint | None, joint: DHJoint, limit: Sequence[float]) -> str:
    lower, upper, velocity, effort = limit
    return (
        f'<joint name="joint_{i}" type="{joint.kind}"><parent link="link_{i - 1}"/><child link="link_{i}"/>'
        f'{origin(joint_origin(parent, joint))}<axis xyz="0 0 1"/>'
        f'<limit lower="{num(lower)}" upper="{num(upper)}" velocity="{num(velocity)}" effort="{num(effort)}"/>'
        "</joint>"
    )


def _transmission(i: int) -> str:
    return (
        f'<transmission name="transmission_{i}"><type>transmission_interface/SimpleTransmission</type>'
        f'<joint name="joint_{i}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>'
        f'<actuator name="actuator_{i}"/></transmission>'
    )
