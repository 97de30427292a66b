"""Shared test fixtures."""

import contextlib
import io
import json
import re
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from robogp.diagrams.demo.run import DemoOptions, run_demo
from robogp.diagrams.demo.ur10 import QUICK_KINEMATICS, UR10DemoConfig


def docstring_ports(system_class) -> tuple[list[str], list[str]]:
    """(input names, output names) listed in a class's ``.. pydrake_system::`` block."""
    doc = system_class.__doc__
    block = doc[doc.index(".. pydrake_system::"):]
    lists = {}
    for kind in ("input_ports", "output_ports"):
        section = re.search(rf"{kind}:\n((?:[ \t]+- \w+\n?)+)", block)
        lists[kind] = re.findall(r"- (\w+)", section.group(1)) if section else []
    return lists["input_ports"], lists["output_ports"]


def declared_ports(system) -> tuple[list[str], list[str]]:
    """(input names, output names) of a Drake system, in declaration order."""
    return ([system.get_input_port(i).get_name() for i in range(system.num_input_ports())],
            [system.get_output_port(i).get_name() for i in range(system.num_output_ports())])


@pytest.fixture
def assert_ports_match_docstring():
    """A check that a block declares exactly the ports its docstring block names, in order."""
    def check(system):
        assert declared_ports(system) == docstring_ports(type(system))
        assert f"name: {type(system).__name__}" in type(system).__doc__
    return check


@pytest.fixture(scope="module")
def one_torch_thread():
    """Small GPs train faster on one thread than on oversubscribed cores."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


# The UR10 demo on its quick way-points (about 400 frames of 640 × 480 px; the structure
# needs about 300 at xi_o = 0.08 rad), one target, small GPs.
TINY_UR10_DEMO = UR10DemoConfig(
    quick=True, kinematics=replace(QUICK_KINEMATICS, targets=1, settle_time=2.5),
    dynamics_seconds=10.0, dynamics_waypoints=15, dynamics_samples=600, gp_train_samples=200, gp_max_iter=15,
    monitor_waypoints=5, monitor_samples=300, monitor_train_samples=100, monitor_max_iter=8, fk_test_samples=20,
    hold_time=1.6, push_delay=0.4, push_duration=0.6)


@pytest.fixture(scope="session")
def tiny_ur10_demo_config() -> UR10DemoConfig:
    return TINY_UR10_DEMO


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory) -> tuple[dict, Path, str, str]:
    """One `run_demo` (TINY_UR10_DEMO, the quick cart-pole, Meshcat on, not quiet) for every
    demo test: (the demo.json document, the results folder, what it wrote to stdout, to stderr)."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("demo")
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        report = run_demo(DemoOptions(quick=True, out=out, arm=TINY_UR10_DEMO))
    torch.set_num_threads(previous)
    return json.loads((report.parent / "demo.json").read_text()), out, stdout.getvalue(), stderr.getvalue()


@pytest.fixture(scope="session")
def demo_document(demo_run) -> tuple[dict, Path]:
    """The session's `demo_run`: (the demo.json document, the results folder)."""
    return demo_run[:2]
