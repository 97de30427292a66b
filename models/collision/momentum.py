"""The generalized-momentum observer (De Luca & Mattone 2003) on the nominal model.

With p = M_eq(q) q̇, M_eq = M + K_r² J_m (4.4), the model M_eq q̈ + C q̇ + g + B_eq q̇ =
K_eq i + τ_ext and Ṁ = C + Cᵀ give ṗ = K_eq i + Cᵀ q̇ − g − B_eq q̇ + τ_ext. The residual

    r(t) = K_O (p(t) − p(0) − ∫₀ᵗ (K_eq i + Cᵀ q̇ − g − B_eq q̇ + r) ds)

follows τ_ext through a first-order filter of bandwidth K_O [1/s], without q̈. Friction
is not in the nominal model (nothing is learned), so it shows in r. Discrete: the
integral by the rectangle rule at the sample period, each step with the previous
sample's terms; Cᵀ q̇ = Ṁ q̇ − C q̇ with Ṁ q̇ a
central difference of M along q̇. The residual is reported as a current, r / K_eq [A].
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike

from robogp.models.arrays import all_finite
from robogp.models.drives import DriveParameters
from robogp.models.dynamics.newton_euler import ChainMomentumTerms
from robogp.models.dynamics.regressor import RigidBodyRegressor

DIRECTION_STEP = 1e-6        # s: the step along q̇ of the central difference of M


class MomentumObserver:
    """The observer of the robot in `urdf_text` (first body welded, unless the file joins
    a body to the world itself) with `drive`.

    gain K_O [1/s]; period: sample period [s]. `reset(q, qd)` starts it; `step(q, qd,
    current)` (n,) [rad, rad/s, A] returns r / K_eq (n,) [A]. The same steps on a state
    held outside (a block's): `initial_state`, `advance`, `residual_current`. The model's
    terms come from the compiled Newton–Euler chain at the file's inertias
    (`ChainMomentumTerms`), one call a sample, no Drake call.
    """

    def __init__(self, urdf_text: str, drive: DriveParameters, gain: float = 25.0,
                 period: float = 0.008):
        if not (gain > 0 and period > 0):
            raise ValueError(f"gain and period: expected > 0, got {gain} 1/s and {period} s")
        regressor = RigidBodyRegressor(urdf_text)
        if regressor.num_joints != drive.num_joints:
            raise ValueError(f"drive: expected {regressor.num_joints} joints like the robot, "
                             f"got {drive.num_joints}")
        self._terms = ChainMomentumTerms(regressor, regressor.nominal_parameters, DIRECTION_STEP)
        self.drive, self.gain, self.period = drive, float(gain), float(period)
        self.num_joints = drive.num_joints
        self._reflected, self._damping = drive.reflected_inertia, drive.joint_damping
        self._k_eq = drive.current_to_torque
        self._state = None

    def momentum(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """p = M_eq(q) q̇ [N·m·s]."""
        q, qd = self._check(q, "q"), self._check(qd, "qd")
        return self._terms(q, qd)[0] + self._reflected * qd

    def initial_state(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """The state [p(0), ∫, r, ṗ_model] (4n,) at the sample (q, q̇): p(0) = p(q, q̇), a
        zero integral and residual, and no model rate yet (NaN)."""
        n = self.num_joints
        return np.concatenate([self.momentum(q, qd), np.zeros(2 * n), np.full(n, np.nan)])

    def advance(self, state: ArrayLike, q: ArrayLike, qd: ArrayLike, current: ArrayLike) -> np.ndarray:
        """The state (4n,) after the sample (q, q̇, i): the integral runs to this sample with
        the previous sample's terms (what acted since), then r = K_O (p − p(0) − ∫), and
        the model rate ṗ = K_eq i + Cᵀ q̇ − g − B_eq q̇ (Cᵀ q̇ = Ṁ q̇ − C q̇) is kept for the
        next sample."""
        q, qd, current = self._check(q, "q"), self._check(qd, "qd"), self._check(current, "current")
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (4 * self.num_joints,):
            raise ValueError(f"state: expected {4 * self.num_joints} values [p(0), ∫, r, ṗ], got shape {state.shape}")
        out = np.empty_like(state)
        advance_state(state, self._terms(q, qd), qd, current, self._k_eq, self._reflected, self._damping,
                      self.gain, self.period, out)
        return out

    def residual_current(self, state: ArrayLike) -> np.ndarray:
        """r / K_eq (n,) [A] of a state (4n,)."""
        n = self.num_joints
        return np.asarray(state)[2 * n:3 * n] / self._k_eq

    def reset(self, q: ArrayLike, qd: ArrayLike) -> None:
        """Starts at the sample (q, q̇) (`initial_state`)."""
        self._state = self.initial_state(q, qd)

    def step(self, q: ArrayLike, qd: ArrayLike, current: ArrayLike) -> np.ndarray:
        """r / K_eq [A] at the sample (q, q̇, i) (`advance`)."""
        if self._state is None:
            raise ValueError("MomentumObserver: call reset(q, qd) before step")
        self._state = self.advance(self._state, q, qd, current)
        return self.residual_current(self._state)

    def run(self, q: ArrayLike, qd: ArrayLike, current: ArrayLike) -> np.ndarray:
        """The residual current (N, n) [A] over a recorded run (N, n), reset at its start."""
        q, qd, current = (np.asarray(a, dtype=np.float64) for a in (q, qd, current))
        self.reset(q[0], qd[0])
        return np.stack([self.step(*row) for row in zip(q, qd, current)])

    def _check(self, value: ArrayLike, name: str) -> np.ndarray:
        array = np.asarray(value, dtype=np.float64)
        if array.shape != (self.num_joints,) or not all_finite(array):
            raise ValueError(f"{name}: expected {self.num_joints} finite values, got {value!r}")
        return array


@numba.njit(cache=True)
def advance_state(state: np.ndarray, terms: np.ndarray, qd: np.ndarray, current: np.ndarray, k_eq: np.ndarray,
                  reflected: np.ndarray, damping: np.ndarray, gain: float, period: float, out: np.ndarray) -> None:
    """out (4n,) = `MomentumObserver.advance` of state (4n,) given the sample's terms
    [M q̇, Ṁ q̇, C q̇, g] (4, n), q̇ and i (n,)."""
    n = qd.shape[0]
    started = True
    for j in range(n):
        started = started and np.isfinite(state[3 * n + j])
    for j in range(n):
        p0, integral, residual, rate = state[j], state[n + j], state[2 * n + j], state[3 * n + j]
        if started:
            integral = integral + period * (rate + residual)
            residual = gain * (terms[0, j] + reflected[j] * qd[j] - p0 - integral)
        out[j], out[n + j], out[2 * n + j] = p0, integral, residual
        out[3 * n + j] = k_eq[j] * current[j] + terms[1, j] - terms[2, j] - terms[3, j] - damping[j] * qd[j]
