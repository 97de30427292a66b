"""Simulating a built robot diagram and collecting its loggers into a `Dataset`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import Context, Diagram
from pydrake.systems.primitives import VectorLogSink

from robogp.diagrams.robot_diagram import RobotHandles
from robogp.models.datasets import Dataset
from robogp.models.drives import joint_torque


def simulate(diagram: Diagram, plant: MultibodyPlant, handles: RobotHandles, duration: float,
             *, html_path: Path | None = None, metadata: dict | None = None) -> Dataset:
    """Runs the loop for `duration` [s] from the reference's state at t = 0.

    Returns the logged samples with t < duration (one every log period); tau is the joint
    torque of (4.3), K_eq i − K_r² J_m q̈ − K_r² B_m q̇. With Meshcat in the diagram and
    `html_path`, writes the recording there as a standalone page (StaticHtml).
    """
    if not duration >= 0:
        raise ValueError(f"duration: expected ≥ 0 s, got {duration}")
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    _set_initial_state(plant, handles, context)
    ResetIntegratorFromFlags(simulator, "explicit_euler", plant.time_step())
    if handles.visualizer is not None:
        handles.visualizer.StartRecording()
    simulator.AdvanceTo(duration)
    if handles.visualizer is not None:
        handles.visualizer.StopRecording()
        handles.visualizer.PublishRecording()
        if html_path is not None:
            Path(html_path).write_text(handles.meshcat.StaticHtml())
    return _dataset(plant, handles, context, duration, metadata or {})


def _set_initial_state(plant: MultibodyPlant, handles: RobotHandles, context: Context) -> None:
    plant_context = plant.GetMyMutableContextFromRoot(context)
    q, qd, _ = handles.trajectory.evaluate([0.0])
    positions = plant.GetPositions(plant_context)
    velocities = plant.GetVelocities(plant_context)
    positions[handles.joint_indices] = q[0]
    velocities[handles.joint_indices] = qd[0]
    plant.SetPositions(plant_context, positions)
    plant.SetVelocities(plant_context, velocities)


def _dataset(plant: MultibodyPlant, handles: RobotHandles, context: Context, duration: float,
             metadata: dict) -> Dataset:
    def samples(logger: VectorLogSink) -> tuple[np.ndarray, np.ndarray]:
        log = logger.FindLog(context)
        keep = log.sample_times() < duration - 1e-9
        return log.sample_times()[keep], log.data()[:, keep].T

    joints, nq = handles.joint_indices, plant.num_positions()
    time, state = samples(handles.state_logger)
    q, qd = state[:, joints], state[:, nq + joints]
    desired = samples(handles.desired_state_logger)[1]
    qdd = samples(handles.acceleration_logger)[1][:, joints]
    current = samples(handles.motor_current_logger)[1]
    n = joints.size
    friction = (np.zeros_like(q) if handles.friction_logger is None
                else samples(handles.friction_logger)[1])
    return Dataset(
        time=time, q=q, qd=qd, qdd=qdd, tau=joint_torque(handles.drive, current, qd, qdd),
        motor_current=current, commanded_current=samples(handles.commanded_current_logger)[1],
        position_error=desired[:, :n] - q, velocity_error=desired[:, n:] - qd,
        friction_torque=friction, metadata=metadata)
