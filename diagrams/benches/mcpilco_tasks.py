"""``robogp bench mcpilco-tasks``: MC-PILCO on every shipped task but the cart-pole (which
has its own bench, ``robogp bench mcpilco``), over `seeds` learner seeds each.

One Monte Carlo run is one (task, seed): `run_task`'s learning (random exploration, then
the task's policy trials on its Drake plant, checkpoints after each trial), then the
one-thread optimisation step (M = 100, H = 30) timed on its final model and policy.
A seed succeeds when its last trial meets the task's success criterion; its trials to
success are the index of its first successful policy trial.
"""

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from robogp.diagrams.benches.harness import BenchOptions, BenchReport, bench_config, quick_config
from robogp.diagrams.benches.montecarlo import Run, run_monte_carlo
from robogp.diagrams.mcpilco_task import TASKS_DIRECTORY, learn_task, load_task
from robogp.models.mcpilco import time_optimisation_step

EXCLUDED = ("cartpole",)


@dataclass
class TaskOverrides:
    """Fields replaced in every task's file (None: the task's own): its policy trials,
    particles M, Adam steps of trial 1 and their increment per trial, and L-BFGS iterations
    of each GP fit."""

    trials: int | None = None
    particles: int | None = None
    steps: int | None = None
    steps_increment: int | None = None
    gp_max_iter: int | None = None

    def fields(self) -> dict:
        """The replaced fields, by name."""
        return {name: value for name, value in asdict(self).items() if value is not None}


@dataclass
class TasksBenchConfig:
    """seeds per task; timing_*: the optimisation step timed (M, H, repeats) on one thread;
    task_overrides: replaced in every task (``robogp bench mcpilco-tasks --config FILE``)."""

    seeds: int = 10
    timing_particles: int = 100
    timing_horizon: int = 30
    timing_repeats: int = 20
    task_overrides: TaskOverrides = field(default_factory=TaskOverrides)


QUICK = quick_config("mcpilco-tasks", TasksBenchConfig)


def bench_tasks() -> list[Path]:
    """The shipped task files benchmarked here."""
    return [path for path in sorted(TASKS_DIRECTORY.glob("*.yaml")) if path.stem not in EXCLUDED]


def seed_run(task_file: str, seed: int, checkpoints: str, resume: bool, overrides: dict,
             timing: dict) -> dict:
    """One seed of one task with the fields `overrides` replaced: its trial records and
    headline (`learn_task`) and the median one-thread optimisation step [s] on its final model."""
    task = replace(load_task(task_file), **overrides)
    document, result = learn_task(task, seed, Path(checkpoints), resume)
    setup = replace(result.config.rollout_setup(timing["particles"]), horizon=timing["horizon"])
    wall, cpu = time_optimisation_step(result.model, result.policy, setup, timing["repeats"], seed)
    return {"seed": seed, "task": Path(task_file).stem, "headline": document["headline"],
            "trials": document["trials"], "opt_step_s_median": float(np.median(wall)),
            "opt_step_cpu_s_median": float(np.median(cpu))}


def run(options: BenchOptions) -> BenchReport:
    cfg = bench_config("mcpilco-tasks", TasksBenchConfig, options)
    name = "mcpilco-tasks_quick" if options.quick else "mcpilco-tasks"
    out = Path(options.out)
    seeds = options.seeds or cfg.seeds
    timing = {"particles": cfg.timing_particles, "horizon": cfg.timing_horizon, "repeats": cfg.timing_repeats}
    runs = [Run(f"{path.stem}_seed{k:03d}",
                {"task_file": str(path), "seed": k, "resume": options.resume,
                 "overrides": cfg.task_overrides.fields(),
                 "checkpoints": str(out / f"{name}_checkpoints" / path.stem / f"seed{k:03d}"),
                 "timing": timing})
            for k in range(seeds) for path in bench_tasks()]      # seed-major: every task advances
    results = run_monte_carlo(runs, seed_run, out / f"{name}_runs", resume=options.resume,
                              quiet=options.quiet, label="mcpilco-tasks", workers=options.workers,
                              ray=options.ray)
    metrics = summarise(results, [path.stem for path in bench_tasks()])
    head = headline(metrics)
    for path in bench_tasks():
        metrics[path.stem]["task"] = asdict(load_task(path))      # the shipped file, before task_overrides
    return BenchReport(headline=head, metrics=metrics, config=cfg)


def summarise(results: dict, stems: list[str]) -> dict:
    """Per task: the seeds that ran, their successes, trials to success, per-trial success
    rate, and optimisation-step times."""
    metrics = {}
    for stem in stems:
        ok = [r for key, r in results.items() if key.startswith(f"{stem}_seed") and not r["failed"]]
        failed = [{"key": key, "error": r["error"]} for key, r in results.items()
                  if key.startswith(f"{stem}_seed") and r["failed"]]
        to_success = [r["headline"]["trials_to_success"] for r in ok]
        trials = max((len(r["trials"]) - 1 for r in ok), default=0)
        metrics[stem] = {
            "seeds": len(ok), "failed": failed,
            "successes": sum(bool(r["headline"]["success_final"]) for r in ok),
            "trials_to_success": to_success,
            "success_rate_per_trial": [float(np.mean([r["trials"][k]["success"] for r in ok
                                                      if len(r["trials"]) > k]))
                                       for k in range(1, trials + 1)],
            "opt_step_s_median_per_seed": [r["opt_step_s_median"] for r in ok],
            "opt_step_cpu_s_median_per_seed": [r["opt_step_cpu_s_median"] for r in ok],
            "trial_opt_s": [[t["opt_s"] for t in r["trials"][1:]] for r in ok],
        }
    return metrics


def headline(metrics: dict) -> dict:
    """Per task stem T: T_seeds, T_successes, T_trials_to_success_median (over the seeds
    that succeeded at some trial; NaN when none did), T_opt_step_s_median (wall) and
    T_opt_step_cpu_s_median (the thread's CPU time: the step's own cost on a shared machine)."""
    head = {}
    for stem, m in metrics.items():
        reached = [k for k in m["trials_to_success"] if k is not None]
        steps, cpu = m["opt_step_s_median_per_seed"], m["opt_step_cpu_s_median_per_seed"]
        head[f"{stem}_seeds"] = m["seeds"]
        head[f"{stem}_successes"] = m["successes"]
        head[f"{stem}_trials_to_success_median"] = float(np.median(reached)) if reached else math.nan
        head[f"{stem}_opt_step_s_median"] = float(np.median(steps)) if steps else math.nan
        head[f"{stem}_opt_step_cpu_s_median"] = float(np.median(cpu)) if cpu else math.nan
    return head
