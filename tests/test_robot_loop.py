"""The robot loop: robot-sim and control over LCM — in one process on memq:// with a
scripted clock (deterministic), and as two processes on udpm:// in a private network
namespace — and each fault: the status stops, the controller stops, bad messages, lost and
late statuses, a bad URL, a channel already driven."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from drake import lcmt_iiwa_command, lcmt_iiwa_status

from robogp.diagrams.demo.training import model_cache
from robogp.diagrams.robot_loop.control import ControlConfig, Controller
from robogp.diagrams.robot_loop.messages import (
    STATUS_CHANNEL,
    RobotLoopError,
    decode_command,
    decode_status,
    open_lcm,
)
from robogp.diagrams.robot_loop.robot_sim import RobotSim, RobotSimConfig
from robogp.diagrams.robot_loop.setup import loop_models, loop_robot
from robogp.models.collision.reaction import GravityCompensation, Reflex
from robogp.models.robots import ur10_urdf_text
from robogp.systems.command_watchdog import BRAKED, RUNNING, WAITING, CommandWatchdog

PERIOD = 1e-3


def status_bytes(n: int, value: float = 0.1, utime: int = 1000) -> bytes:
    message = lcmt_iiwa_status()
    message.utime, message.num_joints = utime, n
    for name in ("joint_position_measured", "joint_velocity_estimated", "joint_position_commanded",
                 "joint_position_ipo", "joint_torque_measured", "joint_torque_commanded", "joint_torque_external"):
        setattr(message, name, [value] * n)
    return message.encode()


def test_status_and_command_checks_drop_nan_and_the_wrong_joint_count():
    assert decode_status(status_bytes(6), 6)[1] is None
    assert "num_joints 5" in decode_status(status_bytes(5), 6)[1]
    assert "not 6 finite" in decode_status(status_bytes(6, np.nan), 6)[1]
    assert "undecodable" in decode_status(b"\x00\x01", 6)[1]
    command = lcmt_iiwa_command()
    command.num_torques, command.joint_torque = 6, [0.0] * 5 + [np.inf]
    assert decode_command(command.encode(), 6)[1] == "joint_torque not finite"


def test_a_bad_url_is_refused_with_what_and_where():
    for url in ("bogus://x", "udpm://10.0.0.1:7667", "udpm://239.241.129.92"):
        with pytest.raises(RobotLoopError, match="--lcm"):
            open_lcm(url)


def test_the_robot_sim_command_prints_one_error_line_and_exits_2_on_a_bad_url(tmp_path):
    robogp = Path(sys.executable).parent / "robogp"
    done = subprocess.run([str(robogp), "robot-sim", "--lcm", "bogus://x", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "robogp: error: --lcm: expected a URL such as udpm://239.241.129.92:20185?ttl=0 or memq://, got 'bogus://x'"]


def test_command_watchdog_passes_a_fresh_command_and_brakes_a_stale_one_for_good(assert_ports_match_docstring):
    urdf = ur10_urdf_text(markers=False)
    brake = Reflex("hold", np.full(6, 10.0), np.full(6, 100.0))
    gravity = GravityCompensation(urdf)
    block = CommandWatchdog(brake, gravity, PERIOD, 0.005)
    assert_ports_match_docstring(block)
    context = block.CreateDefaultContext()
    q, qd = np.full(6, 0.3), np.zeros(6)
    for name, value in (("command_torque", np.arange(6.0)), ("command_time", [np.nan]),
                        ("joint_position", q), ("joint_velocity", qd)):
        block.GetInputPort(name).FixValue(context, value)

    def update(t: float) -> float:
        context.SetTime(t)
        context.SetDiscreteState(block.EvalUniquePeriodicDiscreteUpdate(context))
        return context.get_discrete_state(0).GetAtIndex(0)

    assert update(0.0) == WAITING                         # no command yet: held
    assert np.allclose(block.GetOutputPort("torque").Eval(context), gravity(q))
    block.GetInputPort("command_time").FixValue(context, [0.010])
    assert update(0.012) == RUNNING
    assert np.allclose(block.GetOutputPort("torque").Eval(context), np.arange(6.0))
    assert update(0.015) == RUNNING                      # 5 ms: still fresh
    assert update(0.0151) == BRAKED                      # older than 5 ms
    block.GetInputPort("command_time").FixValue(context, [0.0151])
    assert update(0.016) == BRAKED                       # latched
    block.GetInputPort("joint_position").FixValue(context, q + 0.01)
    expected = gravity(q + 0.01) + brake.stiffness * (q - (q + 0.01))
    assert np.allclose(block.GetOutputPort("torque").Eval(context), expected)


# ------------------------------------------------------------------ both Diagrams over memq://
@pytest.fixture(scope="module")
def loop_setup(demo_run):
    """The UR10 as the demo saw it, its config and the models the demo trained (its cache)."""
    document, out, _, _ = demo_run
    from robogp.diagrams.demo.run import load_demo_config
    config = load_demo_config(out / "demo.config.yaml").arm
    robot, config = loop_robot("ur10", config)
    return robot, config, loop_models(robot, config, model_cache(robot, out))


class MemqLoop:
    """robot-sim and control on one memq:// LCM, on a scripted clock: each `cycle` moves
    the clock one period, the robot steps (unless stopped) and the controller handles
    what came (unless stopped)."""

    def __init__(self, loop_setup: tuple, monitor_process: bool = False, **sim_options: object):
        robot, config, models = loop_setup
        self.now = 0.0
        self.lcm = open_lcm("memq://")
        self.sim = RobotSim(robot, config, RobotSimConfig(lcm="memq://", realtime_rate=0.0, **sim_options),
                            self.lcm, clock=lambda: self.now)
        control_config = ControlConfig(lcm="memq://", arm_cycles=5, monitor_process=monitor_process)
        self.control = Controller(robot, config, models, control_config, self.lcm, clock=lambda: self.now)
        self.sim.step()
        assert self.control._first_status(self.now + 1.0)
        self.run(10)

    def cycle(self, robot: bool = True, control: bool = True) -> None:
        self.now += PERIOD
        if robot:
            self.sim.handle(self.now)
            self.sim.step()
            self.sim.handle(self.now)
        if control:
            self.control.handle(0)
        else:
            self.lcm.HandleSubscriptions(0)

    def run(self, cycles: int, **options: bool) -> None:
        for _ in range(cycles):
            self.cycle(**options)


def test_the_memq_loop_tracks_the_reference_and_repeats_to_the_bit(loop_setup):
    runs = []
    for _ in range(2):
        loop = MemqLoop(loop_setup)
        loop.run(600)
        runs.append((loop.sim.joint_state(), np.asarray(loop.control.records["error_sq"]), loop.sim.summary()))
    (x1, e1, s1), (x2, e2, s2) = runs
    assert np.array_equal(x1, x2) and np.array_equal(e1, e2)
    assert s1["watchdog_trips"] == 0 and s1["cycles_without_fresh_command"] <= 2
    assert s1["commands_received"] >= 600 and s1["cycles"] >= 600
    assert np.sqrt(e1[100:].mean() / 6) < 0.02                # rad: GIP + PD follow the way-points
    assert loop.control.records["valid"][-1] == 1.0 and loop.control.records["reacting"][-1] == 0.0


def test_the_monitor_in_a_child_process_tracks_as_inline_and_its_death_makes_the_controller_hold(loop_setup):
    inline, child = MemqLoop(loop_setup), MemqLoop(loop_setup, monitor_process=True)
    for _ in range(600):
        inline.cycle()
        child.cycle()
        time.sleep(2e-4)                                   # s: the child's turn (it answers within a cycle or two)
    try:
        assert child.control.monitor.pid is not None and child.control.summary()["monitor"]["overruns"] == 0
        assert np.allclose(inline.sim.joint_state(), child.sim.joint_state(), atol=1e-3)   # no collision: one loop
        assert np.mean(child.control.records["valid"][100:]) > 0.99
        os.kill(child.control.monitor.pid, signal.SIGKILL)
        child.run(15)                                      # 10 ms of lag allowed, then valid 0, collision 1
        records = child.control.records
        assert records["valid"][-1] == 0.0 and records["collision"][-1] == 1.0 and records["reacting"][-1] == 1.0
    finally:
        child.control.monitor.close()
    assert child.sim.summary()["watchdog_trips"] == 0      # the commands go on: the reaction holds the arm


def test_when_the_status_stops_the_controller_holds_within_10_ms_until_resumed(loop_setup):
    loop = MemqLoop(loop_setup)
    loop.run(200)
    stopped = loop.now
    for _ in range(10):
        loop.cycle(robot=False)
    records = loop.control.records
    assert loop.control.counts["stale_events"] == 1
    assert records["valid"][-1] == 0.0 and records["collision"][-1] == 1.0 and records["reacting"][-1] == 1.0
    episode = loop.control.stale_episodes[0]
    assert episode["detected_wall"] - stopped <= 0.010
    loop.run(50)                                           # the status is back: still holding
    assert records["reacting"][-1] == 1.0 and records["valid"][-1] == 1.0
    requested = len(records["reacting"])
    loop.control.request_resume()
    loop.run(200)
    if loop.control.counts["resumes"] == 0:                 # the reaction waits for no collision reported
        assert all(flag == 1.0 for flag in records["collision"][requested:])
    else:
        assert loop.control.counts["resumes"] == 1 and 0.0 in records["reacting"][requested:]
    assert loop.sim.summary()["watchdog_trips"] == 0


def test_when_the_controller_stops_the_robot_brakes_within_10_ms_and_holds(loop_setup):
    loop = MemqLoop(loop_setup)
    loop.run(200)
    last = 1e-6 * loop.sim._latest.utime
    loop.run(40, control=False)
    trip = loop.sim.summary()["watchdog"]["trip"]
    assert trip is not None and trip["time_s"] - last <= 0.010
    speed = [np.abs(loop.sim.joint_state()[6:]).max()]
    loop.run(200, control=False)
    speed.append(np.abs(loop.sim.joint_state()[6:]).max())
    assert speed[1] < 0.01 and speed[1] <= speed[0]        # rad/s: stopped and held by the brake
    loop.run(20)                                           # commands again: the brake stays
    assert loop.sim.mode == BRAKED


def test_nan_and_wrong_joint_count_statuses_are_dropped_counted_and_void_that_cycle(loop_setup):
    loop = MemqLoop(loop_setup)
    loop.run(100)
    for bad in (status_bytes(6, np.nan, utime=int(loop.now * 1e6)), status_bytes(5, utime=int(loop.now * 1e6))):
        loop.lcm.Publish(STATUS_CHANNEL, bad)
        loop.cycle(robot=False)
        assert loop.control.records["valid"][-1] == 0.0
    assert loop.control.counts["statuses_dropped"] == 2
    assert set(loop.control.drop_reasons) == {"joint_position_measured not 6 finite values",
                                              "num_joints 5, expected 6"}
    loop.run(20)
    assert loop.sim.summary()["watchdog_trips"] == 0
    assert np.isfinite(loop.sim.joint_state()).all()


def test_lost_and_late_statuses_keep_the_loop_up_with_the_counts_reported(loop_setup):
    loop = MemqLoop(loop_setup)              # the faults from the first command on: the scripted clock
    loop.sim.config = replace(loop.sim.config, drop_percent=3.0, delay_ms=1.0)  # stands still before it
    loop.run(300)
    sim, control = loop.sim.summary(), loop.control.summary()
    assert sim["watchdog_trips"] == 0, (sim, control)
    assert 2 <= sim["status_dropped_by_fault"] <= 20 and sim["status_delayed"] > 260, sim
    assert control["statuses_handled"] + control["statuses_skipped"] >= sim["status_sent"] - 3, (sim, control)
    assert sim["commands_received"] >= 0.8 * control["statuses_handled"], (sim, control)
    assert 1.0 <= sim["command_age_ms"]["p50"] <= 3.0, sim        # ms: the statuses' 1 ms of delay shows


# ------------------------------------------------------------------ two processes over udpm://
NAMESPACE = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo"

# Run inside the namespace: robot-sim; once its status is heard, a second robot-sim on the same
# URL (refused) and the controller; once commands flow for 2 s, the controller is killed.
TWO_PROCESS_SCRIPT = """
import json, signal, subprocess, sys, time
from pydrake.lcm import DrakeLcm
robogp, models, out = sys.argv[1:4]
subprocess.run(["sh", "-c", sys.argv[4]], check=True)
heard = {"IIWA_STATUS": 0, "IIWA_COMMAND": 0}
lcm = DrakeLcm("udpm://239.241.129.92:20185?ttl=0")
for channel in heard:
    lcm.Subscribe(channel, lambda data, channel=channel: heard.__setitem__(channel, heard[channel] + 1))
def wait_for(channel, timeout):
    end = time.time() + timeout
    while time.time() < end and heard[channel] == 0:
        lcm.HandleSubscriptions(50)
    return heard[channel] > 0
sim = subprocess.Popen([robogp, "robot-sim", "--duration", "4", "--out", out + "/A"], stderr=subprocess.PIPE, text=True)
result = {"status_heard": wait_for("IIWA_STATUS", 240)}
second = subprocess.run([robogp, "robot-sim", "--duration", "1", "--out", out + "/C"], capture_output=True, text=True)
result.update(second_rc=second.returncode, second_stderr=second.stderr)
control = subprocess.Popen([robogp, "control", "--models", models, "--duration", "30", "--out", out + "/B"])
result["command_heard"] = wait_for("IIWA_COMMAND", 240)
end = time.time() + 2.0
while time.time() < end:
    lcm.HandleSubscriptions(10)
control.send_signal(signal.SIGKILL)
control.wait()
result["sim_rc"] = sim.wait(timeout=120)
print(json.dumps(result))
"""


def _namespace_reason() -> str | None:
    """Why a private network namespace with multicast on loopback cannot be made here, or None."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "needs unshare (util-linux) and ip (iproute2)"
    done = subprocess.run(["unshare", "-n", "sh", "-c", NAMESPACE], capture_output=True, text=True)
    if done.returncode != 0:
        return f"cannot make a network namespace with multicast on loopback ({done.stderr.strip()[:160]})"
    return None


NAMESPACE_REASON = _namespace_reason()


@pytest.mark.skipif(NAMESPACE_REASON is not None, reason=str(NAMESPACE_REASON))
def test_two_processes_over_udpm_in_a_namespace_run_brake_and_refuse_a_second_robot(loop_setup, demo_run, tmp_path):
    _, out, _, _ = demo_run
    robot, _, _ = loop_setup
    script = tmp_path / "two.py"
    script.write_text(TWO_PROCESS_SCRIPT)
    robogp = str(Path(sys.executable).parent / "robogp")
    done = subprocess.run(["unshare", "-n", sys.executable, str(script), robogp, str(model_cache(robot, out)),
                           str(tmp_path), NAMESPACE], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["status_heard"] and result["command_heard"] and result["sim_rc"] == 0
    assert result["second_rc"] == 2
    assert result["second_stderr"].strip().startswith("robogp: error: --lcm udpm://239.241.129.92:20185?ttl=0: "
                                                      "channel IIWA_STATUS is already driven by another robot-sim")
    assert len(result["second_stderr"].strip().splitlines()) == 1
    sim = json.loads((tmp_path / "A" / "robot-sim.json").read_text())
    assert sim["commands_received"] > 500 and sim["status_sent"] > 1000
    assert sim["watchdog_trips"] == 1 and sim["watchdog"]["trip"]["command_age_ms"] <= 10.0
