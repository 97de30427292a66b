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

import numpy as np
from numpy.typing import ArrayLike
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from robogp.models.drives import DriveParameters

DIRECTION_STEP = 1e-6        # s: the step along q̇ of the central difference of M


class MomentumObserver:
    """The observer of the robot in `urdf_text` (first body welded, unless the file joins
    a body to the world itself) with `drive`.

    gain K_O [1/s]; period: sample period [s]. `reset(q, qd)` starts it; `step(q, qd,
    current)` (n,) [rad, rad/s, A] returns r / K_eq (n,) [A]. The same steps on a state
    held outside (a block's): `initial_state`, `advance`, `residual_current`.
    """

    def __init__(self, urdf_text: str, drive: DriveParameters, gain: float = 25.0,
                 period: float = 0.008):
        if not (gain > 0 and period > 0):
            raise ValueError(f"gain and period: expected > 0, got {gain} 1/s and {period} s")
        plant = MultibodyPlant(0.0)
        (instance,) = Parser(plant).AddModelsFromString(urdf_text, "urdf")
        weld_base(plant, instance)
        plant.Finalize()
        if plant.num_velocities() != drive.num_joints:
            raise ValueError(f"drive: expected {plant.num_velocities()} joints like the robot, "
                             f"got {drive.num_joints}")
        self._plant, self._context = plant, plant.CreateDefaultContext()
        self.drive, self.gain, self.period = drive, float(gain), float(period)
        self.num_joints = drive.num_joints
        self._state = None

    def _mass(self, q: np.ndarray) -> np.ndarray:
        self._plant.SetPositions(self._context, q)
        return self._plant.CalcMassMatrix(self._context) + np.diag(self.drive.reflected_inertia)

    def momentum(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """p = M_eq(q) q̇ [N·m·s]."""
        return self._mass(q) @ qd

    def _drift(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Cᵀ q̇ − g − B_eq q̇ [N·m]."""
        step = DIRECTION_STEP
        m_dot_qd = (self._mass(q + step * qd) - self._mass(q - step * qd)) @ qd / (2 * step)
        self._plant.SetPositionsAndVelocities(self._context, np.concatenate([q, qd]))
        coriolis = self._plant.CalcBiasTerm(self._context)
        gravity = self._plant.CalcGravityGeneralizedForces(self._context)    # = −g
        return m_dot_qd - coriolis + gravity - self.drive.joint_damping * qd

    def initial_state(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """The state [p(0), ∫, r, ṗ_model] (4n,) at the sample (q, q̇): p(0) = p(q, q̇), a
        zero integral and residual, and no model rate yet (NaN)."""
        q, qd = self._check(q, "q"), self._check(qd, "qd")
        n = self.num_joints
        return np.concatenate([self.momentum(q, qd), np.zeros(2 * n), np.full(n, np.nan)])

    def advance(self, state: ArrayLike, q: ArrayLike, qd: ArrayLike, current: ArrayLike) -> np.ndarray:
        """The state (4n,) after the sample (q, q̇, i): the integral runs to this sample with
        the previous sample's terms (what acted since), then r = K_O (p − p(0) − ∫), and
        the model rate ṗ = K_eq i + Cᵀ q̇ − g − B_eq q̇ is kept for the next sample."""
        q, qd, current = self._check(q, "q"), self._check(qd, "qd"), self._check(current, "current")
        p0, integral, residual, rate = np.asarray(state, dtype=np.float64).reshape(4, self.num_joints)
        if np.isfinite(rate).all():
            integral = integral + self.period * (rate + residual)
            residual = self.gain * (self.momentum(q, qd) - p0 - integral)
        rate = self.drive.current_to_torque * current + self._drift(q, qd)
        return np.concatenate([p0, integral, residual, rate])

    def residual_current(self, state: ArrayLike) -> np.ndarray:
        """r / K_eq (n,) [A] of a state (4n,)."""
        n = self.num_joints
        return np.asarray(state)[2 * n:3 * n] / self.drive.current_to_torque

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
        if array.shape != (self.num_joints,) or not np.isfinite(array).all():
            raise ValueError(f"{name}: expected {self.num_joints} finite values, got {value!r}")
        return array


def weld_base(plant: MultibodyPlant, instance: ModelInstanceIndex) -> None:
    """Welds the first body of model `instance` to the world, unless a joint of the model
    (a file's own base weld) already has the world as its parent."""
    world = plant.world_body().index()
    if not any(plant.get_joint(j).parent_body().index() == world for j in plant.GetJointIndices(instance)):
        plant.WeldFrames(plant.world_frame(), plant.get_body(plant.GetBodyIndices(instance)[0]).body_frame())
