"""Random serial chains with one marker a link, for the Monte Carlo study of thesis §2.6.1.

`random_chain(n_links, seed)` draws joint types, standard DH offsets, marker attachments
and a camera pose; the returned `RandomChain` holds the URDF (for
``Parser.AddModelsFromString``), the ground-truth structure, and a batched numpy forward
kinematics giving every marker's pose in the camera frame. Lengths in m, angles in rad.

Conventions: link k (k = 0 is the base, welded at the world origin) carries marker
``marker_sequence[k]``; marker m shows AprilTag 36h11 id m. Chain joint k (between links
k and k+1) is driven by column ``joint_signals[k]`` of the joint-signal array q.
"""

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from robogp.models.checks import check_seed

from . import _urdf
from .camera import look_at
from .dh import DHJoint, link_frames, translation
from .tags import NUM_TAG_IMAGES, tag_png

if TYPE_CHECKING:
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import ModelInstanceIndex

LENGTH_RANGE = (0.05, 0.3)            # |a|, |d| drawn in this range, random sign [m]
MARKER_OFFSET = 0.1                   # marker origin within ±this of the link origin, per axis [m]
CAMERA_DISTANCE = (1.8, 2.2)          # [m]
CAMERA_ELEVATION = (0.1, 0.6)         # above the horizontal [rad]
_LINK_MASS = 1.0                      # [kg]
_LIMITS = {"revolute": (-2 * np.pi, 2 * np.pi, 10.0, 100.0), "prismatic": (-1.0, 1.0, 1.0, 100.0)}


@dataclass(frozen=True, eq=False)
class RandomChain:
    """A random serial chain and its ground truth (see the module docstring for conventions).

    joints: the n_links - 1 DH joints, base first; joint_types: their kinds;
    joint_signals: column of q driving each chain joint; marker_sequence: marker index on
    each link, base first; X_LM (n_links, 4, 4): pose of the marker of link k in link k;
    X_WC (4, 4): camera pose in the world (= base) frame; urdf: the URDF text.
    """

    n_links: int
    seed: int
    joints: tuple
    joint_signals: tuple
    marker_sequence: tuple
    X_LM: np.ndarray = field(repr=False)
    X_WC: np.ndarray = field(repr=False)
    urdf: str = field(repr=False)

    @property
    def joint_types(self) -> tuple:
        """Kind of each chain joint, base first: "revolute" or "prismatic"."""
        return tuple(j.kind for j in self.joints)

    def chain_positions(self, q: ArrayLike) -> np.ndarray:
        """Joint signals q (T, J) reordered along the chain: column k drives joint_k+1 [rad or m]."""
        q = np.asarray(q, dtype=np.float64)
        J = len(self.joints)
        if q.ndim != 2 or q.shape[1] != J:
            raise ValueError(f"q: expected shape (T, {J}) [rad or m], got {q.shape}")
        return q[:, list(self.joint_signals)]

    def marker_poses(self, q: ArrayLike) -> np.ndarray:
        """Pose X_CM of every marker in the camera frame at joint signals q (T, J): (T, M, 4, 4) [m].

        Column m of the result is marker m (tag id m), whatever link carries it.
        """
        q_chain = self.chain_positions(q)
        base = np.broadcast_to(np.eye(4), (q_chain.shape[0], 1, 4, 4))
        X_WL = np.concatenate([base, link_frames(self.joints, q_chain)], axis=1)
        X_CM_by_link = np.linalg.inv(self.X_WC) @ X_WL @ self.X_LM
        poses = np.empty_like(X_CM_by_link)
        poses[:, list(self.marker_sequence)] = X_CM_by_link
        return poses

    def add_to(self, plant: "MultibodyPlant") -> "ModelInstanceIndex":
        """Parse the chain into a MultibodyPlant, weld link_0 at the world origin; return the model instance."""
        from pydrake.multibody.parsing import Parser

        model = Parser(plant).AddModelsFromString(self.urdf, "urdf")[0]
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("link_0", model))
        return model


def random_chain(n_links: int, seed: int) -> RandomChain:
    """Draw a chain of `n_links` links (base included, n_links - 1 joints) from an int `seed`.

    Joint types are revolute or prismatic with equal odds; DH theta and alpha U[-pi, pi],
    a and d of magnitude U[0.05, 0.3] m with random sign; each marker at a uniformly random
    orientation within ±0.1 m of its link origin; the camera 1.8–2.2 m from the chain's
    centre, 0.1–0.6 rad above it, looking at it.
    """
    if isinstance(n_links, bool) or not isinstance(n_links, (int, np.integer)):
        raise ValueError(f"n_links: expected an int in [1, {NUM_TAG_IMAGES}], got {type(n_links).__name__} {n_links!r}")
    if not 1 <= n_links <= NUM_TAG_IMAGES:
        raise ValueError(f"n_links: expected an int in [1, {NUM_TAG_IMAGES}] (one tag a link), got {n_links}")
    seed = check_seed(seed)
    rng = np.random.default_rng(seed)
    n_joints = n_links - 1
    joints = tuple(_draw_joint(rng) for _ in range(n_joints))
    joint_signals = tuple(int(i) for i in rng.permutation(n_joints))
    marker_sequence = _draw_marker_sequence(rng, n_links)
    X_LM = np.stack([_draw_marker_pose(rng) for _ in range(n_links)])
    X_WC = _draw_camera(rng, joints)
    urdf = _chain_urdf(joints, marker_sequence, X_LM, seed)
    return RandomChain(n_links, seed, joints, joint_signals, marker_sequence, X_LM, X_WC, urdf)


def _signed_length(rng: np.random.Generator) -> float:
    return float(rng.choice([-1.0, 1.0]) * rng.uniform(*LENGTH_RANGE))


def _draw_joint(rng: np.random.Generator) -> DHJoint:
    kind = str(rng.choice(["revolute", "prismatic"]))
    theta, alpha = rng.uniform(-np.pi, np.pi, 2)
    return DHJoint(kind, float(theta), _signed_length(rng), _signed_length(rng), float(alpha))


def _draw_marker_sequence(rng: np.random.Generator, n_links: int) -> tuple[int, ...]:
    while True:                                               # a sorted order would hide bugs
        order = tuple(int(i) for i in rng.permutation(n_links))
        if n_links < 3 or order != tuple(sorted(order)):
            return order


def _draw_marker_pose(rng: np.random.Generator) -> np.ndarray:
    X = translation(rng.uniform(-MARKER_OFFSET, MARKER_OFFSET, 3))
    X[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    return X


def _draw_camera(rng: np.random.Generator, joints: Sequence[DHJoint]) -> np.ndarray:
    origins = link_frames(joints, np.zeros((1, len(joints))))[0, :, :3, 3]
    centre = np.vstack([np.zeros((1, 3)), origins]).mean(axis=0)
    distance = rng.uniform(*CAMERA_DISTANCE)
    azimuth = rng.uniform(-np.pi, np.pi)
    elevation = rng.uniform(*CAMERA_ELEVATION)
    direction = np.array([np.cos(azimuth) * np.cos(elevation), np.sin(azimuth) * np.cos(elevation), np.sin(elevation)])
    return look_at(centre + distance * direction, centre)


def _chain_urdf(joints: Sequence[DHJoint], marker_sequence: Sequence[int], X_LM: np.ndarray, seed: int) -> str:
    inertia = _urdf.solid_cylinder_inertia(_LINK_MASS, 0.03, 0.1, (0, 0, 1))
    bodies, frames = [], []
    for k, marker in enumerate(marker_sequence):
        body = [_urdf.inertial(_LINK_MASS, (0, 0, 0), inertia)]
        if k > 0:                                            # from DH frame k-1 to DH frame k
            joint = joints[k - 1]
            body.append(_urdf.cylinder((0, 0, -joint.d), (0, 0, 0), 0.02, (0.6, 0.6, 0.65, 1), collision=False))
            body.append(_urdf.cylinder((0, 0, 0), (joint.a, 0, 0), 0.02, (0.3, 0.3, 0.35, 1), collision=False))
        body.append(_urdf.tag_plate(X_LM[k], tag_png(marker).as_uri()))
        bodies.append("\n  ".join(body))
        frames.append(_urdf.frame(f"marker_{marker}", f"link_{k}", X_LM[k]))
    limits = [_LIMITS[j.kind] for j in joints]
    header = f"Random serial chain, robogp.models.robots.random_chain seed {seed}: ground truth in RandomChain."
    return _urdf.serial_chain(f"random_chain_{seed}", joints, bodies, limits, frames, header)
