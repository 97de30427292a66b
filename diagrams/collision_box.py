"""The box scenario: the UR10 moves into a rigid box, with and without a collision reaction.

```
trajectory ─ desired state ─ PidController ─ task torque ─ CollisionReaction ─ 1/K_eq ─ commanded current
   ─ saturation ─ motor current ─ K_eq (+ JointFriction) ─ plant (UR10 + box, point contact)
plant ─ q, q̇, q̈, control errors, currents (+ noise) ─ CollisionMonitor ─ collision ─ CollisionReaction
```

The UR10 (drives, stick/slip friction, the default PID) first settles at UR10_Q_REF for
`settle_s` from zero current (its integral takes about a second to carry the arm; the
recorded scenarios drop this hold the same way), without a reaction; the scenario starts
from that state, the monitor and the reaction from their default state. It holds UR10_Q_REF `hold_s` more, then turns
joint 1 by `joint1_travel` on a quintic; a box welded to the world stands across the
path of the flange, its face where the flange is at `contact_fraction` of the motion,
so the contact is Drake's (discrete solver, point contact), not a scripted force. The
monitor runs in the loop on the measured current (+ noise); without the reaction its
flag changes nothing. Measured from the plant's contact results every plant step: the
first contact, the peak contact force |F| [N] and the impulse ∫|F| dt [N·s] over
`window_s` after it, the time from first contact to the monitor's flag [ms], and to the
arm at rest (every |q̇_j| below `rest_speed` from then to the window's end) [ms].
"""

import time
from dataclasses import dataclass, field, replace
from typing import Sequence

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.geometry import Box, CollisionFilterDeclaration, GeometrySet, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import ContactModel, CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.controllers import PidController
from pydrake.systems.framework import Context, DiagramBuilder
from pydrake.systems.primitives import (
    Adder,
    Demultiplexer,
    Gain,
    MatrixGain,
    RandomSource,
    Saturation,
    TrajectorySource,
)
from pydrake.trajectories import PiecewisePolynomial

from robogp.diagrams.collision_scenario import HeldStart, scenario_config, simulate_with_pushes, ur10_plant
from robogp.diagrams.robot_diagram import RobotDiagramConfig, add_model_file, add_robot_plant
from robogp.diagrams.ur10 import UR10_SPEC, UR10_TOOL_FRAME
from robogp.models.collision import (
    ESTIMATORS,
    CurrentMonitor,
    GravityCompensation,
    HeldMonitor,
    MomentumObserver,
    MonitorSignals,
    Reflex,
    StepPredictor,
    Thresholds,
    compliant_hold,
    fixed_thresholds,
)
from robogp.models.drives import UR10_DRIVE
from robogp.models.dynamics import RigidBodyRegressor
from robogp.models.robots import UR10_Q_REF, ur10_urdf, ur10_urdf_text
from robogp.models.trajectories import QuinticWaypoints
from robogp.systems.collision_monitor import CollisionMonitor
from robogp.systems.collision_reaction import CollisionReaction
from robogp.systems.joint_friction import JointFriction

REACTIONS = ("none", "hold", "yield")


@dataclass
class BoxScenarioConfig:
    """Angles in rad, times in s, lengths in m, currents in A (module docstring); YAML via
    `yaml_load_typed` (``robogp bench collision-box --config FILE``)."""

    joint1_travel: float = 1.2
    move_s: float = 6.0
    contact_fraction: float = 0.5
    box_size: list[float] = field(default_factory=lambda: [0.2, 0.12, 0.12])   # x (along the motion), y, z
    settle_s: float = 3.0
    hold_s: float = 1.0
    window_s: float = 1.0
    rest_speed: float = 0.01                       # rad/s
    current_noise_std: float = 0.02
    monitor_period: float = 0.008
    hold_stiffness_scale: float = 0.05
    hold_damping_scale: float = 0.5
    yield_damping_scale: float = 0.5
    seed: int = 0


def box_trajectory(cfg: BoxScenarioConfig) -> QuinticWaypoints:
    """Rest at UR10_Q_REF for hold_s, then joint 1 turns by joint1_travel in move_s (the
    diagram holds its start settle_s before)."""
    target = UR10_Q_REF + np.r_[cfg.joint1_travel, np.zeros(5)]
    return QuinticWaypoints(np.vstack([UR10_Q_REF, UR10_Q_REF, target]), [cfg.hold_s, cfg.move_s])


def box_pose(cfg: BoxScenarioConfig) -> RigidTransform:
    """X_WBox: the box's near face (normal along the flange's motion) through the
    flange's position at contact_fraction of the move; the box's x axis is that normal."""
    plant = ur10_plant()
    context = plant.CreateDefaultContext()
    q = UR10_Q_REF + np.r_[cfg.joint1_travel * _quintic(cfg.contact_fraction), np.zeros(5)]
    plant.SetPositions(context, q)
    p = plant.CalcPointsPositions(context, plant.GetFrameByName(UR10_TOOL_FRAME), np.zeros(3),
                                  plant.world_frame())[:, 0]
    normal = np.array([-p[1], p[0], 0.0]) * np.sign(cfg.joint1_travel)
    normal /= np.linalg.norm(normal)
    yaw = np.arctan2(normal[1], normal[0])
    centre = p + 0.5 * cfg.box_size[0] * normal
    return RigidTransform(RollPitchYaw(0.0, 0.0, yaw), centre)


def _duration(cfg: BoxScenarioConfig) -> float:
    return cfg.settle_s + cfg.hold_s + cfg.move_s + cfg.window_s


def _quintic(s: float) -> float:
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def _add_box(plant: MultibodyPlant, pose: RigidTransform, size: Sequence[float]) -> None:
    plant.RegisterCollisionGeometry(plant.world_body(), pose, Box(*size), "box", CoulombFriction(0.5, 0.5))


@dataclass(frozen=True)
class BoxDiagram:
    """The built scenario and its blocks (reaction None without one)."""

    diagram: object
    plant: MultibodyPlant
    pid: PidController
    friction: JointFriction
    monitor: CollisionMonitor
    reaction: CollisionReaction | None


def build_box_diagram(cfg: BoxScenarioConfig, monitor: HeldMonitor, reaction: str) -> BoxDiagram:
    """The closed loop of the module docstring; reaction "none", "hold" or "yield"."""
    if reaction not in REACTIONS:
        raise ValueError(f"reaction: expected one of {REACTIONS}, got {reaction!r}")
    config = replace(scenario_config(cfg.seed), duration=_duration(cfg))
    pose = box_pose(cfg)
    def add_model(plant: MultibodyPlant, c: RobotDiagramConfig) -> None:
        add_model_file(plant, ur10_urdf(markers=True), "link_0")
        _add_box(plant, pose, cfg.box_size)
        plant.set_contact_model(ContactModel.kPoint)

    spec = replace(UR10_SPEC, add_model=add_model)
    builder = DiagramBuilder()
    plant, graph, joints, drive = add_robot_plant(builder, spec, config, scene_graph=True)
    _allow_box_contacts(plant, graph)
    n = len(joints)
    state = builder.AddSystem(Demultiplexer([n, n]))
    builder.Connect(plant.get_state_output_port(), state.get_input_port())
    trajectory = HeldStart(box_trajectory(cfg), cfg.settle_s)
    times = np.arange(0.0, config.duration + 0.01, 0.01)
    q, qd, _ = trajectory.evaluate(times)
    reference = builder.AddSystem(TrajectorySource(PiecewisePolynomial.CubicHermite(
        times, np.hstack([q, qd]).T, np.hstack([qd, np.gradient(qd, times, axis=0)]).T)))
    pid = builder.AddSystem(PidController(UR10_SPEC.kp, UR10_SPEC.ki, UR10_SPEC.kd))
    builder.Connect(plant.get_state_output_port(), pid.get_input_port_estimated_state())
    builder.Connect(reference.get_output_port(), pid.get_input_port_desired_state())
    k_eq = drive.current_to_torque
    to_current = builder.AddSystem(MatrixGain(np.diag(1.0 / k_eq)))
    limit = builder.AddSystem(Saturation(-drive.current_limit, drive.current_limit))
    to_torque = builder.AddSystem(MatrixGain(np.diag(k_eq)))
    block = None
    if reaction == "none":
        builder.Connect(pid.get_output_port_control(), to_current.get_input_port())
    else:
        reflex = (compliant_hold(UR10_SPEC.kp, UR10_SPEC.kd, cfg.hold_stiffness_scale, cfg.hold_damping_scale)
                  if reaction == "hold" else Reflex("yield", cfg.yield_damping_scale * UR10_SPEC.kd))
        block = builder.AddSystem(CollisionReaction(reflex, GravityCompensation(ur10_urdf_text(markers=False)),
                                                    config.time_step))
        builder.Connect(pid.get_output_port_control(), block.GetInputPort("task_torque"))
        builder.Connect(state.get_output_port(0), block.GetInputPort("joint_position"))
        builder.Connect(state.get_output_port(1), block.GetInputPort("joint_velocity"))
        builder.Connect(block.GetOutputPort("torque"), to_current.get_input_port())
    builder.Connect(to_current.get_output_port(), limit.get_input_port())
    builder.Connect(limit.get_output_port(), to_torque.get_input_port())
    friction = builder.AddSystem(JointFriction(UR10_SPEC.friction(config.time_step, drive.reflected_inertia),
                                               config.time_step))
    total = builder.AddSystem(Adder(2, n))
    builder.Connect(plant.get_state_output_port(), friction.get_input_port())
    builder.Connect(to_torque.get_output_port(), total.get_input_port(0))
    builder.Connect(friction.get_output_port(), total.get_input_port(1))
    builder.Connect(total.get_output_port(), plant.get_actuation_input_port())
    detector = builder.AddSystem(CollisionMonitor(monitor, cfg.monitor_period))
    _connect_monitor(builder, detector, plant, state, reference, to_current, limit, cfg, n)
    if block is not None:
        builder.Connect(detector.GetOutputPort("collision"), block.GetInputPort("collision"))
    return BoxDiagram(builder.Build(), plant, pid, friction, detector, block)


def _allow_box_contacts(plant: MultibodyPlant, graph: SceneGraph) -> None:
    """Contacts between the box (the world's geometry) and the robot (the builder filtered
    every pair out)."""
    box = plant.GetCollisionGeometriesForBody(plant.world_body())
    robot = [g for i in range(1, plant.num_bodies())
             for g in plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(i)))]
    graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().AllowBetween(GeometrySet(box), GeometrySet(robot)))


def _connect_monitor(builder: DiagramBuilder, monitor: CollisionMonitor, plant: MultibodyPlant, state: Demultiplexer,
                     reference: TrajectorySource, to_current: MatrixGain, limit: Saturation, cfg: BoxScenarioConfig,
                     n: int) -> None:
    """q, q̇ and q̈ of the plant, e_q = q_d − q and ė_q, the commanded current and the
    measured one (the motor current + N(0, current_noise_std²) drawn every monitor period)."""
    negate = builder.AddSystem(Gain(-1.0, 2 * n))
    errors = builder.AddSystem(Adder(2, 2 * n))
    split = builder.AddSystem(Demultiplexer([n, n]))
    builder.Connect(plant.get_state_output_port(), negate.get_input_port())
    builder.Connect(reference.get_output_port(), errors.get_input_port(0))
    builder.Connect(negate.get_output_port(), errors.get_input_port(1))
    builder.Connect(errors.get_output_port(), split.get_input_port())
    noise = builder.AddSystem(RandomSource(RandomDistribution.kGaussian, n, cfg.monitor_period))
    scale = builder.AddSystem(Gain(cfg.current_noise_std, n))
    measured = builder.AddSystem(Adder(2, n))
    builder.Connect(noise.get_output_port(), scale.get_input_port())
    builder.Connect(limit.get_output_port(), measured.get_input_port(0))
    builder.Connect(scale.get_output_port(), measured.get_input_port(1))
    for port, name in ((state.get_output_port(0), "joint_position"), (state.get_output_port(1), "joint_velocity"),
                       (plant.get_generalized_acceleration_output_port(), "joint_acceleration"),
                       (split.get_output_port(0), "position_error"), (split.get_output_port(1), "velocity_error"),
                       (to_current.get_output_port(), "commanded_current"),
                       (measured.get_output_port(), "motor_current")):
        builder.Connect(port, monitor.GetInputPort(name))


def simulate_box(cfg: BoxScenarioConfig, monitor: HeldMonitor, reaction: str) -> dict:
    """Runs the scenario (`build_box_diagram`) from the arm settled at UR10_Q_REF
    (`settle`); returns its figures (module docstring) and the wall time [s]."""
    settled = settle(cfg, monitor)
    box = build_box_diagram(cfg, monitor, reaction)
    simulator = Simulator(box.diagram)
    context = simulator.get_mutable_context()
    context.SetTime(cfg.settle_s)
    plant_context = box.plant.GetMyMutableContextFromRoot(context)
    box.plant.SetPositionsAndVelocities(plant_context, settled["plant"])
    box.pid.GetMyMutableContextFromRoot(context).SetContinuousState(settled["pid"])
    box.friction.GetMyMutableContextFromRoot(context).SetDiscreteState(settled["friction"])
    ResetIntegratorFromFlags(simulator, "explicit_euler", box.plant.time_step())
    simulator.Initialize()
    detector_context = box.monitor.GetMyContextFromRoot(context)
    dt = box.plant.time_step()
    first, steps = int(round(cfg.settle_s / dt)), int(round(_duration(cfg) / dt))
    rows = {"time": [], "force": [], "flag": [], "speed": [], "reacting": []}
    start = time.perf_counter()
    for k in range(first + 1, steps + 1):
        simulator.AdvanceTo(k * dt)
        rows["time"].append(k * dt)
        rows["force"].append(contact_force(box.plant, plant_context))
        rows["flag"].append(box.monitor.GetOutputPort("collision").Eval(detector_context)[0] > 0.5)
        rows["speed"].append(np.abs(box.plant.GetVelocities(plant_context)).max())
        rows["reacting"].append(0.0 if box.reaction is None else box.reaction.GetOutputPort("reacting").Eval(
            box.reaction.GetMyContextFromRoot(context))[0])
    wall = time.perf_counter() - start
    return {**box_figures(cfg, *(np.asarray(rows[k]) for k in ("time", "force", "flag", "speed", "reacting"))),
            "reaction": reaction, "wall_s": wall}


def settle(cfg: BoxScenarioConfig, monitor: HeldMonitor) -> dict:
    """The states after `settle_s` at UR10_Q_REF from zero current, without a reaction:
    the plant's [q; q̇], the PID's integral and the friction's stick memory."""
    box = build_box_diagram(cfg, monitor, "none")
    simulator = Simulator(box.diagram)
    context = simulator.get_mutable_context()
    box.plant.SetPositions(box.plant.GetMyMutableContextFromRoot(context), UR10_Q_REF)
    ResetIntegratorFromFlags(simulator, "explicit_euler", box.plant.time_step())
    simulator.AdvanceTo(cfg.settle_s)
    return {"plant": box.plant.GetPositionsAndVelocities(box.plant.GetMyContextFromRoot(context)),
            "pid": box.pid.GetMyContextFromRoot(context).get_continuous_state_vector().CopyToVector(),
            "friction": box.friction.GetMyContextFromRoot(context).get_discrete_state_vector().CopyToVector()}


def contact_force(plant: MultibodyPlant, plant_context: Context) -> float:
    """|Σ F| [N] of the point contacts at the present state."""
    results = plant.get_contact_results_output_port().Eval(plant_context)
    total = np.zeros(3)
    for i in range(results.num_point_pair_contacts()):
        total += results.point_pair_contact_info(i).contact_force()
    return float(np.linalg.norm(total))


def box_figures(cfg: BoxScenarioConfig, time_s: np.ndarray, force: np.ndarray, flag: np.ndarray, speed: np.ndarray,
                reacting: np.ndarray) -> dict:
    """The figures of merit from the per-step records (T,) each (module docstring)."""
    touching = np.flatnonzero(force > 0.0)
    if touching.size == 0:                  # e.g. a reflex set off before the box: nothing to measure
        return {"contact": False, "flag_before_contact": bool(flag.any()), **{key: float("nan") for key in (
            "first_contact_s", "peak_force_N", "impulse_Ns", "detect_ms", "rest_ms", "final_force_N")}}
    first = touching[0]
    t0 = time_s[first]
    window = (time_s >= t0) & (time_s <= t0 + cfg.window_s)
    dt = float(np.median(np.diff(time_s)))
    flagged = np.flatnonzero(flag & (time_s >= t0))
    moving = np.flatnonzero(window & (speed >= cfg.rest_speed))
    last_moving = moving[-1] if moving.size else first
    return {"contact": True, "first_contact_s": float(t0),
            "peak_force_N": float(force[window].max()), "impulse_Ns": float(force[window].sum() * dt),
            "detect_ms": 1e3 * float(time_s[flagged[0]] - t0) if flagged.size else float("nan"),
            "flag_before_contact": bool(flag[:first].any()),
            "rest_ms": 1e3 * float(time_s[last_moving] + dt - t0) if last_moving < np.flatnonzero(window)[-1]
            else float("nan"),
            "reacting_s": float(time_s[np.flatnonzero(reacting > 0.5)[0]]) if (reacting > 0.5).any() else None,
            "final_force_N": float(force[window][-1])}


def box_runs(cfg: BoxScenarioConfig, monitor: HeldMonitor) -> dict:
    """`simulate_box` with every reaction of REACTIONS, by name."""
    return {reaction: simulate_box(cfg, monitor, reaction) for reaction in REACTIONS}


def box_headline(runs: dict) -> dict:
    """The headline keys of the box scenario: the reaction is the compliant hold."""
    react, none, soft = runs["hold"], runs["none"], runs["yield"]
    return {"box_peak_force_N_reaction": react["peak_force_N"], "box_peak_force_N_no_reaction": none["peak_force_N"],
            "box_impulse_Ns_reaction": react["impulse_Ns"], "box_impulse_Ns_no_reaction": none["impulse_Ns"],
            "box_detect_ms": react["detect_ms"], "box_rest_ms": react["rest_ms"],
            "box_peak_force_N_yield": soft["peak_force_N"], "box_impulse_Ns_yield": soft["impulse_Ns"],
            "box_rest_ms_yield": soft["rest_ms"], "box_rest_ms_no_reaction": none["rest_ms"],
            "box_peak_force_ratio": react["peak_force_N"] / none["peak_force_N"]}


def free_run_monitor(cfg: BoxScenarioConfig, margin: float = 1.5, seed: int = 0) -> HeldMonitor:
    """A held monitor fitted on collision-free runs of the scenario's motion (no box): FC
    (σ_v = 10⁻² rad/s, a small posterior) on one run, σ_CD and σ_MO the largest errors on
    a second run times `margin` (short records: the largest error of a longer one is
    larger). For running the scenario alone; the collision bench uses its own models."""
    trajectory = box_trajectory(cfg)
    runs = [simulate_with_pushes(trajectory, [], trajectory.duration, current_noise_std=cfg.current_noise_std,
                                 seed=seed + k, hold=cfg.settle_s)[0] for k in (1, 2)]
    train, test = (MonitorSignals.from_dataset(run) for run in runs)
    regressor = RigidBodyRegressor(ur10_urdf_text(markers=False))
    model = ESTIMATORS["FC"](regressor, sigma_v=1e-2, max_iter=12, train_samples=150, seed=seed).fit(
        train, runs[0].motor_current)
    step = StepPredictor(model)
    observer = MomentumObserver(ur10_urdf_text(markers=False), UR10_DRIVE, period=cfg.monitor_period)
    residual = observer.run(runs[1].q, runs[1].qd, runs[1].motor_current)
    fc = fixed_thresholds(runs[1].motor_current, step.mean(test)).values
    return HeldMonitor(CurrentMonitor(step, Thresholds("fixed", margin * fc)), observer,
                       Thresholds("fixed", margin * np.abs(residual).max(axis=0)))

