"""Φ^d(x) π for a few fixed parameter vectors π, by Drake's inverse dynamics at π itself.

Inverse dynamics is linear in the inertial parameters (3.2), so row i of Φ^d(x) ŵ equals
joint i's torque of the same robot with inertial parameters ŵ — one inverse-dynamics
evaluation instead of the regressor's 10 a moving body. ŵ (the posterior weights of a
PP model) need not be physical, and Drake's inverse dynamics stays linear in them with
negative masses too; a body whose mass is near 0 in some row (e.g. a parameter the data
cannot identify) gets an extra c_b kg point mass at its origin in every row, and the
torque of those point masses alone (one more copy) is subtracted. Parameters in the
layout of `RigidBodyRegressor`.

All K rows are evaluated at once on one plant that holds K copies of the robot's moving
chain (K + 1 with the point-mass copy), each copy with its own parameters and all at the
same state: one inverse dynamics and one gravity evaluation a sample, whatever K.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    BodyIndex,
    FixedOffsetFrame,
    Joint,
    ModelInstanceIndex,
    MultibodyForces,
    PrismaticJoint,
    RevoluteJoint,
    RigidBody,
    SpatialInertia,
    UnitInertia,
)

from robogp.models.dynamics import RigidBodyRegressor
from robogp.models.dynamics.regressor import PARAMETERS_PER_BODY

if TYPE_CHECKING:
    from pydrake.systems.framework import Context  # a plant's context; no system is built here


class ParametricTorque:
    """τ_k(q, q̇, q̈) = Φ^d(q, q̇, q̈) π_k [N·m] for the K rows of `parameters` (K, P).

    Cost per sample: one inverse-dynamics and one gravity evaluation of a plant of K
    copies of the robot (K + 1 when some body's mass is below `min_mass` [kg] in
    absolute value).
    """

    def __init__(self, regressor: RigidBodyRegressor, parameters: ArrayLike, min_mass: float = 1e-3):
        parameters = np.atleast_2d(np.asarray(parameters, dtype=np.float64))
        if parameters.shape[1] != regressor.num_parameters or not np.isfinite(parameters).all():
            raise ValueError(f"parameters: expected finite rows of {regressor.num_parameters} "
                             f"inertial parameters, got shape {parameters.shape}")
        self.num_joints = regressor.num_joints
        per_body = parameters.reshape(parameters.shape[0], len(regressor.bodies), PARAMETERS_PER_BODY)
        masses = np.abs(per_body[:, :, 0])
        near_zero = masses.min(axis=0) < min_mass
        extra = np.where(near_zero, 1.0 + masses.max(axis=0), 0.0)          # c_b [kg]
        rows = [theta + _point_mass(extra) for theta in per_body]
        self._offset = near_zero.any()
        if self._offset:
            rows.append(_point_mass(extra))
        self._plant, bodies, self._index = _copies(regressor, len(rows))
        self._context = self._plant.CreateDefaultContext()
        for copy_bodies, theta in zip(bodies, rows):
            for body, row in zip(copy_bodies, theta):
                body.SetSpatialInertiaInBodyFrame(self._context, _inertia(row))
        self._forces = MultibodyForces(self._plant)
        self._state = np.zeros(self._plant.num_positions() + self._plant.num_velocities())
        self._qdd = np.zeros(self._plant.num_velocities())
        self._num_positions = self._plant.num_positions()

    def __call__(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
        """τ of every parameter row at one sample q, q̇, q̈ (n,): (K, n)."""
        index = self._index
        self._state[index] = q
        self._state[self._num_positions + index] = qd
        self._qdd[index] = qdd
        self._plant.SetPositionsAndVelocities(self._context, self._state)
        tau = (self._plant.CalcInverseDynamics(self._context, self._qdd, self._forces)
               - self._plant.CalcGravityGeneralizedForces(self._context))[index]
        return tau[:-1] - tau[-1] if self._offset else tau


def _point_mass(extra: np.ndarray) -> np.ndarray:
    """Per-body parameters (B, 10) of c_b kg at each body's origin."""
    theta = np.zeros((extra.size, PARAMETERS_PER_BODY))
    theta[:, 0] = extra
    return theta


def _inertia(theta: np.ndarray) -> SpatialInertia:
    """The spatial inertia of parameters [m, m c, I_Bo] (10,), unchecked (ŵ need not be
    physical); zero when m = 0."""
    mass = theta[0]
    if mass == 0.0:
        return SpatialInertia.Zero()
    return SpatialInertia(mass, theta[1:4] / mass, UnitInertia(*(theta[4:] / mass)), True)


def _copies(regressor: RigidBodyRegressor,
            count: int) -> tuple[MultibodyPlant, list[list[RigidBody]], np.ndarray]:
    """(plant, bodies, index): a finalized plant with `count` copies of the regressor's
    moving bodies and their joints (parents welded to the world become the world, at
    their fixed pose), `bodies[k]` copy k's bodies in the regressor's order, and
    index (count, n) the position (= velocity) index of each copy's joint j."""
    source = regressor.bodies[0].GetParentPlant()
    source_context = source.CreateDefaultContext()
    moving = {body.index() for body in regressor.bodies}
    joints = [source.get_joint(j) for j in source.GetJointIndices(regressor.bodies[0].model_instance())
              if source.get_joint(j).num_velocities() == 1]
    plant = MultibodyPlant(0.0)
    plant.mutable_gravity_field().set_gravity_vector(source.gravity_field().gravity_vector())
    bodies, copy_joints = [], []
    for k in range(count):
        instance = plant.AddModelInstance(f"copy_{k}")
        new = {body.index(): plant.AddRigidBody(body.name(), instance, SpatialInertia.Zero())
               for body in regressor.bodies}
        bodies.append([new[body.index()] for body in regressor.bodies])
        copy_joints.append([_copy_joint(plant, source, source_context, joint, new, moving, instance)
                            for joint in joints])
    plant.Finalize()
    index = np.array([[joint.position_start() for joint in row] for row in copy_joints])
    if regressor.num_joints != len(joints) or any(
            j.position_start() != j.velocity_start() for row in copy_joints for j in row):
        raise ValueError("ParametricTorque: expected a chain of 1-dof revolute or prismatic joints")
    return plant, bodies, index


def _copy_joint(plant: MultibodyPlant, source: MultibodyPlant, source_context: Context, joint: Joint,
                new: dict[BodyIndex, RigidBody], moving: set[BodyIndex],
                instance: ModelInstanceIndex) -> RevoluteJoint | PrismaticJoint:
    """`joint` of `source` on the copied bodies `new` (source body index → copy body)."""
    parent = joint.parent_body()
    X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
    if parent.index() in moving:
        parent_frame = new[parent.index()].body_frame()
    else:                                                      # welded to the world
        X_PF = source.EvalBodyPoseInWorld(source_context, parent) @ X_PF
        parent_frame = plant.world_frame()
    child = new[joint.child_body().index()]
    F = plant.AddFrame(FixedOffsetFrame(f"{joint.name()}_parent", parent_frame, X_PF, instance))
    M = plant.AddFrame(FixedOffsetFrame(f"{joint.name()}_child", child.body_frame(),
                                        joint.frame_on_child().GetFixedPoseInBodyFrame(), instance))
    if joint.type_name() == "revolute":
        return plant.AddJoint(RevoluteJoint(joint.name(), F, M, joint.revolute_axis(), 0.0))
    return plant.AddJoint(PrismaticJoint(joint.name(), F, M, joint.translation_axis()))
