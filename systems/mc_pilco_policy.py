"""MCPilcoPolicy: the actuation of an MC-PILCO policy from a measured state, sampled and held."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from robogp.models.mcpilco import RBFPolicy

DEFAULT_PERIOD = 0.1  # [s], the thesis' sample time


class MCPilcoPolicy(LeafSystem):
    """Actuation from a policy trained by MC-PILCO (thesis ch. 5), with a zero-order hold.

    .. pydrake_system::

        name: MCPilcoPolicy
        input_ports:
        - state
        output_ports:
        - actuation
        - valid

    state (2n: positions, then velocities, the plant's state order); actuation (m) [N or
    N·m], each within ±its limit; valid (1): 0 while the last sampled state was not finite.
    `policy` is anything with `state_dim`, `input_dim` and ``action(state) -> (m,)`` (an
    `RBFPolicy`). Discrete: every `period` seconds from t = 0 the actuation is the policy
    at the sampled state and is held until the next sample; after a non-finite state it
    holds the last valid actuation (0 before any).
    """

    def __init__(self, policy: RBFPolicy, period: float = DEFAULT_PERIOD):
        super().__init__()
        if not period > 0:
            raise ValueError(f"period: expected > 0 s, got {period}")
        sizes = (getattr(policy, "state_dim", None), getattr(policy, "input_dim", None))
        if not (all(isinstance(s, int) and s > 0 for s in sizes) and callable(getattr(policy, "action", None))):
            raise ValueError(f"policy: expected a policy with positive int state_dim and input_dim "
                             f"and an action(state) method, got {type(policy).__name__} with {sizes}")
        self._policy = policy
        self._state = self.DeclareVectorInputPort("state", sizes[0])
        self._actuation_state = self.DeclareDiscreteState(sizes[1])
        self._valid_state = self.DeclareDiscreteState([1.0])
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("actuation", self._actuation_state)
        self.DeclareStateOutputPort("valid", self._valid_state)

    @property
    def policy(self) -> RBFPolicy:
        return self._policy

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = self._state.Eval(context)
        if not np.isfinite(x).all():
            discrete_state.get_mutable_vector(self._valid_state).SetAtIndex(0, 0.0)
            return                                           # the actuation holds its last value
        discrete_state.get_mutable_vector(self._actuation_state).SetFromVector(
            np.asarray(self._policy.action(x), dtype=np.float64))
        discrete_state.get_mutable_vector(self._valid_state).SetAtIndex(0, 1.0)
