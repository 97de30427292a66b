"""Kinematic structure identification (thesis §2.4.1 with the noisy tests of §2.4.3).

`identify_structure` finds the base marker (the one whose pose stays constant: the
stillest, within the thresholds) and
extends the chain one triplet at a time: from the current marker it scores every
(unused marker, unused joint) triplet and accepts the single one that passes. No
passing triplet, or more than one, ends with ``identified=False`` and the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .poses import check_marker_poses
from .triplets import TripletResidual, marker_pair, score_triplet

MIN_MOTION = 1e-6                  # a joint whose range is below this never moved [rad or m]


@dataclass(frozen=True)
class KinematicStructure:
    """The identified structure S_M, S_Q, S_q of §2.2.

    identified: whether a full chain was found (else `reason` says "not identifiable,
    because …"); marker_sequence: marker indices along the chain, base first;
    joint_types: "revolute" | "prismatic" per chain joint, base first; joint_signals:
    the column of q driving each chain joint; residuals: every triplet tested;
    xi_t [m], xi_o [rad]: the thresholds used; num_samples: frames given.
    """

    identified: bool
    reason: str
    marker_sequence: tuple[int, ...] = ()
    joint_types: tuple[str, ...] = ()
    joint_signals: tuple[int, ...] = ()
    residuals: tuple[TripletResidual, ...] = field(default=(), repr=False, compare=False)
    xi_t: float = 0.02
    xi_o: float = 0.1
    num_samples: int = 0

    @property
    def num_joints(self) -> int:
        return len(self.joint_types)


def identify_structure(marker_poses: ArrayLike, q: ArrayLike, xi_t: float = 0.02, xi_o: float = 0.1, *,
                       xi_r: float | None = None, starts: int = 4, seed: int = 0) -> KinematicStructure:
    """The kinematic structure from marker poses (T, M, 4, 4) in the camera frame [m] (NaN
    where unseen) and joint signals q (T, J) in any order [rad or m], M = J + 1.

    xi_t [m] bounds f_r of (2.17)/(2.18), xi_o [rad] f_r of (2.19), xi_r the variance of
    the relative rotation's entries in the prismatic test (default xi_o²); starts: of the
    non-linear least squares, random ones drawn from `seed`. Bad shapes raise ValueError;
    data that cannot determine the structure give ``identified=False`` with the reason.
    """
    poses, seen = check_marker_poses(marker_poses)
    q = check_joint_signals(q, poses.shape[0])
    _check_thresholds(xi_t, xi_o)
    xi_r = xi_o ** 2 if xi_r is None else xi_r
    meta = dict(xi_t=xi_t, xi_o=xi_o, num_samples=q.shape[0])
    reason = _unidentifiable(seen, q)
    if reason is None:
        base, reason = _base_marker(poses, seen, xi_t, xi_o)
    if reason is not None:
        return KinematicStructure(False, f"not identifiable, because {reason}", **meta)
    rng = np.random.default_rng(seed)
    markers, joints, types, residuals = [base], [], [], []
    while len(joints) < q.shape[1]:
        pairs = [marker_pair(poses, seen, markers[-1], m) for m in range(poses.shape[1]) if m not in markers]
        scores = [score_triplet(pair, q, k, xi_t, xi_o, xi_r, starts=starts, rng=rng)
                  for pair in pairs for k in range(q.shape[1]) if k not in joints]
        residuals.extend(scores)
        passed = [s for s in scores if s.verdict != "none"]
        if len(passed) != 1:
            reason = _step_failure(markers, passed, scores)
            return KinematicStructure(False, f"not identifiable, because {reason}", tuple(markers),
                                      tuple(types), tuple(joints), tuple(residuals), **meta)
        markers.append(passed[0].marker_2)
        joints.append(passed[0].joint)
        types.append(passed[0].verdict)
    return KinematicStructure(True, "identified", tuple(markers), tuple(types), tuple(joints),
                              tuple(residuals), **meta)


def score_all_triplets(marker_poses: ArrayLike, q: ArrayLike, xi_t: float = 0.02, xi_o: float = 0.1, *,
                       xi_r: float | None = None, starts: int = 4, seed: int = 0) -> list[TripletResidual]:
    """All three scores of every (unordered marker pair, joint) triplet, for confusion matrices."""
    poses, seen = check_marker_poses(marker_poses)
    q = check_joint_signals(q, poses.shape[0])
    xi_r = xi_o ** 2 if xi_r is None else xi_r
    rng = np.random.default_rng(seed)
    pairs = [marker_pair(poses, seen, i1, i2) for i1, i2 in combinations(range(poses.shape[1]), 2)]
    return [score_triplet(pair, q, k, xi_t, xi_o, xi_r, every_test=True, starts=starts, rng=rng)
            for pair in pairs for k in range(q.shape[1])]


def check_joint_signals(q: ArrayLike, num_frames: int) -> np.ndarray:
    """q as a finite float64 (T, J) array with T = num_frames."""
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[0] != num_frames:
        raise ValueError(f"q: expected shape ({num_frames}, J) [rad or m] like marker_poses' frames, got {q.shape}")
    if not np.isfinite(q).all():
        raise ValueError(f"q: expected finite joint signals, got {int((~np.isfinite(q)).sum())} NaN or inf entries")
    return q


def _check_thresholds(xi_t: float, xi_o: float) -> None:
    if not (xi_t > 0 and xi_o > 0):
        raise ValueError(f"xi_t, xi_o: expected positive thresholds [m], [rad], got {xi_t!r}, {xi_o!r}")


def _unidentifiable(seen: np.ndarray, q: np.ndarray) -> str | None:
    """Why these data cannot determine a chain, before any test, or None."""
    num_markers, num_joints = seen.shape[1], q.shape[1]
    if num_markers != num_joints + 1:
        raise ValueError(f"marker_poses, q: expected one marker a link, M = J + 1, got M = {num_markers} "
                         f"and J = {num_joints}")
    if len(np.unique(q, axis=0)) < 2:
        return f"q holds fewer than two distinct configurations ({q.shape[0]} frames)"
    counts = seen.sum(0)
    if (counts < 2).any():
        m = int(np.argmin(counts))
        return f"marker {m} was seen in {counts[m]} frames (at least 2 are needed)"
    still = np.ptp(q, axis=0) < MIN_MOTION
    if still.any():
        return f"joint signal {int(np.argmax(still))} never moved (range below {MIN_MOTION})"
    return None


def _base_marker(poses: np.ndarray, seen: np.ndarray, xi_t: float, xi_o: float) -> tuple[int, str | None]:
    """The marker that moves least (std of position [m] over xi_t, of rotation entries over
    xi_o), provided its pose stays within both thresholds; else a reason."""
    motion = [max(poses[seen[:, m], m, :3, 3].std(0).max() / xi_t,
                  poses[seen[:, m], m, :3, :3].reshape(-1, 9).std(0).max() / xi_o) for m in range(poses.shape[1])]
    base = int(np.argmin(motion))
    if motion[base] >= 1.0:
        return -1, f"no marker keeps a constant pose (the stillest, marker {base}, moves {motion[base]:.3g} thresholds)"
    return base, None


def _step_failure(markers: Sequence[int], passed: Sequence[TripletResidual],
                  scores: Sequence[TripletResidual]) -> str:
    if passed:
        found = ", ".join(f"(marker {s.marker_2}, joint {s.joint}, {s.verdict})" for s in passed)
        return f"from marker {markers[-1]} several triplets pass: {found}"
    best = min(scores, key=lambda s: s.revolute_linear)
    return (f"no triplet from marker {markers[-1]} passes the tests (best revolute linear f_r "
            f"{best.revolute_linear:.3g} m for marker {best.marker_2}, joint {best.joint})")
