"""TorchRL's PILCO (moment matching, Deisenroth & Rasmussen 2011) as the measured baseline
of ``robogp bench mcpilco``, on the same Drake cart-pole, trials, seeds and success rule.

TorchRL supplies the learning: `GPWorldModel` (one SE-ARD GP a state on [x, u], fitted by
BoTorch), `RBFController` (sin-squashed RBF network, moment-matched) and
`ExponentialQuadraticCost`. The imagined rollout steps world model and policy on a
Gaussian belief as TorchRL's `ImaginedEnv` does; Adam minimises the summed expected cost.
The real trials are the MC-PILCO bench's (`system_for`): the same x0, noise and exploration
forces for each (seed, trial), the force from the policy at the measured state by an
`MCPilcoPolicy` block. Needs ``pip install 'robogp[peers]'`` (torchrl, botorch, gpytorch).

Differences from MC-PILCO's protocol, forced by PILCO itself: the cost is quadratic in the
state, so its target is q2 = +π only (MC-PILCO's cost accepts ±π); the policy has 50 RBF
units, PILCO's cart-pole choice.
"""

import math
import time
from dataclasses import asdict, dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
import torch
from numpy.typing import ArrayLike

from robogp.diagrams.mcpilco_cartpole import CartPoleTrialConfig, cartpole_metrics, system_for
from robogp.models.mcpilco import MCPilcoConfig, Trial

if TYPE_CHECKING:
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule
    from torchrl.modules.models import GPWorldModel, RBFController
    from torchrl.objectives import ExponentialQuadraticCost

DTYPE = torch.float64


def peers_available() -> bool:
    """Whether the optional extra ``robogp[peers]`` is installed."""
    try:
        import botorch  # noqa: F401
        import gpytorch  # noqa: F401
        import torchrl  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass
class PilcoPeerConfig:
    """PILCO's learner: `units` RBF units; Adam's `learning_rate` and `steps` per trial;
    the initial belief N(μ0, diag(σ0²)) and the cost's length scales are MC-PILCO's."""

    units: int = 50
    learning_rate: float = 0.05
    steps: int = 150


class PilcoPolicy:
    """A TorchRL RBFController as a cart-pole policy for `MCPilcoPolicy`: the mean action
    at a measured state (4,) [m, rad, m/s, rad/s] → force [N]."""

    state_dim = 4
    input_dim = 1

    def __init__(self, controller: "RBFController", force_limit: float):
        self.controller, self.force_limit = controller, float(force_limit)

    def action(self, state: ArrayLike) -> np.ndarray:
        """The force (1,) [N] at one measured state (4,)."""
        mean = torch.as_tensor(np.asarray(state, dtype=np.float64), dtype=DTYPE)[None]
        with torch.no_grad():
            action, _, _ = self.controller(mean, torch.zeros(1, 4, 4, dtype=DTYPE))
        return action[0, :1].numpy()


def transitions(trials: list[Trial]) -> "TensorDict":
    """The measured transitions of every trial as TorchRL's dataset: observation (n, 4),
    action (n, 1) [N] and next observation (n, 4)."""
    from tensordict import TensorDict

    states = [torch.as_tensor(trial.states, dtype=DTYPE) for trial in trials]
    forces = [torch.as_tensor(trial.forces, dtype=DTYPE).reshape(-1, 1) for trial in trials]
    observation = torch.cat([s[:-1] for s in states])
    return TensorDict({"observation": observation, "action": torch.cat(forces),
                       ("next", "observation"): torch.cat([s[1:] for s in states])},
                      batch_size=[observation.shape[0]])


def imagined_cost(world: "GPWorldModel", policy: "TensorDictModule", cost: "ExponentialQuadraticCost",
                  learner: MCPilcoConfig) -> torch.Tensor:
    """Σ_t E[c(x_t)] over the horizon from the belief N(μ0, diag(σ0²)), by moment matching."""
    from tensordict import TensorDict

    def belief(mean: torch.Tensor, var: torch.Tensor) -> "TensorDict":
        return TensorDict({("observation", "mean"): mean, ("observation", "var"): var}, batch_size=[1])

    state = belief(torch.tensor([learner.initial_mean], dtype=DTYPE),
                   torch.diag(torch.tensor(learner.initial_std, dtype=DTYPE) ** 2)[None])
    total = torch.zeros((), dtype=DTYPE)
    for _ in range(learner.horizon):
        step = world(policy(state))
        state = belief(step["next", "observation", "mean"], step["next", "observation", "var"])
        total = total + cost(state)["loss_cost"].sum()
    return total


def pilco_seed_run(seed: int, config: dict) -> dict:
    """One seed: the exploration trial, then `learner.trials` PILCO trials; the metrics of
    each policy trial under the MC-PILCO bench's experience counting."""
    from tensordict.nn import TensorDictModule
    from torchrl.modules.models import GPWorldModel, RBFController
    from torchrl.objectives import ExponentialQuadraticCost

    peer = PilcoPeerConfig(**config["peer"])
    learner = replace(MCPilcoConfig(**config["learner"]), seed=seed)
    interact = system_for(learner, CartPoleTrialConfig(**config["system"]))
    torch.manual_seed(seed)
    controller = RBFController(4, 1, max_action=torch.tensor(learner.input_limit, dtype=DTYPE),
                               n_basis=peer.units).double()
    policy = TensorDictModule(controller, in_keys=[("observation", "mean"), ("observation", "var")],
                              out_keys=[("action", "mean"), ("action", "var"),
                                        ("action", "cross_covariance")])
    l1, l2 = learner.cost_lengthscales[:2]
    cost = ExponentialQuadraticCost(
        target=torch.tensor([0.0, math.pi, 0.0, 0.0], dtype=DTYPE),
        weights=torch.diag(torch.tensor([2 / l1 ** 2, 2 / l2 ** 2, 0.0, 0.0], dtype=DTYPE)),
        reduction="none")
    optimiser = torch.optim.Adam(controller.parameters(), lr=peer.learning_rate)
    trials, results = [interact(0, None)], []
    for k in range(1, learner.trials + 1):
        start = time.perf_counter()
        world = GPWorldModel(obs_dim=4, action_dim=1)
        world.fit(transitions(trials))
        world.eval()
        costs = []
        for _ in range(peer.steps):
            optimiser.zero_grad()
            value = imagined_cost(world, policy, cost, learner)
            value.backward()
            optimiser.step()
            costs.append(float(value.detach()))
        seconds = time.perf_counter() - start
        trials.append(interact(k, PilcoPolicy(controller, learner.input_limit[0])))
        results.append({"experience_s": k * learner.trial_duration,
                         **asdict(cartpole_metrics(trials[-1].true_states, learner.period)),
                         "opt_s": seconds, "cost_first": costs[0], "cost_last": costs[-1]})
    return {"seed": seed, "trials": results}
