"""The rigid-body regressor Φ^d of (3.2), τ = Φ^d(q, q̇, q̈) π, evaluated exactly with Drake.

π stacks, for every body that moves, its 10 inertial parameters in its own frame B about
its origin Bo: [m, m p_BoBcm (3), I_BBo (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)] [kg, kg·m,
kg·m²], the products being the matrix entries (Drake's convention). Inverse dynamics is
linear in π, so column k of Φ^d is Drake's inverse dynamics with every body massless but
one, whose parameters are a unit vector: the mass column is a 1 kg point mass at Bo, the
others the change from it when one first or second moment is set to 1. τ = M q̈ + C q̇ −
τ_g (Drake's inverse dynamics without applied forces, minus its gravity forces, 9.81
m/s² along −z); the description is parsed without drives or damping, so τ is the
rigid-body torque alone.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Joint, MultibodyForces, SpatialInertia, UnitInertia

if TYPE_CHECKING:
    from pydrake.systems.framework import Context  # a plant's context; no system is built here

PARAMETERS_PER_BODY = 10


class RigidBodyRegressor:
    """Φ^d of the robot in `urdf_text` (its first body welded to the world).

    Joint order: the plant's positions, which for a serial chain is the URDF's joint
    order. Cost: 10 inverse-dynamics and gravity evaluations per moving body and sample.
    """

    def __init__(self, urdf_text: str):
        plant = MultibodyPlant(0.0)
        (instance,) = Parser(plant).AddModelsFromString(urdf_text, "urdf")
        first = plant.get_body(plant.GetBodyIndices(instance)[0])
        if not any(plant.get_joint(j).parent_body().index() == plant.world_body().index()
                   for j in plant.GetJointIndices(instance)):
            plant.WeldFrames(plant.world_frame(), first.body_frame())
        plant.Finalize()
        welded = {body.index() for body in plant.GetBodiesWeldedTo(plant.world_body())}
        self._plant = plant
        self.bodies = [plant.get_body(i) for i in plant.GetBodyIndices(instance) if i not in welded]
        self.num_joints = plant.num_velocities()
        self.num_parameters = PARAMETERS_PER_BODY * len(self.bodies)
        self.joint_types = tuple(_joint_type(plant.get_joint(j)) for j in plant.GetJointIndices(instance)
                                 if plant.get_joint(j).num_velocities() == 1)
        self.nominal_parameters = np.concatenate(
            [inertial_parameters(body.default_spatial_inertia()) for body in self.bodies])
        self._contexts = [self._unit_context(b, k) for b in range(len(self.bodies))
                          for k in range(PARAMETERS_PER_BODY)]
        self._forces = MultibodyForces(plant)

    @property
    def plant(self) -> MultibodyPlant:
        """The finalized plant of the robot (its first body welded to the world)."""
        return self._plant

    def __call__(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> np.ndarray:
        """Φ^d at each sample: q, q̇, q̈ (N, n) → (N, n, num_parameters)."""
        q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=np.float64)) for a in (q, qd, qdd))
        n = self.num_joints
        if not (q.shape[1:] == qd.shape[1:] == qdd.shape[1:] == (n,)
                and q.shape[0] == qd.shape[0] == qdd.shape[0]):
            raise ValueError(f"q, qd, qdd: expected three arrays (N, {n}), got shapes "
                             f"{q.shape}, {qd.shape}, {qdd.shape}")
        states = np.hstack([q, qd])
        columns = np.empty((q.shape[0], n, self.num_parameters))
        for k, context in enumerate(self._contexts):
            for t in range(q.shape[0]):
                self._plant.SetPositionsAndVelocities(context, states[t])
                columns[t, :, k] = (self._plant.CalcInverseDynamics(context, qdd[t], self._forces)
                                    - self._plant.CalcGravityGeneralizedForces(context))
        mass_columns = columns[:, :, ::PARAMETERS_PER_BODY].repeat(PARAMETERS_PER_BODY, axis=2)
        mass_columns[:, :, ::PARAMETERS_PER_BODY] = 0.0
        return columns - mass_columns

    def _unit_context(self, body: int, parameter: int) -> Context:
        """A context with every moving body massless but `body`, which holds unit `parameter`."""
        context = self._plant.CreateDefaultContext()
        for other in self.bodies:
            other.SetSpatialInertiaInBodyFrame(context, SpatialInertia.Zero())
        first_moment, unit_inertia = np.zeros(3), np.zeros(6)
        if 1 <= parameter <= 3:
            first_moment[parameter - 1] = 1.0
        elif parameter >= 4:
            unit_inertia[parameter - 4] = 1.0
        inertia = SpatialInertia(1.0, first_moment, UnitInertia(*unit_inertia), True)
        self.bodies[body].SetSpatialInertiaInBodyFrame(context, inertia)
        return context


def inertial_parameters(inertia: SpatialInertia) -> np.ndarray:
    """[m, m p_BoBcm, I_BBo moments, I_BBo products] (10,) of a spatial inertia about Bo."""
    mass = inertia.get_mass()
    rotational = inertia.CalcRotationalInertia()
    return np.concatenate([[mass], mass * inertia.get_com(), rotational.get_moments(),
                           rotational.get_products()])


def _joint_type(joint: Joint) -> str:
    kind = joint.type_name()
    if kind not in ("revolute", "prismatic"):
        raise ValueError(f"joint {joint.name()!r}: expected a revolute or prismatic joint, got {kind!r}")
    return kind
