"""``robogp robot-sim`` and ``robogp control``: their options and what they run (Drake is
imported only when one runs, not for ``--help``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable

ROBOT_LOOP_COMMANDS = ("robot-sim", "control")
DEFAULT_URL = "udpm://239.241.129.92:20185?ttl=0"          # messages.DEFAULT_URL, without importing Drake


def add_robot_loop_commands(add_command: Callable[..., argparse.ArgumentParser]) -> None:
    """The two sub-commands' parsers, each made by `add_command` (a sub-parsers' ``add_parser``)."""
    sim = add_command("robot-sim", help="a simulated robot on LCM: the plant, the clock (status every 1 ms)",
                              description="Runs the demo's plant (drives, friction) at real-time rate, publishes "
                                          "lcmt_iiwa_status every 1 ms, applies the last lcmt_iiwa_command, brakes "
                                          "when the commands stop; writes DIR/robot-sim.json.")
    _common(sim)
    sim.add_argument("--push", action="store_true", help="the demo's scripted push, at 0.8 of --duration")
    sim.add_argument("--drop-percent", type=float, default=0.0, metavar="P",
                     help="fault option: drop P %% of the statuses at random (default: 0)")
    sim.add_argument("--delay-ms", type=float, default=0.0, metavar="D",
                     help="fault option: delay every status by D ms (default: 0)")
    control = add_command("control", help="the demo's controller on LCM, driven by the robot's status",
                                  description="Runs GIP feed-forward + PD, the collision monitor and reaction, "
                                              "one command per status; holds when the status stops, resumes on a "
                                              "ROBOGP_RESUME message or SIGUSR1; writes DIR/control.json.")
    _common(control)
    control.add_argument("--models", type=Path, default=None, metavar="DIR",
                         help="the demo's trained models (default: results/<robot>_<hash>_demo_models, "
                              "as 'robogp demo' writes them)")
    control.add_argument("--stale-ms", type=float, default=3.0, metavar="MS",
                         help="ms without a status before the controller holds (default: 3)")
    control.add_argument("--inline-monitor", action="store_true",
                         help="step the collision monitor in the control loop, after each command, instead "
                              "of in a child process beside it (deterministic, but a monitor update then "
                              "delays the next command)")


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", default="ur10", metavar="FILE|ur10",
                        help="a URDF of a fixed-base serial arm, or ur10 (default)")
    parser.add_argument("--lcm", default=DEFAULT_URL, metavar="URL",
                        help=f"the LCM URL (default: {DEFAULT_URL}; memq:// within one process)")
    parser.add_argument("--duration", type=float, default=10.0, metavar="S",
                        help="seconds to run once the loop runs: robot-sim from the first command (plant time), "
                             "control from its first command (wall time) (default: 10)")
    parser.add_argument("--realtime-priority", action="store_true",
                        help="SCHED_FIFO where permitted, one pinned core, the garbage collector frozen")
    parser.add_argument("--out", type=Path, default=Path("."), metavar="DIR", help="output folder (default: .)")


def run_robot_loop_command(args: argparse.Namespace) -> int:
    """Runs `args.command`; a RobotLoopError (or a bad option) is one line on stderr and exit status 2."""
    import logging

    from robogp.diagrams.robot_loop.messages import RobotLoopError
    logging.getLogger("drake").setLevel(logging.ERROR)        # the one-line error stays one line
    try:
        path = run_robot_sim(args) if args.command == "robot-sim" else run_control(args)
    except (RobotLoopError, ValueError) as error:
        print(f"robogp: error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


def run_robot_sim(args: argparse.Namespace) -> Path:
    """``robogp robot-sim``: DIR/robot-sim.json."""
    import torch

    from robogp.diagrams.robot_loop.messages import open_lcm
    from robogp.diagrams.robot_loop.robot_sim import RobotSim, RobotSimConfig, check_channel_free, write_json
    from robogp.diagrams.robot_loop.setup import loop_robot, realtime_priority

    torch.set_num_threads(1)
    config = RobotSimConfig(lcm=args.lcm, duration=args.duration, push=args.push, drop_percent=args.drop_percent,
                            delay_ms=args.delay_ms, realtime_priority=args.realtime_priority)
    lcm = open_lcm(args.lcm)
    robot, demo = loop_robot(args.robot)
    check_channel_free(args.lcm)
    sim = RobotSim(robot, demo, config, lcm)
    out = Path(args.out) / "robot-sim.json"
    sim.on_first_command = lambda running: write_json(out, {"running": True, "first_command_s": running.time})
    with realtime_priority(config.realtime_priority, config.cpu) as state:
        summary = sim.run()
    return write_json(out, {**summary, "realtime": state, "lcm": args.lcm, "running": False})


def run_control(args: argparse.Namespace) -> Path:
    """``robogp control``: DIR/control.json and DIR/control_cycles.npz."""
    import torch

    from robogp.diagrams.robot_loop.control import ControlConfig, Controller
    from robogp.diagrams.robot_loop.messages import open_lcm
    from robogp.diagrams.robot_loop.robot_sim import write_json
    from robogp.diagrams.robot_loop.setup import loop_models, loop_robot

    torch.set_num_threads(1)
    config = ControlConfig(lcm=args.lcm, duration=args.duration, stale_ms=args.stale_ms,
                           realtime_priority=args.realtime_priority, monitor_process=not args.inline_monitor)
    lcm = open_lcm(args.lcm)
    robot, demo = loop_robot(args.robot)
    controller = Controller(robot, demo, loop_models(robot, demo, args.models), config, lcm)
    out = Path(args.out) / "control.json"
    controller.on_first_status = lambda running: write_json(out, {"running": True, "time_s": running.time})
    summary = controller.run()
    controller.save_records(Path(args.out) / "control_cycles.npz")
    return write_json(out, {**summary, "lcm": args.lcm, "running": False})
