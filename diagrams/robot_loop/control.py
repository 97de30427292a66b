"""``robogp control``: the demo's controller in its own process, driven by a robot's status over LCM.

```
status ─ IiwaStatusReceiver ─ q, q̇ ─┬ PD on the reference errors ───┐
reference q_r, q̇_r, q̈_r ────────────┼ GPInverseDynamicsFeedforward ──┴ + ─ CollisionReaction ─ torque
                                     └ q̈ (DiscreteDerivative of q̇), e_q, ė_q,
torque_commanded / K_eq, torque_measured / K_eq, measurement_time ─ CollisionMonitor ─ collision ─┘
torque, the status time ─ IiwaCommandSender ─ command (echoes the status time)
resume ─ CollisionReaction
```

The driven loop (`Controller.run`): it blocks on the status (for at most `poll_ms`),
advances the Diagram to the status time (plus an offset that only grows, so that the
Diagram's time never goes back, e.g. when the robot restarts) and publishes the
command; a jump of more than RESYNC_S (the first status, a stall) moves the Diagrams'
time there instead of stepping through it. The blocks update every status period, the
monitor at the demo's monitor period with `measurement_time` the status time and
`max_age` = `stale_ms`. The monitor's Diagram steps after the command, in a child process
(`monitor_link.MonitorProcess`, the default) or in the loop (`InlineMonitor`); the
reaction reads its newest answer.

When no status has come for `stale_ms`, each poll advances the Diagram by the wall time
elapsed since the last status: the monitor's age check sets `valid` 0 and `collision` 1
(the loop applies it at once, not waiting for the monitor's next update), the reaction
holds (the demo's reflex about where the arm was), and the hold command is published.
A status that fails its check (`decode_status`: NaN, the wrong num_joints) is dropped and
counted; that cycle advances one period with the last good status, recorded with `valid`
0, and `measurement_time` NaN until the monitor's next update, whose `valid` is then 0 too
(collision 1: the reaction holds). Control resumes only on `resume` (a message on
RESUME_CHANNEL or SIGUSR1), never by a timer (a resume while nothing holds is dropped);
the reference then carries on from where it was when the hold began. The reaction sees
the monitor's collision from the first command on (before it, the robot's brake holds).
The first statuses only run the Diagrams (the robot brakes until the first command):
after `arm_cycles` the reference is made from the arm's q (it starts ARM_LEAD_S later:
the demo's way-points through the demo's reference filter, then a rest at the last one),
after as many again the commands begin.
"""

from __future__ import annotations

import math
import signal
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from drake import lcmt_iiwa_command, lcmt_iiwa_status
from pydrake.lcm import DrakeLcm
from pydrake.manipulation import IiwaCommandSender, IiwaControlMode, IiwaStatusReceiver
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.lcm import _Serializer_
from pydrake.systems.primitives import (
    Adder,
    Demultiplexer,
    DiscreteDerivative,
    Gain,
    MatrixGain,
    Multiplexer,
    PassThrough,
)
from pydrake.trajectories import PiecewisePolynomial

from robogp.diagrams.demo.config import FilteredTrajectory, RobotDemoConfig, filtered_trajectory, joint_control_config
from robogp.diagrams.demo.robot import demo_reflex
from robogp.diagrams.demo.setup import DemoRobot
from robogp.diagrams.demo.training import RobotDemoModels, demo_observer, demo_waypoints
from robogp.diagrams.robot_loop.messages import (
    COMMAND_CHANNEL,
    DEFAULT_URL,
    RESUME_CHANNEL,
    STATUS_CHANNEL,
    decode_status,
)
from robogp.diagrams.robot_loop.monitor_link import InlineMonitor, MonitorPorts, MonitorProcess
from robogp.diagrams.robot_loop.setup import faults_since, page_faults, realtime_priority
from robogp.models.collision import CurrentMonitor, GravityCompensation, HeldMonitor, StepPredictor
from robogp.models.kinematics.waypoints import waypoint_trajectory
from robogp.models.trajectories import QuinticWaypoints
from robogp.systems.collision_monitor import CollisionMonitor
from robogp.systems.collision_reaction import CollisionReaction
from robogp.systems.gp_inverse_dynamics_feedforward import GPInverseDynamicsFeedforward

FINAL_REST_S = 3.0           # s of rest after the last way-point, so that the filter settles there
ARM_LEAD_S = 0.5             # s from the reference's making to its start (the first commands meet it at rest)
RESYNC_S = 0.05              # s: a longer advance moves the Diagrams' time instead (`Controller._resync`)


@dataclass
class ControlConfig:
    """The control process (SI units): lcm URL; duration [s] of wall time from the first
    command; wait_s [s] for the first status (and then the first command) at most; period [s] of the status (the
    blocks' update period); stale_ms [ms] without a status before the Diagram advances by
    the wall time (also the monitor's max_age); poll_ms [ms], the longest wait for a
    status; arm_cycles: statuses handled before the reference is made from the arm's q
    (the robot still brakes), and as many again before the first command;
    realtime_priority and cpu
    (`realtime_priority`; −1: the last allowed core); monitor_process: the monitor in a child
    process (`MonitorProcess`), else in the loop (`InlineMonitor`); monitor_pending: more of
    the child's answers outstanding than this mean no valid monitor and a collision."""

    lcm: str = DEFAULT_URL
    duration: float = 10.0
    wait_s: float = 120.0
    period: float = 1e-3
    stale_ms: float = 3.0
    poll_ms: int = 1
    arm_cycles: int = 100
    realtime_priority: bool = False
    cpu: int = -1
    monitor_process: bool = True
    monitor_pending: int = 10

    def __post_init__(self) -> None:
        checks = (("duration", self.duration > 0, "> 0 s"), ("period", self.period > 0, "> 0 s"),
                  ("stale_ms", self.stale_ms > 1e3 * self.period, f"> the period, {1e3 * self.period} ms"),
                  ("poll_ms", isinstance(self.poll_ms, int) and self.poll_ms >= 1, "an integer ≥ 1 ms"),
                  ("monitor_pending", isinstance(self.monitor_pending, int) and self.monitor_pending >= 1,
                   "an integer ≥ 1"))
        for name, ok, expected in checks:
            if not ok:
                raise ValueError(f"ControlConfig.{name}: expected {expected}, got {getattr(self, name)}")


@dataclass(frozen=True)
class ControlDiagram:
    """The built controller, two Diagrams stepped one after the other on each status:
    `task` — inputs status (lcmt_iiwa_status), reference [q_r; q̇_r; q̈_r] (3n) [rad, rad/s,
    rad/s²], collision (1), resume (1); outputs command
    (lcmt_iiwa_command), reacting, feedforward_valid (1 each), joint_state [q; q̇] (2n),
    reference [q_r; q̇_r] (2n) — and `monitor` — inputs status, desired_state [q_r; q̇_r]
    (2n), measurement_time (1) [s]; outputs valid, collision (1 each). The task's command
    goes out before the monitor's update (which only the reaction's next update reads)."""

    task: Diagram
    monitor_diagram: Diagram
    feedforward: GPInverseDynamicsFeedforward
    monitor: CollisionMonitor
    reaction: CollisionReaction
    num_joints: int


def build_control(robot: DemoRobot, demo: RobotDemoConfig, models: RobotDemoModels,
                  config: ControlConfig) -> ControlDiagram:
    """The Diagrams of the module docstring."""
    n, period = robot.num_joints, config.period
    joint_config = joint_control_config(robot.spec, demo)
    builder = DiagramBuilder()
    receiver = builder.AddSystem(IiwaStatusReceiver(n))
    builder.ExportInput(receiver.get_input_port(), "status")
    q, qd = receiver.GetOutputPort("position_measured"), receiver.GetOutputPort("velocity_estimated")
    state = builder.AddSystem(Multiplexer([n, n]))
    builder.Connect(q, state.get_input_port(0))
    builder.Connect(qd, state.get_input_port(1))
    desired = builder.AddSystem(Demultiplexer([2 * n, n]))
    builder.ExportInput(desired.get_input_port(), "reference")
    feedforward = builder.AddSystem(GPInverseDynamicsFeedforward(models.feedforward, period))
    builder.Connect(desired.get_output_port(0), feedforward.GetInputPort("desired_state"))
    builder.Connect(desired.get_output_port(1), feedforward.GetInputPort("desired_acceleration"))
    kp, kd = (np.asarray(getattr(joint_config, name) or getattr(robot.spec, name), dtype=np.float64)
              for name in ("kp", "kd"))
    pd = builder.AddSystem(MatrixGain(np.hstack([np.diag(kp), np.diag(kd)])))      # Kp e_q + Kd ė_q
    builder.Connect(_errors(builder, desired.get_output_port(0), state.get_output_port(), n), pd.get_input_port())
    task = builder.AddSystem(Adder(2, n))
    builder.Connect(pd.get_output_port(), task.get_input_port(0))
    builder.Connect(feedforward.GetOutputPort("torque"), task.get_input_port(1))
    reaction = builder.AddSystem(CollisionReaction(demo_reflex(robot, joint_config, demo),
                                                   GravityCompensation(robot.regressor_urdf), period))
    for port, name in ((task.get_output_port(), "task_torque"), (q, "joint_position"), (qd, "joint_velocity")):
        builder.Connect(port, reaction.GetInputPort(name))
    builder.ExportInput(reaction.GetInputPort("collision"), "collision")
    builder.ExportInput(reaction.GetInputPort("resume"), "resume")
    sender = builder.AddSystem(IiwaCommandSender(n, IiwaControlMode.kTorqueOnly))
    builder.Connect(reaction.GetOutputPort("torque"), sender.GetInputPort("torque"))
    builder.Connect(receiver.GetOutputPort("time_measured"), sender.GetInputPort("time"))
    builder.ExportOutput(sender.get_output_port(), "command")
    for port, name in ((reaction.GetOutputPort("reacting"), "reacting"),
                       (feedforward.GetOutputPort("valid"), "feedforward_valid"),
                       (state.get_output_port(), "joint_state"), (desired.get_output_port(0), "reference")):
        builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name(f"{robot.name}_control")
    monitor_diagram, monitor = _monitor_diagram(robot, demo, models, config)
    return ControlDiagram(diagram, monitor_diagram, feedforward, monitor, reaction, n)


def _monitor_diagram(robot: DemoRobot, demo: RobotDemoConfig, models: RobotDemoModels,
                     config: ControlConfig) -> tuple[Diagram, CollisionMonitor]:
    """The demo's held CollisionMonitor on the status: q, q̇, q̈ (the backward difference
    of q̇), the control errors against desired_state, the commanded and measured currents
    (the status torques over K_eq), measurement_time; max_age stale_ms."""
    n = robot.num_joints
    builder = DiagramBuilder()
    receiver = builder.AddSystem(IiwaStatusReceiver(n))
    builder.ExportInput(receiver.get_input_port(), "status")
    step = StepPredictor(models.current_model, with_variance=models.thresholds.mode == "variance")
    held = HeldMonitor(CurrentMonitor(step, models.thresholds), demo_observer(robot, demo),
                       models.observer_thresholds)
    monitor = builder.AddSystem(CollisionMonitor(held, demo.monitor_period, max_age=1e-3 * config.stale_ms))
    builder.ExportInput(monitor.GetInputPort("measurement_time"), "measurement_time")
    state = builder.AddSystem(Multiplexer([n, n]))
    builder.Connect(receiver.GetOutputPort("position_measured"), state.get_input_port(0))
    builder.Connect(receiver.GetOutputPort("velocity_estimated"), state.get_input_port(1))
    desired = builder.AddSystem(PassThrough(2 * n))
    builder.ExportInput(desired.get_input_port(), "desired_state")
    errors = builder.AddSystem(Demultiplexer([n, n]))
    builder.Connect(_errors(builder, desired.get_output_port(), state.get_output_port(), n), errors.get_input_port())
    acceleration = builder.AddSystem(DiscreteDerivative(n, config.period))
    builder.Connect(receiver.GetOutputPort("velocity_estimated"), acceleration.get_input_port())
    to_current = np.diag(1.0 / robot.spec.drive.current_to_torque)
    for torque, name in (("torque_commanded", "commanded_current"), ("torque_measured", "motor_current")):
        gain = builder.AddSystem(MatrixGain(to_current))
        builder.Connect(receiver.GetOutputPort(torque), gain.get_input_port())
        builder.Connect(gain.get_output_port(), monitor.GetInputPort(name))
    for port, name in ((receiver.GetOutputPort("position_measured"), "joint_position"),
                       (receiver.GetOutputPort("velocity_estimated"), "joint_velocity"),
                       (acceleration.get_output_port(), "joint_acceleration"),
                       (errors.get_output_port(0), "position_error"), (errors.get_output_port(1), "velocity_error")):
        builder.Connect(port, monitor.GetInputPort(name))
    for name in ("valid", "collision"):
        builder.ExportOutput(monitor.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name(f"{robot.name}_monitor")
    return diagram, monitor


def _errors(builder: DiagramBuilder, desired: OutputPort, state: OutputPort, n: int) -> OutputPort:
    """[e_q; ė_q] = desired − state (2n) [rad, rad/s]."""
    negate = builder.AddSystem(Gain(-1.0, 2 * n))
    total = builder.AddSystem(Adder(2, 2 * n))
    builder.Connect(state, negate.get_input_port())
    builder.Connect(desired, total.get_input_port(0))
    builder.Connect(negate.get_output_port(), total.get_input_port(1))
    return total.get_output_port()


def loop_filtered(robot: DemoRobot, demo: RobotDemoConfig, q0: np.ndarray) -> FilteredTrajectory:
    """The reference from t = 0: from q0 [rad] through the demo's way-points and the demo's
    reference filter, ending at rest at the last one (FINAL_REST_S)."""
    waypoints = demo_waypoints(robot, demo)
    points = np.vstack([q0, waypoints.waypoints, waypoints.waypoints[-1]])
    approach = waypoint_trajectory(points[:2], max_joint_speed=robot.max_joint_speed).durations
    durations = np.r_[approach, waypoints.durations, FINAL_REST_S]
    return filtered_trajectory(QuinticWaypoints(points, durations), demo)


def reference_at(reference: FilteredTrajectory, t: float) -> np.ndarray:
    """[q_r; q̇_r; q̈_r] (3n) at t [s] of `reference` (its sample at or before t; its first
    before it starts, its last, at rest, after it ends)."""
    k = int(math.floor(t / reference.period + 1e-9))
    if k >= len(reference.q):
        return np.concatenate((reference.q[-1], np.zeros(2 * reference.num_joints)))
    k = max(k, 0)
    return np.concatenate((reference.q[k], reference.qd[k], reference.qdd[k]))


def loop_reference(robot: DemoRobot, demo: RobotDemoConfig, q0: np.ndarray, start: float) -> PiecewisePolynomial:
    """`loop_filtered` from `start` [s] as a trajectory (linear between its samples, then
    at rest), for a TrajectorySource."""
    filtered = loop_filtered(robot, demo, q0)
    times = start + filtered.period * np.arange(len(filtered.q))
    values = np.hstack([filtered.q, filtered.qd, filtered.qdd])
    rest = np.r_[filtered.q[-1], np.zeros(2 * robot.num_joints)]
    return PiecewisePolynomial.FirstOrderHold(np.r_[times, times[-1] + 1e6], np.vstack([values, rest]).T)


class Controller:
    """The control process on `lcm` (module docstring): `cycle` handles one status,
    `stale_cycle` one poll without, `run` is the driven loop on the wall clock (`clock`, s)."""

    def __init__(self, robot: DemoRobot, demo: RobotDemoConfig, models: RobotDemoModels, config: ControlConfig,
                 lcm: DrakeLcm, clock: Callable[[], float] = time.perf_counter):
        self.robot, self.demo, self.config, self.lcm, self.clock = robot, demo, config, lcm, clock
        self.parts = build_control(robot, demo, models, config)
        self.n, task, monitor = self.parts.num_joints, self.parts.task, self.parts.monitor_diagram
        self._status_serializer = _Serializer_[lcmt_iiwa_status]()
        self._command_serializer = _Serializer_[lcmt_iiwa_command]()
        self._status_value = self._status_serializer.CreateDefaultValue()
        self._ports = {name: task.GetInputPort(name) for name in ("status", "reference", "collision", "resume")}
        self._monitor_ports = {name: monitor.GetInputPort(name) for name in (
            "status", "desired_state", "measurement_time")}
        self._outputs = {name: task.GetOutputPort(name) for name in ("command", "reacting", "joint_state", "reference")}
        self._warm_up()
        self.simulator, monitor_simulator = Simulator(task), Simulator(monitor)
        self.context = self.simulator.get_mutable_context()
        home = _status_at(robot.home)
        self._status_bytes = home.encode()
        self._fix_inputs(self.context, monitor_simulator.get_mutable_context(), home)
        self._flags = {"collision": 0.0, "resume": 0.0}          # as `_fix_inputs` fixed them
        self.simulator.Initialize()
        monitor_simulator.Initialize()
        ports = MonitorPorts(monitor_simulator, *self._monitor_ports.values(),
                             *(monitor.GetOutputPort(name) for name in ("valid", "collision")))
        self.monitor = (MonitorProcess(ports, config.monitor_pending) if config.monitor_process
                        else InlineMonitor(ports))
        self._monitor_latest = self.monitor.latest()
        self.counts = {name: 0 for name in ("statuses_handled", "statuses_dropped", "statuses_skipped",
                                            "commands_sent", "stale_events", "stale_cycles", "resumes", "resyncs")}
        self.drop_reasons: dict[str, int] = {}
        self.records: dict[str, list] = {name: [] for name in (
            "status_time", "time", "wall", "step_us", "cycle_us", "valid", "collision", "reacting", "stale",
            "armed", "error_sq")}
        self.stale_episodes: list[dict] = []
        self.realtime: dict = {}
        self._faults_start: dict[str, int] | None = None
        self._inbox: list[tuple[bytes, float]] = []
        self._offset = 0.0                  # s: Diagram time − status time
        self._last: tuple[float, float] | None = None      # (Diagram time, wall time) of the last good status
        self._nan_until = -math.inf         # s: measurement_time NaN while the Diagram's time is ≤ this
        self._resume = False
        self._hold_start: float | None = None
        self._reference: FilteredTrajectory | None = None
        self._reference_start: float | None = None        # s: Diagram time of its t = 0, shifted by the holds
        self._first_command_wall: float | None = None
        self._stop = False
        self.on_first_status: Callable[[Controller], None] | None = None     # e.g. a "running" note
        lcm.Subscribe(STATUS_CHANNEL, lambda data: self._inbox.append((data, self.clock())))
        lcm.Subscribe(RESUME_CHANNEL, lambda data: self.request_resume())

    @property
    def time(self) -> float:
        return self.context.get_time()

    def output(self, name: str) -> np.ndarray:
        """An exported vector output now: valid, collision (the monitor's newest answer),
        reacting, joint_state, reference."""
        if name in ("valid", "collision"):
            return np.array([self._monitor_latest[name == "collision"]])
        return self._outputs[name].Eval(self.context)

    def _fix_inputs(self, context: Context, monitor_context: Context, message: lcmt_iiwa_status) -> None:
        """Both Diagrams' inputs at `message`, no collision, no resume, no measurement time."""
        self._status_serializer.Deserialize(message.encode(), self._status_value)
        self._ports["status"].FixValue(context, self._status_value)
        self._ports["reference"].FixValue(context, np.r_[message.joint_position_measured, np.zeros(2 * self.n)])
        self._ports["collision"].FixValue(context, [0.0])
        self._ports["resume"].FixValue(context, [0.0])
        self._monitor_ports["status"].FixValue(monitor_context, self._status_value)
        self._monitor_ports["desired_state"].FixValue(monitor_context, np.r_[message.joint_position_measured,
                                                                             np.zeros(self.n)])
        self._monitor_ports["measurement_time"].FixValue(monitor_context, [np.nan])

    def _warm_up(self, cycles: int = 8) -> None:
        """A few cycles on contexts of their own, at rest, moving, and reacting, so that the
        first live cycles find every compiled path and cache ready."""
        for speed, collision in ((0.0, 0.0), (0.2, 0.0), (0.2, 1.0)):          # the reflex's path too
            task = Simulator(self.parts.task)
            monitor = Simulator(self.parts.monitor_diagram)
            message = _status_at(self.robot.home)
            message.joint_velocity_estimated = [speed] * self.n
            self._fix_inputs(task.get_mutable_context(), monitor.get_mutable_context(), message)
            self._ports["collision"].FixValue(task.get_mutable_context(), [collision])
            for k in range(cycles):
                self._monitor_ports["measurement_time"].FixValue(monitor.get_mutable_context(),
                                                                 [k * self.config.period])
                task.AdvanceTo(k * self.config.period)
                self._outputs["command"].EvalAbstract(task.get_context())
                monitor.AdvanceTo(k * self.config.period)

    def request_resume(self, *_: object) -> None:
        """The resume command (also a signal handler): the task comes back at the reaction's
        next update with no collision reported."""
        self._resume = True

    def stop(self, *_: object) -> None:
        """Ends `run` after the present cycle (a signal handler)."""
        self._stop = True

    def handle(self, timeout_ms: int) -> bool:
        """Waits up to `timeout_ms` for messages; runs one cycle on the newest status (the
        older ones counted as skipped) or, after stale_ms without one, a stale cycle.
        Returns whether a status came."""
        if not self._inbox:
            self.lcm.HandleSubscriptions(timeout_ms)
        while self.lcm.HandleSubscriptions(0) > 0:         # everything queued: the newest status wins
            pass
        if self._inbox:
            self.counts["statuses_skipped"] += len(self._inbox) - 1
            data, received = self._inbox[-1]
            self._inbox.clear()
            self.cycle(data, received)
            return True
        if self._last is not None and self.clock() - self._last[1] > 1e-3 * self.config.stale_ms:
            self.stale_cycle()
        return False

    def cycle(self, data: bytes, received: float) -> None:
        """One status: checked, the Diagram advanced to its time (+ offset), the command
        published; a status that fails its check is dropped and counted (module docstring)."""
        start = self.clock()
        message, reason = decode_status(data, self.n)
        floor = self.time + self.config.period
        if message is None:
            self.counts["statuses_dropped"] += 1
            self.drop_reasons[reason] = self.drop_reasons.get(reason, 0) + 1
            period = self.demo.monitor_period
            self._nan_until = period * math.ceil(self.time / period - 1e-9)
            self._advance(floor, start, status_time=math.nan, stale=False, message_valid=False)
            return
        status_time = 1e-6 * message.utime
        if status_time + self._offset < floor - 1e-9:
            self._offset = floor - status_time
        self._status_serializer.Deserialize(data, self._status_value)
        self._status_bytes = data
        self._ports["status"].FixValue(self.context, self._status_value)
        if self.records["stale"] and self.records["stale"][-1]:
            self.stale_episodes[-1]["status_back_wall"] = received
        self._last = (status_time + self._offset, received)
        self.counts["statuses_handled"] += 1
        self._advance(status_time + self._offset, start, status_time=status_time, stale=False)

    def stale_cycle(self) -> None:
        """No status for stale_ms: the Diagram advanced by the wall time since the last one."""
        start = self.clock()
        target = self._last[0] + (start - self._last[1])
        if target <= self.time + 1e-6:
            return
        episode_open = self.records["stale"] and self.records["stale"][-1]
        if not episode_open:
            self.counts["stale_events"] += 1
            self.stale_episodes.append({"last_status_wall": self._last[1], "first_stale_wall": start,
                                        "detected_wall": None, "detected_time": None})
        self.counts["stale_cycles"] += 1
        self._advance(target, start, status_time=math.nan, stale=True)

    def _advance(self, target: float, start: float, *, status_time: float, stale: bool,
                 message_valid: bool = True) -> None:
        """Both Diagrams to `target` [s]: the task's first and its command published, then
        the monitor's (its collision reaches the reaction at the next cycle). The cycle's
        record is valid when the monitor's output is and the status was (`message_valid`)."""
        measured = self._last[0] if self._last is not None else math.nan
        if self.time <= self._nan_until + 1e-9:
            measured = math.nan
        self._monitor_latest = self._monitor_output(stale)
        commanding = self.counts["commands_sent"] > 0      # before: the robot's own brake holds it
        self._fix_flag("collision", float(self.output("collision")[0]) if commanding else 0.0)
        if self._reference is not None:
            value = reference_at(self._reference, target - self._reference_start)
            self._ports["reference"].FixValue(self.context, value)
        self._fix_flag("resume", 1.0 if self._resume else 0.0)
        was_reacting = self.output("reacting")[0] > 0.5
        if target - self.time > RESYNC_S:
            self._resync(target)
        self.simulator.AdvanceTo(target)
        handled = self.counts["statuses_handled"]
        if handled >= 2 * self.config.arm_cycles and self.monitor.ready:
            command = self._command_serializer.Serialize(self._outputs["command"].EvalAbstract(self.context))
            self.lcm.Publish(COMMAND_CHANNEL, command)
            self.counts["commands_sent"] += 1
            if self._first_command_wall is None:
                self._first_command_wall = self.clock()
        elif handled >= self.config.arm_cycles and self._reference_start is None:
            self.start_reference(self.output("joint_state")[:self.n].copy(), self.time + ARM_LEAD_S)
        sent = self.clock()
        reference = self.output("reference")
        self.monitor.submit(target, self._status_value, self._status_bytes, reference, measured)
        self._monitor_latest = self._monitor_output(stale)
        now = self.clock()
        valid, collision = self.output("valid")[0] if message_valid else 0.0, self.output("collision")[0]
        reacting = self.output("reacting")[0] > 0.5
        self._track_hold(was_reacting, reacting)
        if stale and self.stale_episodes[-1]["detected_wall"] is None and valid < 0.5:
            self.stale_episodes[-1].update(detected_wall=now, detected_time=self.time)
        x = self.output("joint_state")
        for name, value in (("status_time", status_time), ("time", self.time), ("wall", start),
                            ("step_us", 1e6 * (sent - start)), ("cycle_us", 1e6 * (now - start)),
                            ("valid", valid), ("collision", collision), ("reacting", float(reacting)),
                            ("stale", stale), ("armed", self.counts["statuses_handled"] > 2 * self.config.arm_cycles),
                            ("error_sq", float(np.sum((reference[:self.n] - x[:self.n]) ** 2)))):
            self.records[name].append(value)

    def _fix_flag(self, name: str, value: float) -> None:
        """Fixes the task's 1-vector input `name` (collision, resume) to `value` where it
        changed: an unchanged FixValue still invalidates every cache downstream of it."""
        if self._flags.get(name) != value:
            self._ports[name].FixValue(self.context, [value])
            self._flags[name] = value

    def _monitor_output(self, stale: bool) -> tuple[float, float]:
        """The monitor's newest (valid, collision); in a stale cycle (0, 1) at once: the
        monitor's own age check, which its next update (and the child's answer) would give
        a few ms later."""
        return (0.0, 1.0) if stale else self.monitor.latest()

    def _resync(self, target: float) -> None:
        """Both Diagrams moved to one period before `target` [s] without the events between
        (the first status, or a gap longer than RESYNC_S): a long AdvanceTo would fall
        behind the statuses that keep coming."""
        self.counts["resyncs"] += 1
        self.context.SetTime(target - self.config.period)
        self.simulator.Initialize()
        self.monitor.resync(target - self.config.period)

    def _track_hold(self, was_reacting: bool, reacting: bool) -> None:
        """Notes when a hold begins; when the task comes back, the reference is shifted by
        the hold's length (it carries on from where it was) and the resume command is spent."""
        if not (reacting or was_reacting):
            self._resume = False                           # a resume with no hold to end is spent
        if reacting and not was_reacting:
            self._hold_start = self.time
        elif was_reacting and not reacting:
            self.counts["resumes"] += 1
            self._resume = False
            if self._reference_start is not None and self._hold_start is not None:
                self._reference_start += self.time - self._hold_start

    def start_reference(self, q0: np.ndarray, start: float) -> None:
        """The reference (`loop_filtered`) from q0 [rad] at the Diagram time `start` [s]."""
        self._reference = loop_filtered(self.robot, self.demo, q0)
        self._reference_start = start

    def run(self) -> dict:
        """The driven loop for config.duration [s] of wall time from the first command
        (the first good status, then the first command, each waited for config.wait_s at
        most); SIGTERM, SIGINT end it, SIGUSR1 resumes. Returns `summary`."""
        for name in (signal.SIGTERM, signal.SIGINT):
            signal.signal(name, self.stop)
        signal.signal(signal.SIGUSR1, self.request_resume)
        with realtime_priority(self.config.realtime_priority, self.config.cpu) as state:
            self.realtime = dict(state)
            self._faults_start = page_faults()
            try:
                if self._first_status(self.clock() + self.config.wait_s):
                    deadline = self.clock() + self.config.wait_s
                    while not self._stop and not self._done(deadline):
                        self.handle(self.config.poll_ms)
            finally:
                self.monitor.close()
        return self.summary()

    def _done(self, deadline: float) -> bool:
        """config.duration [s] after the first command, or no command by `deadline` [s]."""
        if self._first_command_wall is None:
            return self.clock() >= deadline
        return self.clock() >= self._first_command_wall + self.config.duration

    def _first_status(self, end: float) -> bool:
        """Waits for the first good status (until the wall time `end`), starts the reference
        from its q and handles it; False when none came."""
        while not self._stop and self.clock() < end:
            self.lcm.HandleSubscriptions(self.config.poll_ms)
            while self._inbox:
                data, received = self._inbox.pop(0)
                message, _ = decode_status(data, self.n)
                if message is not None:
                    self._inbox.clear()
                    self.cycle(data, received)
                    if self.on_first_status is not None:
                        self.on_first_status(self)
                    return True
                self.cycle(data, received)
        return False

    def summary(self) -> dict:
        """The counts, the step times [µs] (status in → command out) and cycle times (with
        the monitor's update) as p50, p99, max, the fraction of cycles valid, the stale
        episodes (wall times, s) and the priority set."""
        def spread(values: list[float]) -> dict:
            array = np.asarray(values)
            if not array.size:
                return {"p50": None, "p99": None, "max": None}
            return {"p50": float(np.median(array)), "p99": float(np.percentile(array, 99)), "max": float(array.max())}

        valid = np.asarray(self.records["valid"])
        return {**self.counts, "drop_reasons": self.drop_reasons, "step_us": spread(self.records["step_us"]),
                "monitor": {"process": self.config.monitor_process, "overruns": self.monitor.overruns},
                "page_faults_in_loop": faults_since(self._faults_start) if self._faults_start else None,
                "cycle_us": spread(self.records["cycle_us"]),
                "valid_fraction": float((valid > 0.5).mean()) if valid.size else None,
                "stale_episodes": self.stale_episodes, "realtime": self.realtime, "config": asdict(self.config),
                "robot": self.robot.name, "joints": self.n, "time_s": self.time}

    def save_records(self, path: Path) -> Path:
        """The per-cycle records (status time, Diagram time, wall time [s], step [µs],
        valid, collision, reacting, stale, |q_r − q|² [rad²]) as a compressed .npz."""
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **{name: np.asarray(values, dtype=np.float64)
                                     for name, values in self.records.items()})
        return path


def _status_at(q: np.ndarray) -> lcmt_iiwa_status:
    """A status of the arm at rest at q [rad], no torque (the receiver's value before the first)."""
    message = lcmt_iiwa_status()
    n = len(q)
    message.num_joints = n
    message.joint_position_measured = list(map(float, q))
    message.joint_position_commanded = list(map(float, q))
    for name in ("joint_velocity_estimated", "joint_position_ipo", "joint_torque_measured",
                 "joint_torque_commanded", "joint_torque_external"):
        setattr(message, name, [0.0] * n)
    return message
