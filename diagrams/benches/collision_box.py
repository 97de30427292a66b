"""``robogp bench collision-box``: the box scenario alone (`robogp.diagrams.collision_box`,
whose docstring gives the protocol), its monitor fitted by `free_run_monitor`; ``robogp
bench collision`` runs the same scenario with the collision bench's models."""

import time

from robogp.diagrams.benches.harness import BenchOptions, BenchReport, bench_config
from robogp.diagrams.collision_box import BoxScenarioConfig, box_headline, box_runs, free_run_monitor


def run(options: BenchOptions) -> BenchReport:
    """The box scenario with and without a reaction (about a minute)."""
    cfg = bench_config("collision-box", BoxScenarioConfig, options)
    start = time.perf_counter()
    monitor = free_run_monitor(cfg, seed=cfg.seed)
    fit_s = time.perf_counter() - start
    runs = box_runs(cfg, monitor)
    return BenchReport(headline=box_headline(runs), metrics={"box": runs, "monitor_fit_s": fit_s},
                       config=cfg)
