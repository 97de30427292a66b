"""``robogp robot-sim``: a simulated robot that stands in for a robot's driver on LCM.

```
command_torque, command_time (the last lcmt_iiwa_command) ─ CommandWatchdog ─ torque
   ─ 1/K_eq ─ commanded current ─ saturation ─ motor current ─ K_eq (+ JointFriction) ─ plant
plant ─ q, q̇ ─────────────────────────────────────────┐
K_eq × commanded current, K_eq × (motor current + noise) ┴ IiwaStatusSender ─ status
```

The plant is the demo's (drives and friction, its 1 ms step), started at rest at the
robot's home; a `Simulator` at real-time rate 1.0 advances it one status period at a
time, and that is the loop's clock: every period the status (`lcmt_iiwa_status`, n
joints; `utime` the plant's time; `joint_torque_measured` and `joint_torque_commanded`
the measured and commanded motor currents times K_eq = K_τ K_r) goes out, and the newest
command that came in meanwhile is applied. The watchdog brakes the arm when the command
in hand echoes a status older than `watchdog_ms` (the brake latches until the process
restarts); until the first command the arm is held the same way. With `push`, the
demo's scripted push (`push_load` of the most loaded joint's effort limit, at the link two
thirds along the chain, tangent about the base axis) starts `push_time` after the first
command. The run lasts `duration` of plant time from the first command. The fault
options drop `drop_percent` % of the statuses at random and delay the others by
`delay_ms`. While it waits for the next period it handles the commands as they come
and times each status's round trip (wall time, `time.perf_counter`).
"""

from __future__ import annotations

import json
import signal
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from drake import lcmt_iiwa_status
from pydrake.common import RandomDistribution
from pydrake.lcm import DrakeLcm
from pydrake.manipulation import IiwaStatusSender
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.lcm import _Serializer_
from pydrake.systems.primitives import (
    Adder,
    ConstantVectorSource,
    Demultiplexer,
    Gain,
    MatrixGain,
    RandomSource,
)

from robogp.diagrams.collision_scenario import Push, body_centre, tangent_direction
from robogp.diagrams.demo.config import RobotDemoConfig, joint_control_config
from robogp.diagrams.demo.robot import push_force
from robogp.diagrams.demo.setup import DemoRobot
from robogp.diagrams.robot_diagram import add_drive, add_robot_plant
from robogp.diagrams.robot_loop.messages import (
    COMMAND_CHANNEL,
    DEFAULT_URL,
    STATUS_CHANNEL,
    RobotLoopError,
    decode_command,
    open_lcm,
)
from robogp.diagrams.robot_loop.setup import faults_since, page_faults
from robogp.models.collision.reaction import GravityCompensation, Reflex
from robogp.systems.command_watchdog import BRAKED, RUNNING, CommandWatchdog

SLIP_S = 0.002           # s behind the wall clock after which the loop re-bases it (a stall: no catch-up burst)
POLL_S = 5e-5            # s between polls of the LCM while waiting for the next period


@dataclass
class RobotSimConfig:
    """The robot-sim process (SI units): lcm URL; duration [s] of plant time from the first
    command; wait_s [s] of plant time for the first command at most; period [s] of
    the status; watchdog_ms [ms]; push and push_time [s] (None: 0.8 duration);
    (after the first command); drop_percent [%] and delay_ms [ms] of the status fault option; realtime_rate of the
    Simulator (0: as fast as it goes); realtime_priority and cpu (`realtime_priority`);
    seed of the fault option's draws (the current noise is the demo's)."""

    lcm: str = DEFAULT_URL
    duration: float = 10.0
    wait_s: float = 120.0
    period: float = 1e-3
    watchdog_ms: float = 5.0
    push: bool = False
    push_time: float | None = None
    drop_percent: float = 0.0
    delay_ms: float = 0.0
    realtime_rate: float = 1.0
    realtime_priority: bool = False
    cpu: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        checks = (("duration", self.duration > 0, "> 0 s"), ("period", self.period > 0, "> 0 s"),
                  ("watchdog_ms", self.watchdog_ms > 0, "> 0 ms"),
                  ("drop_percent", 0 <= self.drop_percent < 100, "in [0, 100) %"),
                  ("delay_ms", self.delay_ms >= 0, "≥ 0 ms"), ("realtime_rate", self.realtime_rate >= 0, "≥ 0"),
                  ("wait_s", self.wait_s > 0, "> 0 s"),
                  ("push_time", self.push_time is None or 0 <= self.push_time < self.duration,
                   "None or in [0, duration) s after the first command"))
        for name, ok, expected in checks:
            if not ok:
                raise ValueError(f"RobotSimConfig.{name}: expected {expected}, got {getattr(self, name)}")


@dataclass(frozen=True)
class RobotSimDiagram:
    """The built robot: its Diagram (exported inputs command_torque (n) [N·m] and
    command_time (1) [s]; outputs status (lcmt_iiwa_status), joint_state [q; q̇] (2n),
    watchdog_mode (1)), plant and watchdog."""

    diagram: Diagram
    plant: MultibodyPlant
    watchdog: CommandWatchdog
    num_joints: int


def echoes(command_utime: int, status_utime: int) -> bool:
    """Whether a command's utime echoes the status's [µs]: to the µs, as Drake's
    IiwaCommandSender truncates the time it is given."""
    return 0 <= status_utime - command_utime <= 1


def robot_brake(robot: DemoRobot) -> Reflex:
    """The brake: a hold at the robot's PD gains (stiff, damped)."""
    return Reflex("hold", np.asarray(robot.spec.kd, dtype=np.float64), np.asarray(robot.spec.kp, dtype=np.float64))


def build_robot_sim(robot: DemoRobot, demo: RobotDemoConfig, config: RobotSimConfig) -> RobotSimDiagram:
    """The Diagram of the module docstring."""
    joint_config = joint_control_config(robot.spec, demo)
    builder = DiagramBuilder()
    plant, _, joints, drive = add_robot_plant(builder, robot.spec, joint_config, scene_graph=False)
    n = len(joints)
    selector = builder.AddSystem(MatrixGain(plant.MakeStateSelectorMatrix([joint.index() for joint in joints])))
    builder.Connect(plant.get_state_output_port(), selector.get_input_port())
    split = builder.AddSystem(Demultiplexer([n, n]))
    builder.Connect(selector.get_output_port(), split.get_input_port())
    watchdog = builder.AddSystem(CommandWatchdog(robot_brake(robot), GravityCompensation(robot.regressor_urdf),
                                                 config.period, 1e-3 * config.watchdog_ms))
    builder.Connect(split.get_output_port(0), watchdog.GetInputPort("joint_position"))
    builder.Connect(split.get_output_port(1), watchdog.GetInputPort("joint_velocity"))
    builder.ExportInput(watchdog.GetInputPort("command_torque"), "command_torque")
    builder.ExportInput(watchdog.GetInputPort("command_time"), "command_time")
    _, commanded, motor = add_drive(builder, plant, robot.spec, joint_config, joints, drive,
                                    watchdog.GetOutputPort("torque"), selector.get_output_port())
    k_eq = np.diag(drive.current_to_torque)
    noise = builder.AddSystem(RandomSource(RandomDistribution.kGaussian, n, config.period))
    scale = builder.AddSystem(Gain(demo.current_noise_std, n))
    measured = builder.AddSystem(Adder(2, n))
    builder.Connect(noise.get_output_port(), scale.get_input_port())
    builder.Connect(motor, measured.get_input_port(0))
    builder.Connect(scale.get_output_port(), measured.get_input_port(1))
    sender = builder.AddSystem(IiwaStatusSender(n))
    q, qd = split.get_output_port(0), split.get_output_port(1)
    for port, name in ((q, "position_commanded"), (q, "position_measured"), (qd, "velocity_estimated")):
        builder.Connect(port, sender.GetInputPort(name))
    for current, name in ((commanded, "torque_commanded"), (measured.get_output_port(), "torque_measured")):
        gain = builder.AddSystem(MatrixGain(k_eq))
        builder.Connect(current, gain.get_input_port())
        builder.Connect(gain.get_output_port(), sender.GetInputPort(name))
    zeros = builder.AddSystem(ConstantVectorSource(np.zeros(n)))
    builder.Connect(zeros.get_output_port(), sender.GetInputPort("torque_external"))
    builder.ExportOutput(sender.get_output_port(), "status")
    builder.ExportOutput(selector.get_output_port(), "joint_state")
    builder.ExportOutput(watchdog.GetOutputPort("mode"), "watchdog_mode")
    diagram = builder.Build()
    diagram.set_name(f"{robot.name}_robot_sim")
    return RobotSimDiagram(diagram, plant, watchdog, n)


def scripted_push(robot: DemoRobot, demo: RobotDemoConfig, plant: MultibodyPlant, q: np.ndarray, start: float) -> Push:
    """The demo's push (module docstring) from `start` [s] at the configuration q (n_q)."""
    body = demo.push_body or robot.links[1 + (2 * robot.num_joints) // 3]
    direction = tangent_direction(plant, q, body)
    force = demo.push_force or push_force(plant, robot, q, body, direction, demo.push_load)
    return Push(start, demo.push_duration, body, tuple(force * direction), body_centre(plant, body))


class RobotSim:
    """The robot-sim process on `lcm`: `step` advances one status period, `run` paces the
    steps on the wall clock (`clock`, s) and handles the commands while it waits."""

    def __init__(self, robot: DemoRobot, demo: RobotDemoConfig, config: RobotSimConfig, lcm: DrakeLcm,
                 clock: Callable[[], float] = time.perf_counter):
        self.robot, self.demo, self.config, self.lcm, self.clock = robot, demo, config, lcm, clock
        self.parts = build_robot_sim(robot, demo, config)
        self.n = self.parts.num_joints
        diagram, plant = self.parts.diagram, self.parts.plant
        self.simulator = Simulator(diagram)
        self.simulator.set_target_realtime_rate(config.realtime_rate)
        self.context = self.simulator.get_mutable_context()
        self._plant_context = plant.GetMyMutableContextFromRoot(self.context)
        plant.SetPositions(self._plant_context, robot.home)
        self._force_port = plant.get_applied_spatial_force_input_port()
        self._force_port.FixValue(self._plant_context, [])
        self._torque_port = diagram.GetInputPort("command_torque")
        self._time_port = diagram.GetInputPort("command_time")
        self._torque_port.FixValue(self.context, np.zeros(self.n))
        self._time_port.FixValue(self.context, [np.nan])
        self._status_port = diagram.GetOutputPort("status")
        self._mode_port = diagram.GetOutputPort("watchdog_mode")
        self._serializer = _Serializer_[lcmt_iiwa_status]()
        self._rng = np.random.default_rng(config.seed)
        self.counts = {name: 0 for name in ("status_sent", "status_dropped_by_fault", "status_delayed",
                                            "commands_received", "commands_dropped", "watchdog_trips", "cycles",
                                            "cycles_without_fresh_command", "clock_slips")}
        self.drop_reasons: dict[str, int] = {}
        self.round_trip_ms: list[float] = []
        self.command_age_ms: list[float] = []
        self.step_us: list[float] = []
        self.trip: dict | None = None
        self._faults_start: dict[str, int] | None = None
        self.push: Push | None = None
        self.first_command_s: float | None = None
        self._latest = None                          # the newest valid command
        self._last_status_utime: int | None = None
        self._sent: dict[int, float] = {}            # status utime → wall time sent
        self._delayed: list[tuple[float, bytes]] = []
        self._stop = False
        self.on_first_command: Callable[[RobotSim], None] | None = None     # e.g. a "running" note
        self.simulator.Initialize()
        lcm.Subscribe(COMMAND_CHANNEL, self._on_command)

    @property
    def time(self) -> float:
        return self.context.get_time()

    @property
    def mode(self) -> float:
        return float(self._mode_port.Eval(self.context)[0])

    def joint_state(self) -> np.ndarray:
        """[q; q̇] (2n) [rad, rad/s] now."""
        return self.parts.diagram.GetOutputPort("joint_state").Eval(self.context).copy()

    def _on_command(self, data: bytes) -> None:
        message, reason = decode_command(data, self.n)
        if message is None:
            self.counts["commands_dropped"] += 1
            self.drop_reasons[reason] = self.drop_reasons.get(reason, 0) + 1
            return
        now = self.clock()
        self.counts["commands_received"] += 1
        sent = self._sent.pop(message.utime, None) or self._sent.pop(message.utime + 1, None)
        if sent is not None:
            self.round_trip_ms.append(1e3 * (now - sent))
        if self._latest is None or message.utime >= self._latest.utime:
            self._latest = message
        if self.first_command_s is None:
            self.first_command_s = self.time
            self._loop_start = (now, self.counts["status_sent"])
            if self.on_first_command is not None:
                self.on_first_command(self)

    def step(self) -> None:
        """One status period: the newest command applied, the plant advanced, the status
        published (or dropped or delayed by the fault option)."""
        t, latest = self.time, self._latest
        if latest is not None and self._last_status_utime is not None:
            self.counts["cycles"] += 1
            self.counts["cycles_without_fresh_command"] += int(not echoes(latest.utime, self._last_status_utime))
            self.command_age_ms.append(1e3 * t - 1e-3 * latest.utime)
        if latest is not None:
            self._torque_port.FixValue(self.context, np.asarray(latest.joint_torque, dtype=np.float64))
            self._time_port.FixValue(self.context, [1e-6 * latest.utime])
        self._apply_push(t)
        start = self.clock()
        self.simulator.AdvanceTo(t + self.config.period)
        self.step_us.append(1e6 * (self.clock() - start))
        if self.trip is None and self.mode == BRAKED:
            self.counts["watchdog_trips"] += 1
            self.trip = {"time_s": self.time, "wall_s": self.clock(),
                         "command_age_ms": None if latest is None else 1e3 * self.time - 1e-3 * latest.utime}
        self._publish_status()

    def _apply_push(self, t: float) -> None:
        if not self.config.push:
            return
        if self.first_command_s is None:
            return
        delay = self.config.push_time if self.config.push_time is not None else 0.8 * self.config.duration
        if self.push is None and t >= self.first_command_s + delay - 1e-9:
            q = self.parts.plant.GetPositions(self._plant_context)
            self.push = scripted_push(self.robot, self.demo, self.parts.plant, q, t)
        if self.push is None or t > self.push.end:
            return
        if t + self.config.period > self.push.end:
            self._force_port.FixValue(self._plant_context, [])
            return
        force = ExternallyAppliedSpatialForce()
        force.body_index = self.parts.plant.GetBodyByName(self.push.body).index()
        force.p_BoBq_B = np.asarray(self.push.point)
        force.F_Bq_W = SpatialForce(np.zeros(3), self.push.force(t + 0.5 * self.config.period))
        self._force_port.FixValue(self._plant_context, [force])

    def _publish_status(self) -> None:
        data = self._serializer.Serialize(self._status_port.EvalAbstract(self.context))
        utime = int(round(self.time * 1e6))
        self._last_status_utime = utime
        if self.config.drop_percent > 0 and self._rng.random() < 1e-2 * self.config.drop_percent:
            self.counts["status_dropped_by_fault"] += 1
            return
        if self.config.delay_ms > 0:
            self.counts["status_delayed"] += 1
            self._delayed.append((self.clock() + 1e-3 * self.config.delay_ms, data))
            return
        self._send(utime, data)

    def _send(self, utime: int, data: bytes) -> None:
        self._sent[utime] = self.clock()
        if len(self._sent) > 1000:
            self._sent.pop(next(iter(self._sent)))
        self.lcm.Publish(STATUS_CHANNEL, data)
        self.counts["status_sent"] += 1

    def handle(self, until: float) -> None:
        """Handles every command that came (even when the step ran late) and, until the
        wall time `until` [s], the commands as they come and the delayed statuses due."""
        while self.lcm.HandleSubscriptions(0) > 0:
            pass
        while True:
            now = self.clock()
            while self._delayed and self._delayed[0][0] <= now:
                data = self._delayed.pop(0)[1]
                self._send(lcmt_iiwa_status.decode(data).utime, data)
            if now >= until:
                return
            if self.lcm.HandleSubscriptions(0) == 0:
                time.sleep(min(POLL_S, until - now))

    def stop(self, *_: object) -> None:
        """Ends `run` after the present step (a signal handler)."""
        self._stop = True

    def run(self) -> dict:
        """Steps until config.duration [s] of plant time after the first command (the arm
        braked until then, at most config.wait_s), each period's status at its wall time
        (a pause of the process longer than SLIP_S re-bases the wall clock); SIGTERM and
        SIGINT end it. Returns `summary`."""
        self.simulator.ResetStatistics()             # its real-time pacing and the loop's wall clock agree
        period, origin = self.config.period, self.clock() - self.time
        self._loop_start = None
        self._faults_start = page_faults()
        for name in (signal.SIGTERM, signal.SIGINT):
            signal.signal(name, self.stop)
        while not self._stop and not self._done():
            self.step()
            target = origin + self.time + period
            if self.clock() > target + SLIP_S:
                self.counts["clock_slips"] += 1
                self.simulator.ResetStatistics()
                origin = self.clock() - self.time
            self.handle(origin + self.time + period if self.config.realtime_rate > 0 else self.clock())
        return self.summary()

    def _done(self) -> bool:
        if self.first_command_s is None:
            return self.time >= self.config.wait_s - 1e-9
        return self.time >= self.first_command_s + self.config.duration - 1e-9

    def summary(self) -> dict:
        """The counts, the round trips and command ages [ms] (p50, p99, max), the brake's
        trip (plant time, wall time, the age of the command then) and the push."""
        def spread(values: list[float]) -> dict:
            if not values:
                return {"p50": None, "p99": None, "max": None, "count": 0}
            array = np.asarray(values)
            return {"p50": float(np.median(array)), "p99": float(np.percentile(array, 99)),
                    "max": float(array.max()), "count": int(array.size)}

        cycles = self.counts["cycles"]
        start = getattr(self, "_loop_start", None)
        rate = None if start is None or self.clock() <= start[0] else (
            (self.counts["status_sent"] - start[1]) / (self.clock() - start[0]))
        return {**self.counts, "status_rate_hz": rate, "drop_reasons": self.drop_reasons,
                "cycles_without_fresh_command_fraction": (
                    self.counts["cycles_without_fresh_command"] / cycles if cycles else None),
                "round_trip_ms": spread(self.round_trip_ms), "command_age_ms": spread(self.command_age_ms),
                "plant_step_us": spread(self.step_us),
                "plant_step_max_at_s": self.config.period * int(np.argmax(self.step_us)) if self.step_us else None,
                "watchdog": {"mode": self.mode, "running": self.mode == RUNNING, "trip": self.trip},
                "first_command_s": self.first_command_s, "simulated_s": self.time,
                "push": None if self.push is None else asdict(self.push), "config": asdict(self.config),
                "robot": self.robot.name, "joints": self.n,
                "page_faults_in_loop": faults_since(self._faults_start) if self._faults_start else None}


def check_channel_free(url: str, listen_s: float = 0.05) -> None:
    """RobotLoopError when a status arrives on `url` within `listen_s` [s] (on an LCM of
    its own, closed after): another robot-sim drives the channel."""
    heard = []
    listener = open_lcm(url)
    listener.Subscribe(STATUS_CHANNEL, lambda data: heard.append(len(data)))
    end = time.perf_counter() + listen_s
    while not heard and time.perf_counter() < end:
        listener.HandleSubscriptions(5)
    del listener
    if heard:
        raise RobotLoopError(f"--lcm {url}: channel {STATUS_CHANNEL} is already driven by another robot-sim "
                             f"(a status came within {1e3 * listen_s:.0f} ms); stop it or pass another --lcm port")


def write_json(path: Path, document: dict) -> Path:
    """`document` as indented JSON at `path` (its folder made)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(document, indent=1, default=lambda v: np.asarray(v).tolist()) + "\n")
    return path
