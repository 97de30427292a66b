"""What both robot-loop processes share: the robot as the demo sees it, the demo's config,
its trained models, and running a loop at real-time priority."""

from __future__ import annotations

import ctypes
import gc
import json
import os
import resource
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from robogp.diagrams.demo.config import RobotDemoConfig
from robogp.diagrams.demo.robot import robot_for_demo
from robogp.diagrams.demo.run import QUICK_CONFIG, load_demo_config
from robogp.diagrams.demo.setup import DemoRobot
from robogp.diagrams.demo.training import RobotDemoModels, load_demo_models, model_cache
from robogp.diagrams.demo.ur10 import ur10_spec
from robogp.diagrams.robot_file import robot_from_file
from robogp.diagrams.robot_loop.messages import RobotLoopError

DEFAULT_MODELS_ROOT = Path("results")
FIFO_PRIORITY = 50
MCL_CURRENT, MCL_FUTURE = 1, 2           # mlockall's flags (Linux)


def loop_robot(robot: str | Path = "ur10", config: RobotDemoConfig | None = None) -> tuple[DemoRobot, RobotDemoConfig]:
    """The robot ("ur10" or a URDF path) as the demo sees it under `config` (default: the
    demo's quick config, what ``robogp demo`` runs), and that config."""
    config = config or load_demo_config(QUICK_CONFIG).arm
    if str(robot) == "ur10":
        spec = ur10_spec()
    else:
        path = Path(robot)
        if not path.is_file():
            raise RobotLoopError(f"--robot: expected 'ur10' or a URDF file, got {str(robot)!r} (no such file)")
        spec = robot_from_file(path)
    return robot_for_demo(spec, config), config


def loop_models(robot: DemoRobot, config: RobotDemoConfig, models: Path | None = None) -> RobotDemoModels:
    """The demo's trained models of `robot`: from `models` (a folder the demo wrote), else
    from the demo's cache under results/ (``robogp demo [--robot FILE]`` writes it)."""
    directory = Path(models) if models is not None else model_cache(robot, DEFAULT_MODELS_ROOT)
    if not (directory / "models.json").exists():
        how = "" if robot.name == "ur10" else f" --robot {robot.spec.path}"
        raise RobotLoopError(f"--models: no trained models of {robot.name} in {directory} (expected "
                             f"models.json there; run 'robogp demo{how}' to train them, or pass --models DIR)")
    try:
        models = load_demo_models(robot, directory)
        period = json.loads((directory / "models.json").read_text())["robot"]["config"]["monitor_period"]
    except (ValueError, KeyError, json.JSONDecodeError) as error:
        raise RobotLoopError(f"--models {directory}: {error}") from None
    if period != config.monitor_period:
        raise RobotLoopError(f"--models {directory}: trained at a monitor period of {period} s, expected "
                             f"{config.monitor_period} s (the observer's thresholds hold at that period only)")
    return models


BLAS_THREAD_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                       "openblas_set_num_threads64_", "openblas_set_num_threads")


def single_threaded_math() -> list[str]:
    """torch and every loaded OpenBLAS on one thread: a loop pinned to one core at
    SCHED_FIFO must not wait on worker threads that spin on that core. Returns the
    libraries set."""
    import torch

    torch.set_num_threads(1)
    done = ["torch"]
    with open("/proc/self/maps") as maps:
        libraries = sorted({line.split()[-1] for line in maps if "openblas" in line.lower() and ".so" in line})
    for library in libraries:
        handle = ctypes.CDLL(library)
        for name in BLAS_THREAD_SETTERS:
            if hasattr(handle, name):
                getattr(handle, name)(1)
                done.append(f"{Path(library).name}:{name}")
                break
    return done


def page_faults() -> dict[str, int]:
    """This process's page faults so far: major (read from disk) and minor."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return {"major": usage.ru_majflt, "minor": usage.ru_minflt}


def faults_since(start: dict[str, int]) -> dict[str, int]:
    """The page faults since `start` (a `page_faults`)."""
    return {name: count - start[name] for name, count in page_faults().items()}


def lock_memory() -> bool:
    """mlockall(MCL_CURRENT | MCL_FUTURE) where permitted (a warning on stderr where not);
    returns whether it was."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
        return True
    error = ctypes.get_errno()
    print(f"robogp: warning: memory not locked (mlockall: {os.strerror(error)})", file=sys.stderr)
    return False


@contextmanager
def realtime_priority(enabled: bool, cpu: int) -> Iterator[dict]:
    """With `enabled`: every thread of the process (LCM's receive thread too) at SCHED_FIFO
    (priority FIFO_PRIORITY) where permitted, pinned to `cpu` (the last allowed core where
    it is not allowed), its memory locked (mlockall: no page of it is reclaimed and faulted
    back in during the loop), the garbage collector frozen and off; where not permitted it
    warns on stderr and runs without. Yields what was set."""
    state = {"requested": bool(enabled), "sched_fifo": False, "cpu": None, "memory_locked": False,
             "gc_frozen": False, "warning": None}
    if not enabled:
        yield state
        return
    state["single_threaded"] = single_threaded_math()
    threads = [int(task) for task in os.listdir("/proc/self/task")]      # LCM's receive thread too
    previous = {tid: (os.sched_getscheduler(tid), os.sched_getparam(tid), os.sched_getaffinity(tid))
                for tid in threads}
    allowed = sorted(os.sched_getaffinity(0))
    core = cpu if cpu in allowed else allowed[-1]
    try:
        for tid in threads:
            os.sched_setaffinity(tid, {core})
        state["cpu"] = core
        for tid in threads:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
        state["sched_fifo"] = True
    except (PermissionError, OSError) as error:
        state["warning"] = f"real-time priority not permitted ({error}); running without SCHED_FIFO"
        print(f"robogp: warning: {state['warning']}", file=sys.stderr)
    state["threads"] = len(threads)
    state["memory_locked"] = lock_memory()
    gc.collect()
    gc.freeze()
    gc.disable()
    state["gc_frozen"] = True
    try:
        yield state
    finally:
        if state["memory_locked"]:
            ctypes.CDLL(None).munlockall()
        gc.enable()
        gc.unfreeze()
        for tid, (policy, param, cpus) in previous.items():
            try:
                os.sched_setscheduler(tid, policy, param)
                os.sched_setaffinity(tid, cpus)
            except (PermissionError, OSError):       # a thread that has ended
                pass
