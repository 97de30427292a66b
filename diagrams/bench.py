"""The benchmark harness: the registry of ``robogp bench`` experiments, the Monte Carlo
runner that stores each finished run, and the JSON writer.

A bench is a function ``run(options) -> BenchReport``. The harness adds the command,
package versions and wall time, and writes ``options.out / f"{name}.json"``.
"""

from __future__ import annotations

import importlib
import json
import multiprocessing
import os
import platform
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

from tqdm import tqdm

# name -> "module:function"; imported lazily so that `robogp --help` stays fast.
BENCHES: dict[str, str] = {
    "volterra": "robogp.diagrams.volterra_bench:run",
    "sim": "robogp.diagrams.sim_bench:run",
    "kinematics": "robogp.diagrams.kinematics_bench:run",
    "inverse-dynamics": "robogp.diagrams.inverse_dynamics_bench:run",
    "mcpilco": "robogp.diagrams.mcpilco_bench:run",
}


@dataclass(frozen=True)
class BenchOptions:
    """What the command line passes to a bench.

    quick: the CI smoke-test size (about a minute); seeds: Monte Carlo runs per
    configuration (None: the bench's protocol); out: output folder; resume: reuse the
    finished runs stored under ``out``; quiet: no progress bars; workers: processes
    that run Monte Carlo runs in parallel.
    """

    quick: bool = False
    seeds: int | None = None
    out: Path = Path("bench_out")
    resume: bool = False
    quiet: bool = False
    workers: int = 1


@dataclass
class BenchReport:
    """What a bench returns: headline figures (BENCHMARKS.md keys), every metric, its config."""

    headline: dict[str, float | int]
    metrics: dict[str, Any]
    config: dict[str, Any]
    figures: list[str] = field(default_factory=list)


def run_bench(name: str, options: BenchOptions, command: str) -> Path:
    """Runs the bench `name` and writes ``options.out / f"{name}.json"``; returns that path."""
    if name not in BENCHES:
        raise ValueError(f"unknown bench {name!r}; expected one of {sorted(BENCHES)}")
    module_name, function_name = BENCHES[name].split(":")
    bench = getattr(importlib.import_module(module_name), function_name)
    options.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    report: BenchReport = bench(options)
    document = {
        "bench": name,
        "command": command,
        "quick": options.quick,
        "headline": report.headline,
        "metrics": report.metrics,
        "config": report.config,
        "figures": report.figures,
        "versions": package_versions(),
        "wall_time_s": time.perf_counter() - start,
    }
    path = options.out / f"{name}.json"
    path.write_text(json.dumps(document, indent=2, default=_json_default) + "\n")
    return path


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages whose numbers a bench depends on."""
    versions = {"python": sys.version.split()[0], "platform": platform.platform()}
    for package in ("robogp", "drake", "torch", "numpy", "scipy", "opencv-python-headless"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return versions


@dataclass(frozen=True)
class Run:
    """One independent Monte Carlo run: a unique `key` (file name) and its arguments."""

    key: str
    args: dict[str, Any]


def run_monte_carlo(
    runs: list[Run],
    fn: Callable[..., dict[str, Any]],
    store: Path,
    *,
    resume: bool = False,
    quiet: bool = False,
    label: str = "runs",
    workers: int = 1,
) -> dict[str, dict[str, Any]]:
    """Runs ``fn(**run.args)`` for every run and stores each result as ``store/KEY.json``.

    Each run must be deterministic from its arguments (its seed among them). A run that
    raises is recorded as ``{"failed": True, "error": ...}`` and the others go on. With
    `resume`, runs whose file already exists are read back instead of run again. With
    `workers` > 1, runs go to that many processes (`fn` must be importable), each with
    an equal share of the torch threads. Returns key -> result, in the order of `runs`.
    """
    keys = [run.key for run in runs]
    if len(set(keys)) != len(keys):
        raise ValueError("Monte Carlo run keys must be unique")
    store.mkdir(parents=True, exist_ok=True)
    results = {run.key: json.loads((store / f"{run.key}.json").read_text())
               for run in runs if resume and (store / f"{run.key}.json").exists()}
    pending = [run for run in runs if run.key not in results]
    bar = tqdm(total=len(runs), initial=len(results), desc=label, disable=quiet or None, unit="run")

    def record(run: Run, result: dict[str, Any]) -> None:
        (store / f"{run.key}.json").write_text(json.dumps(result, indent=1, default=_json_default) + "\n")
        results[run.key] = result
        bar.update(1)
        bar.set_postfix(failed=sum(r["failed"] for r in results.values()))

    if workers <= 1:
        for run in pending:
            record(run, _attempt(fn, run.args))
    else:
        threads = max(1, (os.cpu_count() or 1) // workers)
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context, initializer=torch_threads,
                                 initargs=(threads,)) as pool:
            futures = {pool.submit(_attempt, fn, run.args): run for run in pending}
            for future in as_completed(futures):
                record(futures[future], future.result())
    bar.close()
    return {key: results[key] for key in keys}


def torch_threads(count: int) -> None:
    """Limits torch to `count` threads (a worker process's share of the cores)."""
    import torch

    torch.set_num_threads(count)


def _attempt(fn: Callable[..., dict[str, Any]], args: dict[str, Any]) -> dict[str, Any]:
    """fn(**args) with its outcome; a run that raises is data, not the end of the sweep."""
    try:
        return {"failed": False, "args": args, **fn(**args)}
    except Exception as error:
        return {"failed": True, "args": args, "error": repr(error), "traceback": traceback.format_exc()}


def _json_default(value: Any) -> Any:
    """JSON for numpy scalars/arrays, paths and dataclasses."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "__dataclass_fields__"):
        return asdict(value)
    raise TypeError(f"cannot write {type(value).__name__} to JSON")
