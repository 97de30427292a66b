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
ENTRY_ROWS, ENTRY_COLUMNS = [0, 1, 2, 2, 2], [0, 0, 0, 1, 2]   # R11, R21, R31, R32, R33 of (2.20)
SEARCH_FRAMES = 200                # frames the starts of (2.19) are solved on, before the refinement
REPEAT_TOLERANCE = 1e-4           # two starts at this relative f_r difference found the same minimum
SOLVER_TOLERANCE = 1e-6           # relative change of the sum of squares and of the angles that ends a solve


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


def revolute_nonlinear_fit(R: np.ndarray, q: np.ndarray, starts: int = 4, rng: np.random.Generator | None = None,
                           good_enough: float = 0.0) -> tuple[np.ndarray, float]:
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
    measured, basis = rotation_to_ypr(R), np.stack([np.cos(q), np.sin(q), np.ones_like(q)], 1)   # (T, 3)

    def residuals(theta: np.ndarray) -> np.ndarray:                                    # (6,) -> (3T,)
        R1, R2 = ypr_to_rotation(theta.reshape(2, 3))
        entries = basis @ _entry_coefficients(R1[ENTRY_ROWS], R2[:, ENTRY_COLUMNS]).T     # (T, 5)
        return wrap_angle(measured - _ypr_of_entries(entries)).ravel()

    def jacobian(theta: np.ndarray) -> np.ndarray:                                     # (3T, 6), analytic
        (R1, R2), (dR1, dR2) = ypr_to_rotation(theta.reshape(2, 3)), _rotation_derivatives(theta)
        u, v = R1[ENTRY_ROWS], R2[:, ENTRY_COLUMNS]                                        # (5, 3), (3, 5)
        coefficients = _entry_coefficients(u, v)                                           # (5, 3)
        derivatives = np.concatenate([_entry_coefficients(dR1[:, ENTRY_ROWS], v),
                                      _entry_coefficients(u, dR2[:, :, ENTRY_COLUMNS])])   # (6, 5, 3)
        d_entries = (derivatives.reshape(30, 3) @ basis.T).reshape(6, 5, -1)                # (6, 5, T)
        return -_ypr_jacobian(basis @ coefficients.T, d_entries.transpose(2, 1, 0)).reshape(-1, 6)

    solution = least_squares(residuals, guess, jac=jacobian, method="lm" if q.size >= 2 else "trf",
                             ftol=SOLVER_TOLERANCE, xtol=SOLVER_TOLERANCE)
    return solution.x, rms(solution.fun)


def _entry_coefficients(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The constants [a, b, c] (…, 5, 3) of the entries R11, R21, R31, R32, R33 of
    R₁ R_z(q) R₂ = a cos q + b sin q + c, from u = R₁'s rows (…, 5, 3) and v = R₂'s columns (…, 3, 5).

    R_z(q) = cos q (e₁e₁ᵀ + e₂e₂ᵀ) + sin q (e₂e₁ᵀ − e₁e₂ᵀ) + e₃e₃ᵀ, so a = u₁v₁ + u₂v₂,
    b = u₂v₁ − u₁v₂, c = u₃v₃: the (T, 5) entries are one product with [cos q, sin q, 1].
    Linear in u and in v, so it also maps ∂u or ∂v to the derivatives of [a, b, c].
    """
    u0, u1, u2 = u[..., 0], u[..., 1], u[..., 2]
    v0, v1, v2 = v[..., 0, :], v[..., 1, :], v[..., 2, :]
    return np.stack([u0 * v0 + u1 * v1, u1 * v0 - u0 * v1, u2 * v2], -1)


def _rotation_derivatives(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """∂R(o)/∂[γ, β, α] (3, 3, 3) of R = R_z(γ) R_y(β) R_x(α) for o₁ = θ[:3] and o₂ = θ[3:]:
    [e_z]× R, R_z [e_y]× R_y R_x and R [e_x]×."""
    out = []
    for gamma, beta, alpha in theta.reshape(2, 3):
        Rz, Ry, Rx = ypr_to_rotation([[gamma, 0, 0], [0, beta, 0], [0, 0, alpha]])
        R = Rz @ Ry @ Rx
        out.append(np.stack([_HAT[2] @ R, Rz @ _HAT[1] @ Ry @ Rx, R @ _HAT[0]]))
    return out[0], out[1]


_HAT = np.array([np.cross(np.eye(3)[i], np.eye(3)).T for i in range(3)])     # [e_x]×, [e_y]×, [e_z]×: [w]× v = w × v


def _ypr_jacobian(r: np.ndarray, dr: np.ndarray) -> np.ndarray:
    """∂[γ, β, α]/∂θ (T, 3, P) of (2.20) from the entries r (T, 5) and their derivatives dr (T, 5, P)."""
    h = np.hypot(r[:, 3], r[:, 4])
    dh = (r[:, 3, None] * dr[:, 3] + r[:, 4, None] * dr[:, 4]) / h[:, None]
    yaw = (r[:, 0, None] * dr[:, 1] - r[:, 1, None] * dr[:, 0]) / (r[:, 0] ** 2 + r[:, 1] ** 2)[:, None]
    pitch = (-h[:, None] * dr[:, 2] + r[:, 2, None] * dh) / (h ** 2 + r[:, 2] ** 2)[:, None]
    roll = (r[:, 4, None] * dr[:, 3] - r[:, 3, None] * dr[:, 4]) / (r[:, 3] ** 2 + r[:, 4] ** 2)[:, None]
    return np.stack([yaw, pitch, roll], axis=1)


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


@dataclass(frozen=True)
class MarkerPair:
    """What the three tests share for one marker pair (M_marker_1, M_marker_2), whatever the joint.

    both (T,): frames where both markers are seen; l (N, 3) [m], R (N, 3, 3): the relative
    pose of M_marker_2 in M_marker_1 on those N frames; rotation_variance: the largest
    variance of an entry of R [1]; revolute_linear: f_r of (2.18) [m] (inf below 2 frames).
    """

    marker_1: int
    marker_2: int
    both: np.ndarray
    l: np.ndarray
    R: np.ndarray
    rotation_variance: float
    revolute_linear: float

    @property
    def frames(self) -> int:
        return len(self.l)


def marker_pair(poses: np.ndarray, seen: np.ndarray, i1: int, i2: int) -> MarkerPair:
    """The MarkerPair of markers i1, i2 from poses (T, M, 4, 4) [m] and their mask seen (T, M)."""
    both = seen[:, i1] & seen[:, i2]
    l, R = relative_poses(poses[both, i1], poses[both, i2])
    if len(l) < 2:
        return MarkerPair(i1, i2, both, l, R, np.inf, np.inf)
    _, linear = revolute_linear_fit(l, R)
    return MarkerPair(i1, i2, both, l, R, float(R.reshape(-1, 9).var(axis=0).max()), linear)


def score_triplet(pair: MarkerPair, q: np.ndarray, k: int, xi_t: float, xi_o: float, xi_r: float, *,
                 every_test: bool = False, starts: int = 4, rng: np.random.Generator | None = None) -> TripletResidual:
    """Runs the tests of Fig. 2.3 on (M_i1, M_i2, q_k) over the frames where both are seen.

    pair: the markers' MarkerPair; q (T, J), checked by the caller. Prismatic if
    f_r(2.17) < xi_t [m] and the rotation variance < xi_r; else revolute if f_r(2.18) <
    xi_t and f_r(2.19) < xi_o [rad]. The non-linear test runs only after a passed linear
    one, unless `every_test` (all three scores, for confusion matrices).
    """
    i1, i2, frames = pair.marker_1, pair.marker_2, pair.frames
    if frames < 2:
        return TripletResidual(i1, i2, k, frames, np.inf, np.inf, np.inf, np.inf, "none")
    qk = q[pair.both, k]
    _, prismatic = prismatic_fit(pair.l, qk)
    rotation_variance, linear = pair.rotation_variance, pair.revolute_linear
    nonlinear = NOT_EVALUATED
    if every_test or linear < xi_t:
        _, nonlinear = revolute_nonlinear_fit(pair.R, qk, starts, rng, good_enough=xi_o)
    if prismatic < xi_t and rotation_variance < xi_r:
        verdict = "prismatic"
    elif linear < xi_t and nonlinear < xi_o:
        verdict = "revolute"
    else:
        verdict = "none"
    return TripletResidual(i1, i2, k, frames, prismatic, rotation_variance, linear, nonlinear, verdict)
