"""Φ^d(x) π for a few fixed parameter vectors π, by Drake's inverse dynamics at π itself.

Inverse dynamics is linear in the inertial parameters (3.2), so row i of Φ^d(x) ŵ equals
joint i's torque of the same robot with inertial parameters ŵ — one inverse-dynamics
evaluation instead of the regressor's 10 a moving body. ŵ (the posterior weights of a
PP model) need not be physical, and Drake's inverse dynamics stays linear in them with
negative masses too; a body whose mass is near 0 in some row (e.g. a parameter the data
cannot identify) gets an extra c_b kg point mass at its origin in every row, and the
torque of those point masses alone (one more evaluation) is subtracted. Parameters in
the layout of `RigidBodyRegressor`.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import MultibodyForces, SpatialInertia, UnitInertia

from robogp.models.dynamics import RigidBodyRegressor
from robogp.models.dynamics.regressor import PARAMETERS_PER_BODY


class ParametricTorque:
    """τ_k(q, q̇, q̈) = Φ^d(q, q̇, q̈) π_k [N·m] for the K rows of `parameters` (K, P).

    Cost per sample: K inverse-dynamics and gravity evaluations (K + 1 when some body's
    mass is below `min_mass` [kg] in absolute value).
    """

    def __init__(self, regressor: RigidBodyRegressor, parameters, min_mass: float = 1e-3):
        parameters = np.atleast_2d(np.asarray(parameters, dtype=np.float64))
        if parameters.shape[1] != regressor.num_parameters or not np.isfinite(parameters).all():
            raise ValueError(f"parameters: expected finite rows of {regressor.num_parameters} "
                             f"inertial parameters, got shape {parameters.shape}")
        self.num_joints = regressor.num_joints
        self._plant = regressor.bodies[0].GetParentPlant()
        self._bodies = regressor.bodies
        per_body = parameters.reshape(parameters.shape[0], len(self._bodies), PARAMETERS_PER_BODY)
        masses = np.abs(per_body[:, :, 0])
        near_zero = masses.min(axis=0) < min_mass
        self._extra = np.where(near_zero, 1.0 + masses.max(axis=0), 0.0)     # c_b [kg]
        self._contexts = [self._context(row) for row in per_body]
        self._offset = self._context(np.zeros_like(per_body[0])) if near_zero.any() else None
        self._forces = MultibodyForces(self._plant)

    def _context(self, per_body: np.ndarray):
        """A context whose body b holds the parameters per_body[b] plus c_b kg at its origin."""
        context = self._plant.CreateDefaultContext()
        for body, extra, theta in zip(self._bodies, self._extra, per_body):
            mass = theta[0] + extra
            if mass == 0.0:                                      # a body without parameters
                body.SetSpatialInertiaInBodyFrame(context, SpatialInertia.Zero())
                continue
            inertia = SpatialInertia(mass, theta[1:4] / mass, UnitInertia(*(theta[4:] / mass)), True)
            body.SetSpatialInertiaInBodyFrame(context, inertia)
        return context

    def __call__(self, q, qd, qdd) -> np.ndarray:
        """τ of every parameter row at one sample q, q̇, q̈ (n,): (K, n)."""
        torques = np.stack([self._torque(context, q, qd, qdd) for context in self._contexts])
        if self._offset is None:
            return torques
        return torques - self._torque(self._offset, q, qd, qdd)

    def _torque(self, context, q, qd, qdd) -> np.ndarray:
        self._plant.SetPositionsAndVelocities(context, np.concatenate([q, qd]))
        return (self._plant.CalcInverseDynamics(context, qdd, self._forces)
                - self._plant.CalcGravityGeneralizedForces(context))
