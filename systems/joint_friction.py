"""JointFriction: the friction torque of a robot's joints, to add to the plant's actuation."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem, ValueProducer

from robogp.models.friction import FrictionParameters, friction_step, initial_memory


class JointFriction(LeafSystem):
    """Joint friction torque: viscous + Coulomb while sliding, stick with break-away at rest.

    .. pydrake_system::

        name: JointFriction
        input_ports:
        - joint_state
        output_ports:
        - friction_torque

    joint_state (2n: q, v) [rad, rad/s]; friction_torque (n) [N·m], the generalized force
    the joints feel (add it to the actuation). Prismatic joints in m, m/s and N.
    Discrete: every `period` seconds (the plant's step) stores which joints are stuck and
    where; the torque is computed from the present state and that memory, so a break-away
    or a re-stick acts at once. Use a plant without sampled output ports
    (``SetUseSampledOutputPorts(False)``), whose step is a discrete update like this one,
    so that both read the state before the step. Every joint starts stuck where it is
    at the first step (a moving one breaks away at once). The model is
    `robogp.models.friction.friction_step`.
    """

    def __init__(self, params: FrictionParameters, period: float):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period: expected > 0 s, got {period}")
        n = params.num_joints
        self._params = params
        self._joint_state = self.DeclareVectorInputPort("joint_state", 2 * n)
        self._memory = self.DeclareDiscreteState(initial_memory(n))
        self._step = self.DeclareCacheEntry(
            "friction torque and stick memory (4n)",
            ValueProducer(allocate=lambda: AbstractValue.Make(np.zeros(4 * n)),
                          calc=self._calc_step),
            {self.all_sources_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort("friction_torque", n, self._calc_torque,
                                     {self._step.ticket()})

    @property
    def params(self) -> FrictionParameters:
        return self._params

    def _calc_step(self, context: Context, value: AbstractValue) -> None:
        x = self._joint_state.Eval(context)
        n = self._params.num_joints
        memory = context.get_discrete_state(self._memory).get_value()
        value.set_value(np.concatenate(friction_step(self._params, x[:n], x[n:], memory)))

    def _calc_torque(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._step.Eval(context)[:self._params.num_joints])

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        memory = self._step.Eval(context)[self._params.num_joints:]
        discrete_state.get_mutable_vector(self._memory).SetFromVector(memory)
