"""The "real system" of MC-PILCO: the PILCO cart-pole plant, force-driven, with noisy
measurements; `run_cartpole_trial` simulates one trial and returns its data.

```
noise ─┐
plant state ─ Adder ─ measured state ─ MCPilcoPolicy ─ force ─ plant
                 (exploration: random forces ─ ZeroOrderHold ─ force ─ plant)
```
States are [q1, q2, q̇1, q̇2] [m, rad, m/s, rad/s], the plant's order; forces in N.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (Adder, LogVectorOutput, TrajectorySource, VectorLogSink,
                                        ZeroOrderHold)
from pydrake.trajectories import PiecewisePolynomial

from robogp.diagrams.cartpole import CARTPOLE_SPEC, CartPoleConfig
from robogp.models.datasets import Dataset
from robogp.models.mcpilco import MCPilcoConfig, RBFPolicy, Trial, exploration_forces
from robogp.models.robots import CARTPOLE_FORCE_LIMIT
from robogp.models.checks import check_seed
from robogp.systems.mc_pilco_policy import MCPilcoPolicy


@dataclass
class CartPoleTrialConfig:
    """One trial on the simulated cart-pole.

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


@dataclass(frozen=True)
class CartPoleTrialHandles:
    """Parts of a trial diagram: loggers sample every period from t = 0."""

    controller: MCPilcoPolicy | ZeroOrderHold
    measured_logger: VectorLogSink
    state_logger: VectorLogSink
    force_logger: VectorLogSink


def make_mcpilco_cartpole_diagram(config: CartPoleTrialConfig, noise: np.ndarray,
                                  policy: RBFPolicy | None = None, forces: np.ndarray | None = None,
                                  meshcat: Meshcat | None = None
                                  ) -> tuple[Diagram, MultibodyPlant, CartPoleTrialHandles]:
    """The cart-pole driven by `policy` (an MCPilcoPolicy block) or by `forces` (steps,)
    [N] held every period; `noise` (steps+1, 4) is added to the state at each sample."""
    if (policy is None) == (forces is None):
        raise ValueError("make_mcpilco_cartpole_diagram: pass exactly one of policy and forces")
    builder = DiagramBuilder()
    if meshcat is None:
        plant = builder.AddSystem(MultibodyPlant(0.0))
    else:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    CARTPOLE_SPEC.add_model(plant, CartPoleConfig())
    plant.Finalize()
    measured = builder.AddSystem(Adder(2, 4))
    noise_source = builder.AddSystem(TrajectorySource(_held_samples(noise, config.period)))
    builder.Connect(plant.get_state_output_port(), measured.get_input_port(0))
    builder.Connect(noise_source.get_output_port(), measured.get_input_port(1))
    if policy is not None:
        controller = builder.AddSystem(MCPilcoPolicy(policy, config.period))
        builder.Connect(measured.get_output_port(), controller.get_input_port(0))
    else:
        controller = builder.AddSystem(ZeroOrderHold(config.period, 1))
        source = builder.AddSystem(TrajectorySource(_held_samples(forces[:, None], config.period)))
        builder.Connect(source.get_output_port(), controller.get_input_port())
    builder.Connect(controller.get_output_port(0), plant.get_actuation_input_port())
    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat)
    handles = CartPoleTrialHandles(
        controller=controller,
        measured_logger=LogVectorOutput(measured.get_output_port(), builder, config.period),
        state_logger=LogVectorOutput(plant.get_state_output_port(), builder, config.period),
        force_logger=LogVectorOutput(controller.get_output_port(0), builder, config.period))
    diagram = builder.Build()
    diagram.set_name("mcpilco_cartpole")
    return diagram, plant, handles


def run_cartpole_trial(config: CartPoleTrialConfig, policy: RBFPolicy | None = None,
                       meshcat: Meshcat | None = None) -> Trial:
    """One trial: x0 drawn from the config, then `policy` (random forces when None) for
    `duration` seconds. Returns the measured and true states (steps+1, 4), the forces (steps,)."""
    check_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    steps = config.steps
    x0 = rng.normal(config.initial_mean, config.initial_std)
    noise = rng.normal(0.0, config.measurement_noise_std, (steps + 1, 4))
    forces = None if policy is not None else exploration_forces(steps, CARTPOLE_FORCE_LIMIT,
                                                                rng.integers(2 ** 31))
    diagram, plant, handles = make_mcpilco_cartpole_diagram(config, noise, policy, forces, meshcat)
    simulator = Simulator(diagram)
    ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta3",
                                         accuracy=config.accuracy), simulator)
    plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), x0)
    simulator.AdvanceTo((steps + 0.5) * config.period)   # the sample at `duration` included
    context = simulator.get_context()
    log = lambda logger: np.array(logger.FindLog(context).data().T)
    # A logger sees an update of its time only at the next sample: the force applied on
    # [t_k, t_k+1) is logged at t_k+1.
    return Trial(states=log(handles.measured_logger)[: steps + 1],
                 forces=log(handles.force_logger)[1: steps + 1, 0],
                 true_states=log(handles.state_logger)[: steps + 1])


def system_for(learner: MCPilcoConfig, system: CartPoleTrialConfig):
    """The real system of one seed: trial k on the Drake cart-pole, seeded by (seed, k)."""

    def interact(trial: int, policy):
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
    if states.ndim != 2 or states.shape[1] != 4 or forces.shape != (states.shape[0] - 1,):
        raise ValueError(f"trial: expected states (T+1, 4) and forces (T,), got "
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
    """The measured states (T+1, 4) and forces (T,) [N] of a dataset from `trial_dataset`."""
    if dataset.num_joints != 2:
        raise ValueError(f"dataset: expected a cart-pole dataset of 2 joints, got {dataset.num_joints}")
    return Trial(states=np.hstack([dataset.q, dataset.qd]), forces=dataset.tau[:-1, 0].copy())


def _held_samples(values: np.ndarray, period: float) -> PiecewisePolynomial:
    """values[k] held on [(k − ½)·period, (k + ½)·period), so a sample at t_k = k·period
    reads values[k] whatever the rounding of t_k."""
    values = np.asarray(values, dtype=np.float64)
    breaks = period * (np.arange(values.shape[0] + 1) - 0.5)
    breaks[0] = 0.0
    samples = np.vstack([values, values[-1:]])
    return PiecewisePolynomial.ZeroOrderHold(breaks, samples.T)
