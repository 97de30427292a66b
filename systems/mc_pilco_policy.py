"""MCPilcoPolicy: the force of an MC-PILCO policy from the cart-pole state, sampled and held."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from robogp.models.mcpilco import RBFPolicy

DEFAULT_PERIOD = 0.1  # [s], the thesis' sample time


class MCPilcoPolicy(LeafSystem):
    """Cart force from a policy trained by MC-PILCO (thesis ch. 5), with a zero-order hold.

    .. pydrake_system::

        name: MCPilcoPolicy
        input_ports:
        - state
        output_ports:
        - force
        - valid

    state (4: q1, q2, q̇1, q̇2) [m, rad, m/s, rad/s], the cart-pole plant's state order
    (q2 = 0 hanging, π upright); force (1) [N], within ±policy.force_limit; valid (1): 0
    while the last sampled state was not finite. Discrete: every `period` seconds from
    t = 0 the force is the policy at the sampled state and is held until the next sample;
    after a non-finite state it holds the last valid force (0 N before any).
    """

    def __init__(self, policy: RBFPolicy, period: float = DEFAULT_PERIOD):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period: expected > 0 s, got {period}")
        if getattr(policy, "state_dim", None) != 4:
            raise ValueError(f"policy: expected a cart-pole policy with state_dim 4, "
                             f"got {getattr(policy, 'state_dim', None)!r}")
        self._policy = policy
        self._state = self.DeclareVectorInputPort("state", 4)
        self._force_state = self.DeclareDiscreteState(1)
        self._valid_state = self.DeclareDiscreteState([1.0])
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("force", self._force_state)
        self.DeclareStateOutputPort("valid", self._valid_state)

    @property
    def policy(self) -> RBFPolicy:
        return self._policy

    def _update(self, context, discrete_state):
        x = self._state.Eval(context)
        if not np.isfinite(x).all():
            discrete_state.get_mutable_vector(self._valid_state).SetAtIndex(0, 0.0)
            return                                               # the force holds its last value
        discrete_state.get_mutable_vector(self._force_state).SetAtIndex(0, self._policy.force(x))
        discrete_state.get_mutable_vector(self._valid_state).SetAtIndex(0, 1.0)
