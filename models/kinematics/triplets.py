"""The three tests of thesis §2.4.3 on a triplet (marker i1, marker i2, joint k).

Every test fits the relative pose of M_i2 in M_i1 over the frames where both markers are
seen and scores the fit by f_r(r) = sqrt(rᵀr / N), the RMS residual:

- prismatic (2.17): l_t = b₁ + q_t z with ‖z‖ = 1, plus a constant relative rotation;
- revolute, linear (2.18): l_t = b₁ + R_t b₂;
- revolute, non-linear (2.19): o(R_t) = o(R_z(q_t) conjugated by two unknown rotations),
  residuals wrapped to [−π, π).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from .poses import relative_poses, rot_z, rotation_to_ypr, wrap_angle, ypr_to_rotation

NOT_EVALUATED = float("nan")
FD_STEP = 1e-7                     # finite-difference step of the (2.19) Jacobian [rad]
ENTRY_ROWS, ENTRY_COLUMNS = [0, 1, 2, 2, 2], [0, 0, 0, 1, 2]   # R11, R21, R31, R32, R33 of (2.20)
SEARCH_FRAMES = 200                # frames the starts of (2.19) are solved on, before the refinement
REPEAT_TOLERANCE = 1e-4           # two starts at this relative f_r difference found the same minimum


@dataclass(frozen=True)
class TripletResidual:
    """The scores of one tested triplet (M_marker_1, M_marker_2, q_joint).

    prismatic: f_r of (2.17) [m]; rotation_variance: largest variance of an entry of the
    relative rotation (the prismatic side condition) [1]; revolute_linear: f_r of (2.18)
    [m]; revolute_nonlinear: f_r of (2.19) [rad], NaN when not evaluated; frames: frames
    where both markers are seen (inf scores below 2); verdict: "prismatic", "revolute"
    or "none" under the thresholds the test ran with.
    """

    marker_1: int
    marker_2: int
    joint: int
    frames: int
    prismatic: float
    rotation_variance: float
    revolute_linear: float
    revolute_nonlinear: float
    verdict: str


def rms(residual: np.ndarray) -> float:
    """f_r(r) = sqrt(rᵀr / N) of §2.4.3."""
    residual = np.ravel(residual)
    return float(np.sqrt(residual @ residual / residual.size))


def prismatic_fit(l: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, float]:
    """b = [b₁, z] of (2.17) minimising ‖l − A(q) b‖² subject to bᵀHb = ‖z‖² = 1, and f_r [m].

    Solved exactly by the Lagrange conditions (AᵀA − λH) b = Aᵀl, bᵀHb = 1: b₁ is
    unconstrained, b₁ = l̄ − q̄ z; then AᵀA restricted to z is Σ(q_t − q̄)² I, so on the
    sphere the objective is linear in z, z = g / ‖g‖ with g = Σ (q_t − q̄)(l_t − l̄) and
    λ = Σ(q_t − q̄)² − ‖g‖ (the smaller root of the secular equation).
    """
    d, e = l - l.mean(0), q - q.mean()
    g = e @ d
    norm = np.linalg.norm(g)
    z = g / norm if norm > 0 else np.array([0.0, 0.0, 1.0])        # a joint that never moved
    b = np.concatenate([l.mean(0) - q.mean() * z, z])
    return b, rms(d - e[:, None] * z)


def revolute_linear_fit(l: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, float]:
    """b = [b₁, b₂] of (2.18) minimising ‖l_t − b₁ − R_t b₂‖², and f_r [m] (least squares)."""
    A = np.concatenate([np.broadcast_to(np.eye(3), R.shape), R], axis=2).reshape(-1, 6)
    b, *_ = np.linalg.lstsq(A, l.reshape(-1), rcond=None)
    return b, rms(l.reshape(-1) - A @ b)


def revolute_nonlinear_fit(R: np.ndarray, q: np.ndarray, starts: int = 4,
                           rng: np.random.Generator | None = None, good_enough: float = 0.0) -> tuple[np.ndarray, float]:
    """[o₁, o₂] of (2.19), R_t ≈ R(o₁) R_z(q_t) R(o₂), and f_r of the wrapped angle residuals [rad].

    Starts: one from the rotation axis of R_t R_0ᵀ (exact without noise), then up to
    `starts` − 1 uniformly random angle pairs from `rng`, each solved on at most
    SEARCH_FRAMES evenly spaced frames. The search stops at the first start whose f_r is
    below `good_enough` [rad], or when a start ends at the best f_r found so far again
    (relative difference below REPEAT_TOLERANCE: the minimum is taken to be global); the
    best is then refined on all frames.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    subset = np.unique(np.linspace(0, q.size - 1, min(q.size, SEARCH_FRAMES)).astype(int))
    best_theta, best_score = None, np.inf
    for start in range(max(starts, 1)):
        guess = _axis_start(R, q) if start == 0 else rng.uniform(-np.pi, np.pi, 6)
        theta, score = _solve_angles(R[subset], q[subset], guess)
        repeated = abs(score - best_score) < REPEAT_TOLERANCE * best_score
        if score < best_score:
            best_theta, best_score = theta, score
        if best_score < good_enough or repeated:
            break
    if subset.size == q.size:
        return best_theta, best_score
    return _solve_angles(R, q, best_theta)


def _solve_angles(R: np.ndarray, q: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray, float]:
    """The local least-squares solution of (2.19) from `guess` (6,), and its f_r [rad]."""
    measured, cos_q, sin_q = rotation_to_ypr(R), np.cos(q), np.sin(q)

    def residuals(thetas):                                   # (P, 6) -> (P, 3T), batched
        entries = _chain_entries(ypr_to_rotation(thetas[:, :3]), ypr_to_rotation(thetas[:, 3:]), cos_q, sin_q)
        return wrap_angle(measured - _ypr_of_entries(entries)).reshape(len(thetas), -1)

    def jacobian(theta):                                     # forward differences in one batch
        values = residuals(theta + np.vstack([np.zeros(6), FD_STEP * np.eye(6)]))
        return wrap_angle(values[1:] - values[0]).T / FD_STEP

    solution = least_squares(lambda theta: residuals(theta[None])[0], guess, jac=jacobian,
                             method="lm" if q.size >= 2 else "trf")
    return solution.x, rms(solution.fun)


def _chain_entries(R1: np.ndarray, R2: np.ndarray, cos_q: np.ndarray, sin_q: np.ndarray) -> np.ndarray:
    """Entries R11, R21, R31, R32, R33 (P, T, 5) of R1 R_z(q_t) R2 for R1, R2 (P, 3, 3).

    R_z(q) = cos q (e₁e₁ᵀ + e₂e₂ᵀ) + sin q (e₂e₁ᵀ − e₁e₂ᵀ) + e₃e₃ᵀ, so each entry is
    a_ij cos q_t + b_ij sin q_t + c_ij with constants a, b, c: O(T) work, no T products.
    """
    u, v = R1[:, ENTRY_ROWS], R2[:, :, ENTRY_COLUMNS]                      # (P, 5, 3), (P, 3, 5)
    a = u[:, :, 0] * v[:, 0] + u[:, :, 1] * v[:, 1]
    b = u[:, :, 1] * v[:, 0] - u[:, :, 0] * v[:, 1]
    c = u[:, :, 2] * v[:, 2]
    return a[:, None] * cos_q[None, :, None] + b[:, None] * sin_q[None, :, None] + c[:, None]


def _ypr_of_entries(r: np.ndarray) -> np.ndarray:
    """[γ, β, α] (…, 3) [rad] by (2.20) from the entries R11, R21, R31, R32, R33 (…, 5)."""
    yaw = np.arctan2(r[..., 1], r[..., 0])
    pitch = np.arctan2(-r[..., 2], np.hypot(r[..., 3], r[..., 4]))
    return np.stack([yaw, pitch, np.arctan2(r[..., 3], r[..., 4])], axis=-1)


def _axis_start(R: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Angles [o₁, o₂] from the axis a of R_t R_0ᵀ = R₁ R_z(q_t − q_0) R₁ᵀ (a = R₁ e_z)."""
    rotvecs = Rotation.from_matrix(R @ R[0].T).as_rotvec()
    dq = wrap_angle(q - q[0])
    axis = dq @ rotvecs
    axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 0 else np.array([0.0, 0.0, 1.0])
    helper = np.eye(3)[np.argmin(np.abs(axis))]
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    R1 = np.column_stack([x, np.cross(axis, x), axis])
    R2 = rot_z(-q[0]) @ R1.T @ R[0]
    return np.concatenate([rotation_to_ypr(R1), rotation_to_ypr(R2)])


def score_triplet(poses: np.ndarray, seen: np.ndarray, q: np.ndarray, i1: int, i2: int, k: int,
                 xi_t: float, xi_o: float, xi_r: float, *, every_test: bool = False,
                 starts: int = 4, rng: np.random.Generator | None = None) -> TripletResidual:
    """Runs the tests of Fig. 2.3 on (M_i1, M_i2, q_k) over the frames where both are seen.

    poses (T, M, 4, 4), seen (T, M), q (T, J), checked by the caller. Prismatic if
    f_r(2.17) < xi_t [m] and the rotation variance < xi_r; else revolute if f_r(2.18) <
    xi_t and f_r(2.19) < xi_o [rad]. The non-linear test runs only after a passed linear
    one, unless `every_test` (all three scores, for confusion matrices).
    """
    both = seen[:, i1] & seen[:, i2]
    frames = int(both.sum())
    if frames < 2:
        return TripletResidual(i1, i2, k, frames, np.inf, np.inf, np.inf, np.inf, "none")
    l, R = relative_poses(poses[both, i1], poses[both, i2])
    qk = q[both, k]
    _, prismatic = prismatic_fit(l, qk)
    rotation_variance = float(R.reshape(frames, 9).var(axis=0).max())
    _, linear = revolute_linear_fit(l, R)
    nonlinear = NOT_EVALUATED
    if every_test or linear < xi_t:
        _, nonlinear = revolute_nonlinear_fit(R, qk, starts, rng, good_enough=xi_o)
    if prismatic < xi_t and rotation_variance < xi_r:
        verdict = "prismatic"
    elif linear < xi_t and nonlinear < xi_o:
        verdict = "revolute"
    else:
        verdict = "none"
    return TripletResidual(i1, i2, k, frames, prismatic, rotation_variance, linear, nonlinear, verdict)
