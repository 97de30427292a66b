"""The UR10 end to end (issue 8): one Diagram that learns its kinematics through a
rendered camera, moves under a learned inverse-dynamics feed-forward and watches its
motor currents for collisions, with a scripted push.

```
way-points ─ q ──────────────┐
GPKinematicController ─ q_des ┴ PortSwitch ─ reference filter ─ q_r, q̇_r, q̈_r ─┬ PD ──────────────┐
                                                                               └ GIP feed-forward ┴ + ─ drive ─ plant (+ friction)
plant ─ SceneGraph ─ RgbdSensor ─ MarkerCamera ─ StructureIdentifier ─ forward_kinematics ─ GPKinematicController
plant state, control errors, commanded and measured current (+ noise) ─ CollisionMonitor ─ collision
```

Phases of `run_ur10_demo`: the arm follows random way-points while the camera and the
StructureIdentifier learn the structure and a GP forward-kinematics model of the last
marker, and rests at the last one; the PortSwitch then hands the references to the
GPKinematicController, which reaches a few target poses; the arm holds the last one and
is pushed once. `pd_only_waypoint_tracking` gives the baseline of the tracking: the same
filtered way-points under PD alone, without the camera.

The kinematic controller gives q_des only: the references pass through a critically
damped second-order filter that gives q_r, q̇_r, q̈_r (`demo_ur10_config`); the models
are trained in `demo_ur10_training`, the figures drawn in `demo_ur10_figures`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (Adder, Demultiplexer, Gain, LinearSystem, LogVectorOutput,
                                        PortSwitch, RandomSource, TrajectorySource, VectorLogSink)

from robogp.diagrams.collision_scenario import (Push, advance_with_pushes, body_centre, simulate_with_pushes,
                                                tangent_direction)
from robogp.diagrams.demo_ur10_config import (FULL_KINEMATICS, QUICK_KINEMATICS, UR10DemoConfig, filtered_trajectory,
                                              joint_control_config, reference_filter_system)
from robogp.diagrams.demo_ur10_training import UR10DemoModels, train_ur10_demo_models
from robogp.diagrams.kinematics_camera import UR10_WORKSPACE_CENTER
from robogp.diagrams.kinematics_loop import (CONTROLLER, WAYPOINTS, add_kinematic_learning,
                                             desired_state_polynomial, marker_poses_at, pose_difference)
from robogp.diagrams.robot_diagram import add_joint_control, add_robot_plant
from robogp.diagrams.ur10 import UR10_SPEC
from robogp.models.collision import CurrentMonitor, StepPredictor, detection_summary
from robogp.models.kinematics.waypoints import random_waypoints, waypoint_trajectory
from robogp.models.robots import UR10_MARKER_IDS
from robogp.models.trajectories import QuinticWaypoints
from robogp.systems.collision_monitor import CollisionMonitor
from robogp.systems.gp_inverse_dynamics_feedforward import GPInverseDynamicsFeedforward

__all__ = ["UR10DemoConfig", "UR10DemoModels", "UR10Demo", "QUICK_KINEMATICS", "FULL_KINEMATICS",
           "make_ur10_demo_diagram", "train_ur10_demo_models", "run_ur10_demo"]


@dataclass
class UR10Demo:
    """A built demo: the Diagram and its parts. loggers (every 8 ms): "state" [q; q̇] (12),
    "reference" [q_r, q̇_r, q̈_r] (18), "measured_current" (6) [A], the monitor's
    "monitoring_signal", "threshold", "collision", "contact_joints", "valid" and the
    feed-forward's "feedforward_valid". Exported inputs: `reference_selector`
    (WAYPOINTS | CONTROLLER) and `target_pose` (RigidTransform X_CM* [m])."""

    diagram: Diagram
    plant: MultibodyPlant
    waypoints: QuinticWaypoints
    reference_filter: LinearSystem
    camera: object
    identifier: object
    controller: object
    feedforward: GPInverseDynamicsFeedforward
    monitor: CollisionMonitor
    loggers: dict[str, VectorLogSink]
    visualizer: MeshcatVisualizer | None = None


def make_ur10_demo_diagram(config: UR10DemoConfig, models: UR10DemoModels,
                           meshcat: Meshcat | None = None) -> UR10Demo:
    """The Diagram of the module docstring (the MeshcatVisualizer with `meshcat`)."""
    kin, joint_config = config.kinematics, joint_control_config(config)
    builder = DiagramBuilder()
    plant, scene_graph, joints, drive = add_robot_plant(builder, UR10_SPEC, joint_config, scene_graph=True)
    n = len(joints)
    waypoints = waypoint_trajectory(random_waypoints(UR10_WORKSPACE_CENTER, kin.waypoint_span, kin.waypoints,
                                                     kin.seed), max_joint_speed=kin.max_joint_speed)
    source = builder.AddSystem(TrajectorySource(desired_state_polynomial(waypoints)))
    source_split = builder.AddSystem(Demultiplexer([n, n]))
    builder.Connect(source.get_output_port(), source_split.get_input_port())
    switch = builder.AddSystem(PortSwitch(n))
    switch.DeclareInputPort("waypoints")
    switch.DeclareInputPort("controller")
    builder.Connect(source_split.get_output_port(0), switch.get_input_port(WAYPOINTS))
    reference_filter = builder.AddSystem(reference_filter_system(n, config.reference_bandwidth, kin.time_step))
    builder.Connect(switch.get_output_port(), reference_filter.get_input_port())
    reference = builder.AddSystem(Demultiplexer([2 * n, n]))
    builder.Connect(reference_filter.get_output_port(), reference.get_input_port())

    feedforward = GPInverseDynamicsFeedforward(models.feedforward, config.control_period)
    control = add_joint_control(builder, plant, UR10_SPEC, joint_config, joints, drive,
                                reference.get_output_port(0), reference.get_output_port(1), feedforward)
    joint_split = builder.AddSystem(Demultiplexer([n, n]))
    builder.Connect(control.joint_state, joint_split.get_input_port())
    camera, identifier, controller = add_kinematic_learning(builder, plant, scene_graph,
                                                            joint_split.get_output_port(0), kin)
    builder.Connect(controller.GetOutputPort("q_des"), switch.get_input_port(CONTROLLER))
    builder.ExportInput(switch.get_port_selector_input_port(), "reference_selector")
    builder.ExportInput(controller.GetInputPort("target_pose"), "target_pose")

    monitor, measured = _add_monitor(builder, plant, control, reference.get_output_port(0), joint_split,
                                     models, config)

    period = joint_config.log_period
    loggers = {name: LogVectorOutput(port, builder, period) for name, port in (
        ("state", control.joint_state), ("reference", reference_filter.get_output_port()),
        ("measured_current", measured), ("feedforward_valid", feedforward.GetOutputPort("valid")),
        *((name, monitor.GetOutputPort(name)) for name in (
            "monitoring_signal", "threshold", "collision", "contact_joints", "valid")))}
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat,
                                                    MeshcatVisualizerParams(publish_period=config.meshcat_period))
    diagram = builder.Build()
    diagram.set_name("ur10_demo")
    return UR10Demo(diagram, plant, waypoints, reference_filter, camera, identifier, controller,
                    feedforward, monitor, loggers, visualizer)


def _add_monitor(builder, plant: MultibodyPlant, control, desired_state, joint_split, models: UR10DemoModels,
                 config: UR10DemoConfig) -> tuple[CollisionMonitor, object]:
    """The CollisionMonitor on q, q̇, q̈, the control errors against `desired_state` (2n),
    the commanded current and the measured one; returns it and the measured-current port."""
    n = control.joint_indices.size
    step = StepPredictor(models.current_model, with_variance=models.thresholds.mode == "variance")
    monitor = builder.AddSystem(CollisionMonitor(CurrentMonitor(step, models.thresholds), config.monitor_period))
    measured = _add_current_noise(builder, control.motor_current, config, n)
    errors = _add_errors(builder, desired_state, control.joint_state, n)
    for port, name in ((joint_split.get_output_port(0), "joint_position"),
                       (joint_split.get_output_port(1), "joint_velocity"),
                       (plant.get_generalized_acceleration_output_port(), "joint_acceleration"),
                       (errors.get_output_port(0), "position_error"), (errors.get_output_port(1), "velocity_error"),
                       (control.commanded_current, "commanded_current"), (measured, "motor_current")):
        builder.Connect(port, monitor.GetInputPort(name))
    return monitor, measured


def _add_current_noise(builder, current, config: UR10DemoConfig, n: int):
    """The measured current (n) [A]: `current` plus N(0, current_noise_std²) white noise
    drawn every monitor period."""
    noise = builder.AddSystem(RandomSource(RandomDistribution.kGaussian, n, config.monitor_period))
    scale = builder.AddSystem(Gain(config.current_noise_std, n))
    total = builder.AddSystem(Adder(2, n))
    builder.Connect(noise.get_output_port(), scale.get_input_port())
    builder.Connect(current, total.get_input_port(0))
    builder.Connect(scale.get_output_port(), total.get_input_port(1))
    return total.get_output_port()


def _add_errors(builder, desired_state, joint_state, n: int):
    """A Demultiplexer of the control errors e_q = q_r − q (n) [rad], ė_q (n) [rad/s]."""
    negate = builder.AddSystem(Gain(-1.0, 2 * n))
    total = builder.AddSystem(Adder(2, 2 * n))
    split = builder.AddSystem(Demultiplexer([n, n]))
    builder.Connect(joint_state, negate.get_input_port())
    builder.Connect(desired_state, total.get_input_port(0))
    builder.Connect(negate.get_output_port(), total.get_input_port(1))
    builder.Connect(total.get_output_port(), split.get_input_port())
    return split


# ---------------------------------------------------------------------------- run
def run_ur10_demo(config: UR10DemoConfig, out: Path, meshcat: bool = True) -> dict:
    """Trains (or loads from ``out/ur10_demo_models``), builds and runs the demo; writes
    the PNGs and, with `meshcat`, ``ur10_demo.html`` (StaticHtml) into `out`; returns the
    JSON-ready metrics (figures as file names relative to `out`)."""
    from robogp.diagrams.demo_ur10_figures import plot_fk_errors, plot_monitoring, plot_tracking

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    wall = {}
    start = time.perf_counter()
    models = train_ur10_demo_models(config, cache_dir=out / "ur10_demo_models")
    wall["training_s"] = time.perf_counter() - start
    viewer = Meshcat() if meshcat else None
    demo = make_ur10_demo_diagram(config, models, viewer)
    simulator, context = _start(demo)

    start = time.perf_counter()
    simulator.AdvanceTo(demo.waypoints.duration + config.switch_rest)
    structure, fk = _structure(demo, context)
    wall["waypoints_s"] = time.perf_counter() - start
    start = time.perf_counter()
    reach = [] if fk is None else _reach_targets(demo, config, simulator, structure["marker_sequence"][-1])
    wall["targets_s"] = time.perf_counter() - start
    start = time.perf_counter()
    hold_start = context.get_time()
    push = _push_now(demo, config, context)
    advance_with_pushes(simulator, demo.plant, [push], hold_start + config.hold_time,
                        joint_control_config(config).log_period)
    wall["hold_and_push_s"] = time.perf_counter() - start
    figures = {}
    if viewer is not None:
        demo.visualizer.StopRecording()
        demo.visualizer.PublishRecording()
        (out / "ur10_demo.html").write_text(viewer.StaticHtml())
        figures["animation"] = "ur10_demo.html"

    logs = {name: logger.FindLog(context) for name, logger in demo.loggers.items()}
    phases = {"waypoints": 0.0, "rest": demo.waypoints.duration,
              "targets": demo.waypoints.duration + config.switch_rest, "hold": hold_start}
    figures["monitoring"] = plot_monitoring(logs, push, out / "ur10_demo_monitoring.png").name
    figures["tracking"] = plot_tracking(logs, phases, out / "ur10_demo_tracking.png").name
    if reach:
        figures["fk_per_target"] = plot_fk_errors(reach, out / "ur10_demo_fk_targets.png").name
    start = time.perf_counter()
    pd_only = pd_only_waypoint_tracking(config, demo.waypoints)
    wall["pd_only_s"] = time.perf_counter() - start
    wall["total_s"] = sum(wall.values())
    return {"structure": structure, "fk_error": _fk_error(demo, config, fk, structure),
            "tracking": {**_tracking(logs, phases), **pd_only, "reach": reach},
            "monitoring": _monitoring(logs, push, hold_start), "phases_s": phases,
            "simulated_s": float(context.get_time()), "models_loaded": models.loaded,
            "train_s": models.train_s, "wall_s": wall, "figures": figures}


def _start(demo: UR10Demo) -> tuple[Simulator, object]:
    """A simulator at the first way-point, at rest, with the filter there; Meshcat recording."""
    context = demo.diagram.CreateDefaultContext()
    demo.diagram.GetInputPort("reference_selector").FixValue(context, AbstractValue.Make(WAYPOINTS))
    demo.diagram.GetInputPort("target_pose").FixValue(context, RigidTransform())
    q0 = demo.waypoints.waypoints[0]
    demo.plant.SetPositions(demo.plant.GetMyMutableContextFromRoot(context), q0)
    demo.reference_filter.GetMyMutableContextFromRoot(context).SetDiscreteState(np.r_[q0, np.zeros_like(q0)])
    demo.plant.get_applied_spatial_force_input_port().FixValue(
        demo.plant.GetMyMutableContextFromRoot(context), [])
    if demo.visualizer is not None:
        demo.visualizer.StartRecording()
    return Simulator(demo.diagram, context), context


def _structure(demo: UR10Demo, context) -> tuple[dict, object]:
    """The identified structure (identified on demand when it has not converged while
    moving) and the FK model, or None; the structure compared with the UR10's truth."""
    identifier_context = demo.identifier.GetMyMutableContextFromRoot(context)
    port = demo.identifier.GetOutputPort("forward_kinematics")
    estimate = demo.identifier.GetOutputPort("kinematic_structure").Eval(identifier_context)
    during_motion = port.Eval(identifier_context) is not None
    for _ in range(2):
        if port.Eval(identifier_context) is None:
            estimate = demo.identifier.identify_now(identifier_context)
    fk, s = port.Eval(identifier_context), estimate.structure
    result = {"identified": fk is not None, "converged_during_motion": during_motion,
              "samples": estimate.num_samples, "reason": None if s is None else s.reason}
    if fk is None:
        return {**result, "matches_truth": False}, None
    result.update(marker_sequence=[int(m) for m in s.marker_sequence], joint_types=list(s.joint_types),
                  joint_signals=[int(j) for j in s.joint_signals])
    result["matches_truth"] = (result["marker_sequence"] == list(range(len(UR10_MARKER_IDS)))
                               and result["joint_signals"] == list(range(6))
                               and result["joint_types"] == ["revolute"] * 6)
    return result, fk


def _reach_targets(demo: UR10Demo, config: UR10DemoConfig, simulator: Simulator, marker: int) -> list[dict]:
    """Hands the references to the kinematic controller and gives it each target for
    settle_time [s]; per target the true pose error at the start and when reached
    [x, y, z, γ, β, α] [m, rad], the FK model's error there, and e_p [m, rad]."""
    kin, context = config.kinematics, simulator.get_mutable_context()
    demo.diagram.GetInputPort("reference_selector").FixValue(context, AbstractValue.Make(CONTROLLER))
    plant_context = demo.plant.GetMyContextFromRoot(context)
    fk = demo.identifier.GetOutputPort("forward_kinematics").Eval(demo.identifier.GetMyContextFromRoot(context))
    q_targets = random_waypoints(UR10_WORKSPACE_CENTER, kin.waypoint_span, max(kin.targets, 2), kin.seed + 1)
    targets = marker_poses_at(demo.plant, q_targets[:kin.targets], marker)
    runs = []
    for X_target in targets:
        demo.diagram.GetInputPort("target_pose").FixValue(context, RigidTransform(X_target))
        start = pose_difference(marker_poses_at(demo.plant, demo.plant.GetPositions(plant_context), marker)[0],
                                X_target)
        simulator.AdvanceTo(context.get_time() + kin.settle_time)
        q = demo.plant.GetPositions(plant_context)
        true = marker_poses_at(demo.plant, q, marker)[0]
        runs.append({"start_error": start.tolist(), "error": pose_difference(true, X_target).tolist(),
                     "fk_error": pose_difference(fk.predict(q[None])[0], true).tolist(),
                     "e_p": float(demo.controller.GetOutputPort("error").Eval(
                         demo.controller.GetMyContextFromRoot(context))[0])})
    return runs


def _push_now(demo: UR10Demo, config: UR10DemoConfig, context) -> Push:
    """The push of config, push_delay [s] from now, at push_body's centre of mass and
    tangent to circles about the base axis at the present configuration."""
    q = demo.plant.GetPositions(demo.plant.GetMyContextFromRoot(context))
    direction = tangent_direction(demo.plant, q, config.push_body)
    return Push(context.get_time() + config.push_delay, config.push_duration, config.push_body,
                tuple(config.push_force * direction), body_centre(demo.plant, config.push_body))


def _fk_error(demo: UR10Demo, config: UR10DemoConfig, fk, structure: dict) -> dict | None:
    """RMSE of the FK model's pose of the last marker against the plant's on held-out
    random configurations of the region: x, y, z [m], γ, β, α [rad]; beside it the median
    absolute position error [m] (the camera's depth outliers in the FK samples make the
    errors heavy-tailed) and the spread (standard deviation) of the true positions [m]."""
    if fk is None:
        return None
    kin = config.kinematics
    q = random_waypoints(UR10_WORKSPACE_CENTER, kin.waypoint_span, config.fk_test_samples, kin.seed + 2)
    truth = marker_poses_at(demo.plant, q, structure["marker_sequence"][-1])
    errors = np.array([pose_difference(X, T) for X, T in zip(fk.predict(q), truth)])
    rmse = np.sqrt((errors ** 2).mean(axis=0))
    return {"samples": int(len(q)), "position_rmse_m": rmse[:3].tolist(), "angle_rmse_rad": rmse[3:].tolist(),
            "position_median_abs_m": np.median(np.abs(errors[:, :3]), axis=0).tolist(),
            "position_std_m": truth[:, :3, 3].std(axis=0).tolist()}


def _tracking(logs: dict, phases: dict) -> dict:
    """RMSE [rad] of q_r − q over the joints during the way-points (until the rest before
    the switch) and the whole run, per joint too."""
    time_s = logs["state"].sample_times()
    error = logs["reference"].data()[:6].T - logs["state"].data()[:6].T
    moving = time_s < phases["rest"]
    return {"waypoints_rmse_rad": float(np.sqrt((error[moving] ** 2).mean())),
            "waypoints_rmse_per_joint_rad": np.sqrt((error[moving] ** 2).mean(axis=0)).tolist(),
            "waypoints_max_error_rad": float(np.abs(error[moving]).max()),
            "run_rmse_rad": float(np.sqrt((error ** 2).mean())),
            "feedforward_always_valid": bool((logs["feedforward_valid"].data()[0, 1:] > 0.5).all())}


def pd_only_waypoint_tracking(config: UR10DemoConfig, waypoints: QuinticWaypoints) -> dict:
    """The baseline of the way-point tracking: the same `waypoints` through the same
    reference filter, tracked by PD alone (no feed-forward) on the same UR10 with drives
    and friction, simulated without the camera; RMSE of q_r − q [rad] over the joints and
    per joint."""
    reference = filtered_trajectory(waypoints, config)
    data, _ = simulate_with_pushes(reference, [], reference.duration, config=joint_control_config(config),
                                   current_noise_std=config.current_noise_std, seed=config.seed)
    error = data.position_error
    return {"pd_only_waypoints_rmse_rad": float(np.sqrt((error ** 2).mean())),
            "pd_only_waypoints_rmse_per_joint_rad": np.sqrt((error ** 2).mean(axis=0)).tolist()}


def _monitoring(logs: dict, push: Push, hold_start: float, settle: float = 1.0) -> dict:
    """Detection of the push by the monitor's collision flag (logged every 8 ms): first
    flagged time in the window and delay [s], false positives outside it (flagged
    stretches, not counting `settle` [s] after it ends), joints flagged in the window."""
    time_s = logs["collision"].sample_times()
    flag = logs["collision"].data()[0] > 0.5
    valid = logs["valid"].data()[0] > 0.5
    running = time_s > time_s[0]                                # the first log precedes the first update
    summary = detection_summary(time_s[running], flag[running], [(push.start, push.end)], settle)
    window = (time_s >= push.start) & (time_s <= push.end)
    contacts = logs["contact_joints"].data()[:, window].max(axis=1) if window.any() else np.zeros(6)
    before = running & (time_s >= hold_start) & (time_s < push.start)
    outside = running & ~((time_s >= push.start) & (time_s <= push.end + settle))
    ratio = np.zeros_like(logs["threshold"].data())
    ratio[:, running] = np.abs(logs["monitoring_signal"].data()[:, running]) / logs["threshold"].data()[:, running]
    return {"push": asdict(push), "push_start_s": push.start, "push_end_s": push.end,
            "detected": summary["detected"][0], "detection_time_s": (
                push.start + summary["delay_s"][0] if summary["detected"][0] else None),
            "delay_s": summary["delay_s"][0] if summary["detected"][0] else None,
            "false_positives": summary["false_positives"],
            "false_positive_times_s": summary["false_positive_times"],
            "collision_free_s": summary["collision_free_s"],
            "flag_in_hold_before_push": bool(flag[before].any()),
            "flag_before_push": bool(flag[running & (time_s < push.start)].any()),
            "max_ratio_outside_per_joint": ratio[:, outside].max(axis=1).tolist(),
            "max_ratio_in_push_per_joint": ratio[:, window].max(axis=1).tolist(),
            "contact_joints": [int(j) + 1 for j in np.flatnonzero(contacts > 0.5)],
            "valid_fraction": float(valid[running].mean())}
