"""The "real system" of MC-PILCO's cart-pole bench: the shipped cart-pole task
(``models/mcpilco/tasks/cartpole.yaml``) on its Drake plant, force-driven, with noisy
measurements (`robogp.diagrams.mcpilco_task`); `run_cartpole_trial` simulates one trial.

States are [q1, q2, q̇1, q̇2] [m, rad, m/s, rad/s], the plant's order; forces in N.
"""

import functools
from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.geometry import Meshcat

from robogp.diagrams.mcpilco_task import MCPilcoTask, load_task, run_task_trial, shipped_task
from robogp.models.datasets import Dataset
from robogp.models.mcpilco import MCPilcoConfig, RBFPolicy, Trial, trial_metrics
from robogp.models.mcpilco.algorithm import RealSystem


@functools.lru_cache(maxsize=1)
def cartpole_task() -> MCPilcoTask:
    """The shipped cart-pole task, loaded and checked (shared: `replace` it, never mutate)."""
    return load_task(shipped_task("cartpole"))


def cartpole_learner(seed: int = 0) -> MCPilcoConfig:
    """The learner config of the cart-pole task (thesis §5.5.1)."""
    return cartpole_task().learner(seed)


@dataclass(frozen=True)
class CartPoleMetrics:
    """The metrics of Tables 5.1–5.3: success (upright within 10° for the last 1 s, the
    task's criterion); time_up [s]: time spent within 10°; cart_distance [m]: the mean |q1|."""

    success: bool
    time_up: float
    cart_distance: float


def cartpole_metrics(states: np.ndarray, period: float) -> CartPoleMetrics:
    """The metrics of one cart-pole trial's true states (T+1, 4) sampled every `period` s."""
    task = cartpole_task()
    metrics = trial_metrics(states, period, cartpole_learner().space, task.criterion())
    return CartPoleMetrics(metrics.success, metrics.time_up, metrics.mean_error[0])


@dataclass
class CartPoleTrialConfig:
    """One trial on the simulated cart-pole (the cart-pole task with these replaced).

    period: the policy's sample time [s]; duration: of a trial [s]; measurement_noise_std:
    of the Gaussian noise on each measured state [m, rad, m/s, rad/s]; initial_mean,
    initial_std: x0 ~ N(μ0, diag(σ0²)); accuracy: of the error-controlled integrator of the
    continuous plant; seed: of x0, the noise and the exploration forces.
    """

    period: float = 0.1
    duration: float = 3.0
    measurement_noise_std: float = 0.01
    initial_mean: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    initial_std: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1, 0.1])
    accuracy: float = 1e-8
    seed: int = 0

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.period))

    def task(self) -> MCPilcoTask:
        return replace(cartpole_task(), period=self.period, trial_duration=self.duration,
                       measurement_noise_std=self.measurement_noise_std,
                       initial_mean=list(self.initial_mean), initial_std=list(self.initial_std),
                       accuracy=self.accuracy)


def run_cartpole_trial(config: CartPoleTrialConfig, policy: RBFPolicy | None = None,
                       meshcat: Meshcat | None = None) -> Trial:
    """One trial: x0 drawn from the config, then `policy` (random forces when None) for
    `duration` seconds. Returns the measured and true states (steps+1, 4), the forces (steps, 1)."""
    return run_task_trial(config.task(), config.seed, policy, meshcat)


def system_for(learner: MCPilcoConfig, system: CartPoleTrialConfig) -> RealSystem:
    """The real system of one seed: trial k on the Drake cart-pole, seeded by (seed, k)."""

    def interact(trial: int, policy: RBFPolicy | None) -> Trial:
        seed = int(np.random.SeedSequence([learner.seed, trial, 7]).generate_state(1)[0])
        config = replace(system, period=learner.period, duration=learner.trial_duration,
                         initial_mean=list(learner.initial_mean),
                         initial_std=list(learner.initial_std), seed=seed)
        return run_cartpole_trial(config, policy)

    return interact


def trial_dataset(trial: Trial, period: float, metadata: dict | None = None) -> Dataset:
    """A trial as a `Dataset` (write it with `write_dataset`, replay it with DatasetReplay):
    time k·period [s]; q = measured [q1, q2] [m, rad], qd = measured [q̇1, q̇2] (its state
    port is the policy's input); qdd by central differences of qd; tau = [force, 0] [N,
    N·m], the force applied from each sample on (the last sample repeats the last force).
    The cart-pole has no drives, tracking controller or friction: motor_current,
    commanded_current, position_error, velocity_error and friction_torque are 0. The true
    states are not kept (a recording knows only what it measured)."""
    states = np.asarray(trial.states, dtype=np.float64)
    forces = np.asarray(trial.forces, dtype=np.float64)
    forces = forces[:, 0] if forces.ndim == 2 and forces.shape[1] == 1 else forces
    if states.ndim != 2 or states.shape[1] != 4 or forces.shape != (states.shape[0] - 1,):
        raise ValueError(f"trial: expected states (T+1, 4) and forces (T, 1), got "
                         f"{states.shape} and {forces.shape}")
    if not period > 0:
        raise ValueError(f"period: expected > 0 s, got {period}")
    zeros = np.zeros((states.shape[0], 2))
    tau = np.column_stack([np.append(forces, forces[-1:]), zeros[:, 0]])
    return Dataset(time=period * np.arange(states.shape[0]), q=states[:, :2], qd=states[:, 2:],
                   qdd=np.gradient(states[:, 2:], period, axis=0), tau=tau, motor_current=zeros,
                   commanded_current=zeros, position_error=zeros, velocity_error=zeros,
                   friction_torque=zeros, metadata={"robot": "cartpole", "period": period,
                                                    **(metadata or {})})


def dataset_trial(dataset: Dataset) -> Trial:
    """The measured states (T+1, 4) and forces (T, 1) [N] of a dataset from `trial_dataset`."""
    if dataset.num_joints != 2:
        raise ValueError(f"dataset: expected a cart-pole dataset of 2 joints, got {dataset.num_joints}")
    return Trial(states=np.hstack([dataset.q, dataset.qd]), forces=dataset.tau[:-1, :1].copy())
