"""DatasetReplay: recorded samples come out of the block as they went in."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from robogp.diagrams.datasets import generate_dataset
from robogp.models.datasets import Dataset, read_dataset, write_dataset
from robogp.systems.dataset_replay import SIGNALS, DatasetReplay


def synthetic_dataset(samples=50, joints=2, period=0.01, seed=0) -> Dataset:
    rng = np.random.default_rng(seed)
    signals = {name: rng.standard_normal((samples, joints))
               for name in (*SIGNALS, "friction_torque")}
    return Dataset(time=period * np.arange(samples), **signals)


def replay_log(dataset: Dataset, port: str, period: float, duration: float) -> np.ndarray:
    builder = DiagramBuilder()
    replay = builder.AddSystem(DatasetReplay(dataset))
    logger = LogVectorOutput(replay.GetOutputPort(port), builder, publish_period=period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    return logger.FindLog(simulator.get_context()).data().T


def test_ports_match_the_docstring(assert_ports_match_docstring):
    assert_ports_match_docstring(DatasetReplay(synthetic_dataset()))


@pytest.mark.parametrize("port", ["q", "tau", "motor_current", "velocity_error"])
def test_each_sample_comes_out_at_its_own_time(port):
    dataset = synthetic_dataset()
    logged = replay_log(dataset, port, period=0.01, duration=0.49)
    np.testing.assert_array_equal(logged, getattr(dataset, port))


def test_a_sample_is_held_until_the_next_one():
    dataset = synthetic_dataset()
    replay = DatasetReplay(dataset)
    context = replay.CreateDefaultContext()
    for t, index in [(0.0, 0), (0.0149, 1), (0.02, 2), (-1.0, 0), (9.0, 49)]:
        context.SetTime(t)
        np.testing.assert_array_equal(replay.GetOutputPort("qd").Eval(context), dataset.qd[index])
        np.testing.assert_array_equal(replay.GetOutputPort("state").Eval(context),
                                      np.concatenate([dataset.q[index], dataset.qd[index]]))


def test_valid_is_zero_outside_the_recording_and_on_a_nan_sample():
    dataset = synthetic_dataset()
    dataset.motor_current[10, 1] = np.nan
    replay = DatasetReplay(dataset)
    context = replay.CreateDefaultContext()
    valid = {}
    for t in (-0.5, 0.0, 0.05, 0.10, 0.105, 0.49, 0.495, 0.6):
        context.SetTime(t)
        valid[t] = replay.GetOutputPort("valid").Eval(context)[0]
    assert valid == {-0.5: 0.0, 0.0: 1.0, 0.05: 1.0, 0.10: 0.0, 0.105: 0.0, 0.49: 1.0,
                     0.495: 1.0, 0.6: 0.0}


def test_a_simulated_dataset_read_back_from_disk_replays_exactly(tmp_path):
    recorded = generate_dataset("scara", duration=0.5, seed=3)
    dataset = read_dataset(write_dataset(tmp_path / "scara", recorded))
    period = float(np.median(np.diff(dataset.time)))
    logged = replay_log(dataset, "state", period=period,
                        duration=dataset.time[-1] + period / 2)
    np.testing.assert_allclose(logged, np.hstack([recorded.q, recorded.qd]), rtol=0, atol=0)


def test_bad_datasets_are_refused():
    with pytest.raises(ValueError, match="Dataset"):
        DatasetReplay({"q": np.zeros((3, 2))})
    dataset = synthetic_dataset()
    backwards = Dataset(time=dataset.time[::-1], **{name: getattr(dataset, name)
                                                    for name in (*SIGNALS, "friction_torque")})
    with pytest.raises(ValueError, match="increasing"):
        DatasetReplay(backwards)
