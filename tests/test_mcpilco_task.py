"""MC-PILCO task files: the shipped tasks load against their plants, a bad field is a
ValueError naming it, the real system of a task is its Drake plant under the policy with
measurement noise, and ``robogp mcpilco`` writes mcpilco.json."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from robogp.diagrams.cli import main
from robogp.diagrams.mcpilco_task import TASKS_DIRECTORY, load_task, run_task_trial, shipped_task, task_plant
from robogp.models.mcpilco import RBFPolicy

pytestmark = pytest.mark.usefixtures("one_torch_thread")

PENDULUM = """
model: package://drake/examples/pendulum/Pendulum.urdf
period: 0.1
trial_duration: 1.0
trials: 1
input_limit: [2.5]
initial_mean: [0.0, 0.0]
initial_std: [0.1, 0.1]
measurement_noise_std: 0.01
target: [3.141592653589793, 0.0]
cost_lengthscales: [1.0, 0.0]
success_tolerance: [0.1745, .inf]
hold_time: 0.5
"""


def _write(folder: Path, text: str, name="task.yaml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def _changed(text: str, field: str, value: str) -> str:
    return "\n".join(f"{field}: {value}" if line.startswith(f"{field}:") else line
                     for line in text.splitlines())


def test_the_shipped_tasks_load_with_their_plants_sizes():
    sizes = {"cartpole": (2, 1, [False, True]), "pendulum": (1, 1, [True]),
             "double_pendulum": (2, 2, [True, True])}
    assert sorted(p.stem for p in TASKS_DIRECTORY.glob("*.yaml")) == sorted(sizes)
    for name, (n, m, wraps) in sizes.items():
        task = load_task(shipped_task(name))
        plant = task_plant(task)
        assert (plant.num_positions(), plant.num_actuators()) == (n, m)
        assert task.wraps == wraps and Path(task.model).is_absolute()
        assert task.learner().space.state_dim == 2 * n
    pendulum = load_task(shipped_task("pendulum"))
    assert "pydrake" in pendulum.model                        # read from the installed drake
    plant = task_plant(pendulum)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, [math.pi / 2])                # horizontal: the gravity torque m g l
    gravity_torque = abs(plant.CalcGravityGeneralizedForces(context)[0])
    assert gravity_torque == pytest.approx(1.0 * 9.81 * 0.5, rel=1e-9)      # m g l, m = 1 kg, l = 0.5 m
    assert pendulum.input_limit[0] < 0.6 * gravity_torque
    double = task_plant(load_task(shipped_task("double_pendulum")))
    context = double.CreateDefaultContext()
    double.SetPositions(context, [math.pi / 2, 0.0])           # both rods horizontal
    torques = np.abs(double.CalcGravityGeneralizedForces(context))
    # two 0.5 kg, 0.5 m uniform rods: m g (l/2 + 3l/2) at the shoulder, m g l/2 at the elbow
    np.testing.assert_allclose(torques, [0.5 * 9.81 * (0.25 + 0.75), 0.5 * 9.81 * 0.25], rtol=1e-9)


@pytest.mark.parametrize("field, value, message", [
    ("initial_mean", "[0.0, 0.0, 0.0]", "initial_mean: expected 2 values"),
    ("target", "[0.0]", "target: expected 2 values"),
    ("cost_lengthscales", "[1.0, 0.0, 0.0, 0.0]", "cost_lengthscales: expected 2 values"),
    ("success_tolerance", "[0.1]", "success_tolerance: expected 2 values"),
    ("input_limit", "[2.5, 1.0]", "input_limit: expected 1 values"),
    ("input_limit", "[-2.5]", "input_limit: expected finite values > 0"),
    ("initial_std", "[-0.1, 0.1]", "initial_std: expected values ≥ 0"),
    ("model", "no_such_model.urdf", "model: expected a URDF or SDF file"),
    ("hold_time", "5.0", "hold_time"),
    ("period", "0.0", "period"),
])
def test_a_bad_field_is_a_value_error_naming_it(tmp_path, field, value, message):
    with pytest.raises(ValueError, match=message):
        load_task(_write(tmp_path, _changed(PENDULUM, field, value)))


def test_a_plant_without_an_actuator_and_a_missing_task_are_refused(tmp_path):
    sdf = """<?xml version="1.0"?><sdf version="1.7"><model name="free">
      <link name="rod"><inertial><mass>1</mass></inertial></link>
      <joint name="hinge" type="revolute"><parent>world</parent><child>rod</child>
        <axis><xyz>0 1 0</xyz><limit><effort>0</effort></limit></axis></joint></model></sdf>"""
    _write(tmp_path, sdf, "unactuated.sdf")
    with pytest.raises(ValueError, match="model: expected a plant with actuators"):
        load_task(_write(tmp_path, _changed(PENDULUM, "model", "unactuated.sdf")))
    with pytest.raises(ValueError, match="task: expected a YAML file"):
        load_task(tmp_path / "none.yaml")


def test_a_relative_model_is_read_from_the_task_files_folder(tmp_path):
    shipped = Path(load_task(shipped_task("double_pendulum")).model)
    _write(tmp_path, shipped.read_text(), "arm.sdf")
    task = load_task(_write(tmp_path, _changed(_changed(_changed(_changed(_changed(_changed(
        PENDULUM, "model", "arm.sdf"), "input_limit", "[8.0, 2.5]"), "initial_mean", "[0, 0, 0, 0]"),
        "initial_std", "[0.1, 0.1, 0.1, 0.1]"), "target", "[3.14159, 0, 0, 0]"),
        "cost_lengthscales", "[1, 1, 0, 0]").replace("[0.1745, .inf]", "[0.2, 0.2, .inf, .inf]")))
    assert task.model == str((tmp_path / "arm.sdf").resolve()) and task.wraps == [True, True]


def test_the_trial_applies_the_policy_with_two_inputs_at_the_measured_states():
    task = load_task(shipped_task("double_pendulum"))
    policy = RBFPolicy(task.learner().space, 8, task.input_limit, task.policy_span, seed=1)
    with torch.no_grad():
        policy.weights.mul_(20.0)
    trial = run_task_trial(task, seed=3, policy=policy)
    steps = task.steps_per_trial
    assert trial.states.shape == (steps + 1, 4) and trial.forces.shape == (steps, 2)
    np.testing.assert_allclose(trial.forces, [policy.action(x) for x in trial.states[:-1]], atol=1e-12)
    assert (np.abs(trial.forces) <= np.array(task.input_limit) + 1e-12).all()
    noise = trial.states - trial.true_states
    assert 0.0 < np.abs(noise).max() < 6 * task.measurement_noise_std
    exploration = run_task_trial(task, seed=3)
    assert exploration.forces.shape == (steps, 2)
    assert (np.abs(exploration.forces).max(0) > 0.5 * np.array(task.input_limit)).all()


def test_robogp_mcpilco_writes_every_trial_and_the_headline(tmp_path, capsys):
    task = _write(tmp_path, PENDULUM + "particles: 5\npolicy_units: 6\nsteps: 3\ngp_max_iter: 10\n")
    assert main(["mcpilco", str(task), "--out", str(tmp_path / "out"), "--seed", "2"]) == 0
    document = json.loads((tmp_path / "out" / "mcpilco.json").read_text())
    assert "mcpilco.json" in capsys.readouterr().out
    assert [t["trial"] for t in document["trials"]] == [0, 1]
    assert [t["experience_s"] for t in document["trials"]] == [0.0, 1.0]
    first, policy_trial = document["trials"]
    assert first["expected_cost"] is None and 0.0 < policy_trial["expected_cost"] <= 11.0
    assert len(policy_trial["final_state"]) == 2 and isinstance(policy_trial["success"], bool)
    head = document["headline"]
    assert head["success_final"] == policy_trial["success"]
    assert head["experience_to_success_s"] == (1.0 if policy_trial["success"] else None)
    assert document["config"]["seed"] == 2 and document["task"]["input_limit"] == [2.5]
    assert (tmp_path / "out" / "checkpoints" / "trial_01.pt").is_file()
    assert main(["mcpilco", str(task), "--out", str(tmp_path / "out"), "--seed", "2", "--resume"]) == 0
    again = json.loads((tmp_path / "out" / "mcpilco.json").read_text())
    assert again["trials"] == document["trials"]                # resumed: nothing ran again


def test_the_tasks_bench_headline_counts_successes_and_trials_to_success_per_task():
    from robogp.diagrams.benches.mcpilco_tasks import bench_tasks, headline, summarise

    assert [p.stem for p in bench_tasks()] == ["double_pendulum", "pendulum"]   # not the cart-pole

    def seed(successes, step):
        first = next((k for k, s in enumerate(successes, start=1) if s), None)
        trials = [{"success": False, "opt_s": None}] + [{"success": s, "opt_s": 1.0} for s in successes]
        return {"failed": False, "trials": trials, "opt_step_s_median": step, "opt_step_cpu_s_median": step,
                "headline": {"success_final": successes[-1], "trials_to_success": first}}

    results = {"pendulum_seed000": seed([False, True, True], 0.02),
               "pendulum_seed001": seed([False, False, True], 0.04),
               "pendulum_seed002": seed([False, True, False], 0.03),
               "double_pendulum_seed000": seed([False, False, False], 0.1),
               "double_pendulum_seed001": {"failed": True, "error": "boom"}}
    metrics = summarise(results, ["double_pendulum", "pendulum"])
    head = headline(metrics)
    assert head["pendulum_seeds"] == 3 and head["pendulum_successes"] == 2
    assert head["pendulum_trials_to_success_median"] == 2.0 and head["pendulum_opt_step_s_median"] == 0.03
    assert head["pendulum_opt_step_cpu_s_median"] == 0.03
    assert metrics["pendulum"]["success_rate_per_trial"] == pytest.approx([0.0, 2 / 3, 2 / 3])
    assert head["double_pendulum_seeds"] == 1 and head["double_pendulum_successes"] == 0
    assert math.isnan(head["double_pendulum_trials_to_success_median"])
    assert metrics["double_pendulum"]["failed"] == [{"key": "double_pendulum_seed001", "error": "boom"}]
