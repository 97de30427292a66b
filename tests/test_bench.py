"""The bench harness: failed runs are data, resume reruns only what is missing, the CLI writes JSON."""

import json

import pytest

from robogp.diagrams.bench import Run, run_monte_carlo
from robogp.diagrams.cli import main

calls = []


def _square(value):
    calls.append(value)
    if value == 3:
        raise RuntimeError("this run fails on purpose")
    return {"square": value ** 2}


def test_a_failed_run_is_recorded_and_the_others_go_on(tmp_path):
    runs = [Run(f"run{k}", {"value": k}) for k in range(5)]
    results = run_monte_carlo(runs, _square, tmp_path, quiet=True)
    assert [results[f"run{k}"]["failed"] for k in range(5)] == [False, False, False, True, False]
    assert "fails on purpose" in results["run3"]["error"]
    assert results["run4"]["square"] == 16
    assert json.loads((tmp_path / "run3.json").read_text())["failed"] is True


def test_resume_reruns_only_the_missing_runs(tmp_path):
    runs = [Run(f"run{k}", {"value": k}) for k in range(4)]
    run_monte_carlo(runs[:2], _square, tmp_path, quiet=True)
    calls.clear()
    results = run_monte_carlo(runs, _square, tmp_path, resume=True, quiet=True)
    assert calls == [2, 3]
    assert results["run1"]["square"] == 1


def test_duplicate_run_keys_are_rejected(tmp_path):
    with pytest.raises(ValueError, match="unique"):
        run_monte_carlo([Run("a", {"value": 1}), Run("a", {"value": 2})], _square, tmp_path)


def test_unknown_bench_is_refused():
    with pytest.raises(SystemExit):
        main(["bench", "no-such-bench"])
