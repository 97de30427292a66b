"""The demo's terminal output: bars of items, steps and simulated seconds, stage lines and
the summary; nothing at all when quiet."""

import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import LinearSystem

from robogp.diagrams.demo.progress import SILENT, DemoProgress


def _simulator() -> Simulator:
    system = LinearSystem([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.01)
    simulator = Simulator(system)
    system.get_input_port().FixValue(simulator.get_mutable_context(), [0.0])
    return simulator


def _show(progress: DemoProgress) -> Simulator:
    """Every kind of output once, a simulation of 1.5 s in two stages."""
    progress.stage("arm: models loaded")
    assert list(progress.items(range(3), "arm: camera frames", "frame")) == [0, 1, 2]
    steps = progress.steps("arm: training", ["data", "fit"])
    steps.done()
    steps.done()
    simulator = _simulator()
    shown = progress.simulation(simulator)
    shown.stage("arm: way-points", 1.0)
    simulator.AdvanceTo(1.0)
    shown.stage("arm: push", 1.5)
    simulator.AdvanceTo(1.5)
    shown.close()
    progress.summary([("robot", "arm"), ("tracking RMSE", "0.01 rad")])
    return simulator


@pytest.mark.parametrize("progress", [DemoProgress(quiet=True), SILENT])
def test_a_quiet_demo_prints_nothing(capsys, progress):
    simulator = _show(progress)
    assert capsys.readouterr() == ("", "")
    assert simulator.get_monitor() is None


def test_the_stages_go_to_stderr_and_the_aligned_summary_to_stdout(capsys):
    simulator = _show(DemoProgress())
    out, err = capsys.readouterr()
    assert out == "robot          arm\ntracking RMSE  0.01 rad\n"
    assert "arm: models loaded" in err and "3/3" in err and "2/2" in err
    assert "arm: way-points" in err and "1.0/1.0 simulated s" in err and "0.5/0.5 simulated s" in err
    assert simulator.get_monitor() is None          # `close` takes the monitor off the simulator
    assert simulator.get_context().get_time() == 1.5
