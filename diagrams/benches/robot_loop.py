"""``robogp bench robot-loop``: robogp's controller against a robot at 1 kHz over LCM, in two processes.

Protocol: the UR10 with the demo's trained models (its cache under results/, trained there
first when missing), ``robogp robot-sim --push`` and ``robogp control`` over
udpm://239.241.129.92 inside a private network namespace that has loopback alone
(`ip netns`), both with ``--realtime-priority``, for `duration` s of the loop (from the
first command); the same once at normal priority. Then the faults, each `trials` times:
the robot-sim paused (SIGSTOP for `pause_ms`, then SIGCONT and a resume) under one
controller; the robot-sim killed (SIGKILL) and started again under one controller; the
controller killed, each time in a fresh pair (the brake latches; a pair whose robot braked
before the kill is counted as a false trip and replaced). Detection times run from
the signal, taken by this process, to the controller's `valid` 0 (stale episodes) or the
robot-sim's brake (its trip), all on the machine's monotonic clock (`time.perf_counter`).
The tracking RMSE of the realtime run (|q_r − q| over the joints, from 1 s after the first
command to the push, while the task runs: the bench resumes the controller every second,
as an operator after a false collision, and the RESUME_SETTLE_S after each hold are left
out) is set against the same reference and models in one `Simulator`
(`robot_loop.in_process`, the reaction off, so never holding) over the same span. Round
trips and command ages come from the robot-sim (status sent → its command handled; the
command's age when the plant step applies it), step times from the controller (status received → command published); the
load average is read at the start and the end. The machine may be shared: the
SCHED_FIFO runs preempt the other jobs, the normal-priority run does not.
"""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from robogp.diagrams.benches.harness import BenchOptions, BenchReport, bench_config, machine_description

NAMESPACE = "robogp_bench"
TRACKING_SKIP_S = 1.0          # s after the first command before the tracking counts (both runs)
RESUME_SETTLE_S = 0.5          # s after a hold ends that the tracking leaves out (the arm comes back)
GROUP = "239.241.129.92"


@dataclass
class RobotLoopBenchConfig:
    """duration [s] of each loop run (the realtime and the normal-priority one); trials of
    each fault; pause_ms [ms] of each pause; port of the first LCM URL (the controller-kill
    pairs take the next ones); start_timeout [s] for a process to come up; models: a
    folder of the demo's models (None: the demo's cache under results/)."""

    duration: float = 61.0
    normal_duration: float = 61.0
    trials: int = 20
    pause_ms: float = 50.0
    port: int = 20185
    start_timeout: float = 300.0
    models: str | None = None


def url(port: int) -> str:
    return f"udpm://{GROUP}:{port}?ttl=0"


class Namespace:
    """A private network namespace with loopback alone, multicast routed on it; `spawn`
    runs a robogp command inside it (same process id: signals reach it directly)."""

    def __init__(self, name: str = NAMESPACE):
        self.name = name
        subprocess.run(["ip", "netns", "delete", name], capture_output=True)
        for command in (["ip", "netns", "add", name], ["ip", "-n", name, "link", "set", "lo", "up"],
                        ["ip", "-n", name, "link", "set", "lo", "multicast", "on"],
                        ["ip", "-n", name, "route", "add", "224.0.0.0/4", "dev", "lo"]):
            subprocess.run(command, check=True, capture_output=True)

    def spawn(self, args: list[str], log: Path) -> subprocess.Popen:
        log.parent.mkdir(parents=True, exist_ok=True)
        robogp = str(Path(sys.executable).parent / "robogp")
        return subprocess.Popen(["ip", "netns", "exec", self.name, robogp, *args], stdout=log.open("w"),
                                stderr=subprocess.STDOUT)

    def close(self) -> None:
        subprocess.run(["ip", "netns", "delete", self.name], capture_output=True)


def _wait_json(path: Path, timeout: float, process: subprocess.Popen | None = None) -> dict:
    """The JSON at `path` once it exists (a process writes it when its loop runs)."""
    end = time.perf_counter() + timeout
    while time.perf_counter() < end:
        if path.exists():
            try:
                return json.loads(path.read_text())
            except json.JSONDecodeError:
                pass
        if process is not None and process.poll() is not None and not path.exists():
            raise RuntimeError(f"{process.args[4:6]} ended with {process.returncode} before writing {path}")
        time.sleep(0.05)
    raise RuntimeError(f"no {path} within {timeout} s")


def _stop(process: subprocess.Popen, timeout: float = 60.0) -> int:
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
    try:
        return process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.wait()


def _pair(ns: Namespace, folder: Path, port: int, duration: float, cfg: RobotLoopBenchConfig, *, realtime: bool,
          push: bool = False, control_duration: float | None = None) -> tuple[subprocess.Popen, subprocess.Popen]:
    rt = ["--realtime-priority"] if realtime else []
    sim = ns.spawn(["robot-sim", "--lcm", url(port), "--duration", str(duration), "--out", str(folder / "sim"),
                    *(["--push"] if push else []), *rt], folder / "sim.log")
    models = ["--models", cfg.models] if cfg.models else []
    control = ns.spawn(["control", "--lcm", url(port), "--duration", str(control_duration or duration + 5),
                        "--out", str(folder / "control"), *models, *rt], folder / "control.log")
    return sim, control


def loop_run(ns: Namespace, folder: Path, cfg: RobotLoopBenchConfig, duration: float, realtime: bool) -> dict:
    """One pair with the push for `duration` [s] (the bench resumes the controller every
    second until half a second before the push, as an operator would after a false
    collision): both JSON documents and the controller's records."""
    sim, control = _pair(ns, folder, cfg.port, duration, cfg, realtime=realtime, push=True)
    _wait_json(folder / "sim" / "robot-sim.json", cfg.start_timeout, sim)
    resume_until = time.perf_counter() + 0.8 * duration - 0.5
    while time.perf_counter() < resume_until and sim.poll() is None:
        time.sleep(1.0)
        control.send_signal(signal.SIGUSR1)
    sim_rc = sim.wait(timeout=duration + cfg.start_timeout + 60)
    control_rc = _stop(control)
    return {"sim": json.loads((folder / "sim" / "robot-sim.json").read_text()),
            "control": json.loads((folder / "control" / "control.json").read_text()),
            "records": dict(np.load(folder / "control" / "control_cycles.npz")),
            "return_codes": [sim_rc, control_rc]}


def pause_trials(ns: Namespace, folder: Path, cfg: RobotLoopBenchConfig) -> dict:
    """SIGSTOP the robot-sim for pause_ms, SIGCONT, resume the controller; `trials` times.
    Detection [ms]: the signal → the controller's valid 0."""
    sim, control = _pair(ns, folder, cfg.port, 600.0, cfg, realtime=True, control_duration=600.0)
    _wait_json(folder / "sim" / "robot-sim.json", cfg.start_timeout, sim)
    time.sleep(1.0)
    stops = []
    for _ in range(cfg.trials):
        stops.append(time.perf_counter())
        sim.send_signal(signal.SIGSTOP)
        time.sleep(1e-3 * cfg.pause_ms)
        sim.send_signal(signal.SIGCONT)
        time.sleep(0.15)
        control.send_signal(signal.SIGUSR1)
        time.sleep(0.35)
    _stop(sim)
    time.sleep(0.2)
    _stop(control)
    document = json.loads((folder / "control" / "control.json").read_text())
    return {"detect_ms": _detections(stops, document["stale_episodes"]), "resumes": document["resumes"],
            "stale_events": document["stale_events"]}


def _detections(signals: list[float], episodes: list[dict]) -> list[float | None]:
    """Per signal (wall time [s]), the ms to the first stale episode detected after it (None: none)."""
    found = []
    for start in signals:
        later = [e["detected_wall"] for e in episodes
                 if e["detected_wall"] is not None and e["first_stale_wall"] > start]
        found.append(1e3 * (min(later) - start) if later else None)
    return found


def robot_kill_trials(ns: Namespace, folder: Path, cfg: RobotLoopBenchConfig) -> dict:
    """One controller; `trials` robot-sims, each SIGKILLed once its loop runs (and the
    controller resumed). Detection [ms]: the kill → the controller's valid 0."""
    models = ["--models", cfg.models] if cfg.models else []
    control = ns.spawn(["control", "--lcm", url(cfg.port), "--duration", "3600", "--realtime-priority",
                        "--out", str(folder / "control"), *models], folder / "control.log")
    kills = []
    for trial in range(cfg.trials):
        sim = ns.spawn(["robot-sim", "--lcm", url(cfg.port), "--duration", "600", "--realtime-priority",
                        "--out", str(folder / f"sim_{trial}")], folder / f"sim_{trial}.log")
        _wait_json(folder / f"sim_{trial}" / "robot-sim.json", cfg.start_timeout, sim)
        time.sleep(0.2)
        control.send_signal(signal.SIGUSR1)
        time.sleep(0.5)
        kills.append(time.perf_counter())
        sim.send_signal(signal.SIGKILL)
        sim.wait()
        time.sleep(0.2)
    _stop(control)
    document = json.loads((folder / "control" / "control.json").read_text())
    return {"detect_ms": _detections(kills, document["stale_episodes"]), "stale_events": document["stale_events"]}


def control_kill_trials(ns: Namespace, folder: Path, cfg: RobotLoopBenchConfig) -> dict:
    """Fresh pairs, one after the other (each on its own port; two live loops at SCHED_FIFO
    would share the cores), the controller SIGKILLed once the loop runs, until `trials`
    kills are measured (at most twice as many pairs). Detection [ms]: the kill → the
    robot-sim's brake. A pair whose robot braked before the kill is a false trip: counted,
    with the plant time from its first command to the trip [s], and replaced."""
    detections, ages, false_trips = [], [], []
    for attempt in range(2 * cfg.trials):
        if len(detections) == cfg.trials:
            break
        pair = folder / f"pair_{attempt}"
        sim, control = _pair(ns, pair, cfg.port + 1 + attempt, 600.0, cfg, realtime=True, control_duration=600.0)
        _wait_json(pair / "sim" / "robot-sim.json", cfg.start_timeout, sim)
        time.sleep(0.5)
        killed = time.perf_counter()
        control.send_signal(signal.SIGKILL)
        control.wait()
        time.sleep(0.2)
        _stop(sim)
        document = json.loads((pair / "sim" / "robot-sim.json").read_text())
        trip = document["watchdog"]["trip"]
        if trip is not None and trip["wall_s"] < killed:
            false_trips.append(trip["time_s"] - document["first_command_s"])
            continue
        detections.append(1e3 * (trip["wall_s"] - killed) if trip is not None else None)   # None: a miss
        ages.append(None if trip is None else trip["command_age_ms"])
    return {"detect_ms": detections, "command_age_at_trip_ms": ages, "false_trips_after_first_command_s": false_trips}


def _ensure_models(cfg: RobotLoopBenchConfig) -> dict:
    """The demo's UR10 models (trained into its cache when missing) and the robot."""
    from robogp.diagrams.demo.training import model_cache, train_robot_demo_models
    from robogp.diagrams.robot_loop.setup import DEFAULT_MODELS_ROOT, loop_models, loop_robot

    robot, demo = loop_robot("ur10")
    directory = Path(cfg.models) if cfg.models else model_cache(robot, DEFAULT_MODELS_ROOT)
    if not (directory / "models.json").exists():
        train_robot_demo_models(robot, demo, cache_dir=directory)
    return {"robot": robot, "demo": demo, "models": loop_models(robot, demo, directory), "directory": directory}


def tracking(records: dict, start: float, end: float) -> float:
    """RMSE [rad] over the joints of |q_r − q| at the controller's cycles with a status
    time in [start, end) while the task runs: not holding, and not within RESUME_SETTLE_S
    after a hold ends (the one-Simulator run it is set against never holds)."""
    time_s = records["status_time"]
    holding = records["reacting"] > 0.5
    window = (np.isfinite(time_s) & (time_s >= start) & (time_s < end) & ~holding & (records["armed"] > 0.5))
    for resumed in time_s[np.flatnonzero(holding[:-1] & ~holding[1:]) + 1]:
        window &= ~((time_s >= resumed) & (time_s < resumed + RESUME_SETTLE_S))
    return float(np.sqrt(records["error_sq"][window].mean() / 6)) if window.any() else float("nan")


def push_detection(records: dict, push: dict | None) -> tuple[bool, float | None]:
    """(detected, delay [ms]): the first rise of the collision flag at a status time in the push."""
    if push is None:
        return False, None
    time_s, flag = records["status_time"], records["collision"] > 0.5
    rise = np.r_[False, flag[1:] & ~flag[:-1]]
    inside = np.isfinite(time_s) & (time_s >= push["start"]) & (time_s <= push["start"] + push["duration"]) & rise
    if not inside.any():
        return False, None
    return True, float(1e3 * (time_s[inside][0] - push["start"]))


def summarise(run: dict) -> dict:
    """The figures of one loop run."""
    sim, control, records = run["sim"], run["control"], run["records"]
    first = float(sim["first_command_s"]) + TRACKING_SKIP_S
    push = sim["push"]
    end = push["start"] if push else float(np.nanmax(records["status_time"]))
    detected, delay = push_detection(records, push)
    return {"cycles": sim["cycles"], "status_sent": sim["status_sent"], "status_rate_hz": sim["status_rate_hz"],
            "cycles_without_fresh_command_fraction": sim["cycles_without_fresh_command_fraction"],
            "round_trip_ms": sim["round_trip_ms"], "command_age_ms": sim["command_age_ms"],
            "controller_step_us": control["step_us"], "controller_cycle_us": control["cycle_us"],
            "watchdog_trips": sim["watchdog_trips"], "clock_slips": sim["clock_slips"],
            "stale_events": control["stale_events"], "resyncs": control["resyncs"],
            "statuses_handled": control["statuses_handled"], "commands_sent": control["commands_sent"],
            "commands_received": sim["commands_received"], "valid_fraction": control["valid_fraction"],
            "tracking_rmse_rad": tracking(records, first, end), "tracking_span_s": [first, end],
            "push": push, "push_detected": detected, "push_delay_ms": delay,
            "false_collisions_before_push": int(((records["collision"] > 0.5)
                                                 & (records["status_time"] < end)).sum()),
            "realtime": {"sim": sim.get("realtime"), "control": control.get("realtime")},
            "return_codes": run["return_codes"]}


def run(options: BenchOptions) -> BenchReport:
    from robogp.diagrams.robot_loop.in_process import in_process_tracking

    cfg = bench_config("robot-loop", RobotLoopBenchConfig, options)
    folder = Path(options.out) / "robot-loop_runs"
    load_start = os.getloadavg()
    setup = _ensure_models(cfg)
    if cfg.models is None:
        cfg.models = str(setup["directory"])
    ns = Namespace()
    try:
        realtime = summarise(loop_run(ns, folder / "realtime", cfg, cfg.duration, realtime=True))
        normal = summarise(loop_run(ns, folder / "normal", cfg, cfg.normal_duration, realtime=False))
        pauses = pause_trials(ns, folder / "pauses", cfg)
        robot_kills = robot_kill_trials(ns, folder / "robot_kills", cfg)
        control_kills = control_kill_trials(ns, folder / "control_kills", cfg)
    finally:
        ns.close()
    span = realtime["tracking_span_s"][1] - realtime["tracking_span_s"][0]
    reference = in_process_tracking(setup["robot"], setup["demo"], setup["models"], span + TRACKING_SKIP_S,
                                    react=False)
    counted = reference["time"] >= TRACKING_SKIP_S
    reference["rmse_rad"] = float(np.sqrt(reference["error_sq"][counted].mean() / 6))
    load_end = os.getloadavg()
    metrics = {"realtime": realtime, "normal_priority": normal, "pauses": pauses, "robot_kills": robot_kills,
               "control_kills": control_kills,
               "in_process": {"tracking_rmse_rad": reference["rmse_rad"], "span_s": span,
                              "collision_fraction": float(np.mean(reference["collision"][counted] > 0.5))},
               "load_average_start": list(load_start), "load_average_end": list(load_end),
               "machine": machine_description(), "protocol": __doc__.strip().splitlines()[0]}
    return BenchReport(headline=headline(metrics), metrics=metrics, config=asdict(cfg))


def _max(values: list[float | None]) -> float | None:
    """The largest value, None (a miss) counting as infinity."""
    if not values:
        return None
    return float("inf") if any(v is None for v in values) else float(max(values))


def headline(metrics: dict) -> dict:
    rt, normal = metrics["realtime"], metrics["normal_priority"]
    kills = metrics["robot_kills"]["detect_ms"] + metrics["control_kills"]["detect_ms"]
    return {"cycles": rt["cycles"], "status_rate_hz": rt["status_rate_hz"],
            "cycles_without_fresh_command_fraction": rt["cycles_without_fresh_command_fraction"],
            "round_trip_ms_p50": rt["round_trip_ms"]["p50"], "round_trip_ms_p99": rt["round_trip_ms"]["p99"],
            "command_age_ms_p99": rt["command_age_ms"]["p99"],
            "controller_step_us_p50": rt["controller_step_us"]["p50"],
            "controller_step_us_p99": rt["controller_step_us"]["p99"],
            "watchdog_false_trips": rt["watchdog_trips"],
            "stale_detect_ms_max": _max(metrics["pauses"]["detect_ms"]),
            "stale_pauses": len(metrics["pauses"]["detect_ms"]),
            "kill_detect_ms_max": _max(kills),
            "robot_kill_detect_ms_max": _max(metrics["robot_kills"]["detect_ms"]),
            "control_kill_detect_ms_max": _max(metrics["control_kills"]["detect_ms"]),
            "control_kills_measured": len(metrics["control_kills"]["detect_ms"]),
            "control_kill_pairs_false_trips": len(metrics["control_kills"]["false_trips_after_first_command_s"]),
            "tracking_rmse_ratio_to_in_process": rt["tracking_rmse_rad"] / metrics["in_process"]["tracking_rmse_rad"],
            "tracking_rmse_rad": rt["tracking_rmse_rad"],
            "in_process_tracking_rmse_rad": metrics["in_process"]["tracking_rmse_rad"],
            "push_detected": rt["push_detected"], "push_delay_ms": rt["push_delay_ms"],
            "normal_priority_cycles_without_fresh_command_fraction": normal["cycles_without_fresh_command_fraction"],
            "normal_priority_round_trip_ms_p99": normal["round_trip_ms"]["p99"],
            "normal_priority_watchdog_trips": normal["watchdog_trips"],
            "controller_cycle_us_p99": rt["controller_cycle_us"]["p99"],
            "load_average_start": metrics["load_average_start"][0],
            "load_average_end": metrics["load_average_end"][0]}
