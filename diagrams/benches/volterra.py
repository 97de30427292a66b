"""``robogp bench volterra``: the Volterra experiments of thesis §6.5.

Experiment 1 (Fig. 6.1): system (6.36), m = 6, r = 3, 1000 training and 1000 test
samples of Gaussian input, σ_n = 4; Setup 1 trains and tests with input std 4, Setup 2
trains with std 1 and tests with std 4; PK, IPK and MPK on the same data in each run.
Experiment 2 (Fig. 6.3-6.4): the Wiener system (6.38), m = 70, r = 2..5, 3500 training
and 3500 test samples of unit Gaussian input, SNR 20 dB and 5 dB; MPK and SED-MPK.
Metric: Fit% on the noiseless test output.
"""

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import torch

from robogp.diagrams.benches.harness import BenchOptions, BenchReport, bench_config, quick_config
from robogp.diagrams.benches.montecarlo import Run, run_monte_carlo
from robogp.diagrams.benches.volterra_figures import plot_setups, plot_wiener
from robogp.models.gp.linalg import cholesky_solve, robust_cholesky
from robogp.models.volterra import fit_percent, fit_volterra, spinelli_monomials, spinelli_system, wiener_system

SETUP_KERNELS = ("PK", "IPK", "MPK")
WIENER_KERNELS = ("MPK", "SEDMPK")
SETUP_TRAIN_STD = {1: 4.0, 2: 1.0}
TRUE_TERMS = "LS on true terms"  # the reference estimator of experiment 1, beside the kernels


@dataclass
class VolterraBenchConfig:
    """Protocol of the bench (sizes in samples, noise as a std or an SNR in dB); YAML via
    `yaml_load_typed` (``robogp bench volterra --config FILE``)."""

    samples: int = 1000
    memory: int = 6
    order: int = 3
    noise_std: float = 4.0
    test_std: float = 4.0
    runs: int = 100
    max_iter: int = 150                 # L-BFGS-B iterations per training, experiment 1
    wiener_samples: int = 3500
    wiener_memory: int = 70
    wiener_orders: list[int] = field(default_factory=lambda: [2, 3, 4, 5])
    wiener_snr_db: list[float] = field(default_factory=lambda: [20.0, 5.0])
    wiener_low_snr_orders: list[int] = field(default_factory=lambda: [2, 3])  # also at the second SNR (Fig. 6.3)
    wiener_runs_main: int = 10          # r = 3 at 20 dB, the headline configuration
    wiener_runs_other: int = 5
    wiener_max_iter: int = 150          # L-BFGS-B iterations on the warm-start subset
    wiener_warm_start: int | None = 1000      # samples of that subset; then refined on all 3500
    wiener_fine_iter: int = 10          # L-BFGS-B iterations on all samples
    seed: int = 0


QUICK = quick_config("volterra", VolterraBenchConfig)


def setup_data(setup: int, seed: int,
               cfg: VolterraBenchConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Experiment 1's data of one run: u_train, noisy y_train, u_test and noiseless z_test (T,)."""
    rng = np.random.default_rng([1, setup, cfg.seed, seed])
    u_train = rng.normal(0.0, SETUP_TRAIN_STD[setup], cfg.samples)
    u_test = rng.normal(0.0, cfg.test_std, cfg.samples)
    y_train = spinelli_system(u_train) + rng.normal(0.0, cfg.noise_std, cfg.samples)
    return u_train, y_train, u_test, spinelli_system(u_test)


def setup_run(setup: int, seed: int, config: dict) -> dict:
    """One run of experiment 1: PK, IPK and MPK trained and tested on the same data."""
    cfg = VolterraBenchConfig(**config)
    u_train, y_train, u_test, z_test = setup_data(setup, seed, cfg)
    return _fit_all(SETUP_KERNELS, u_train, y_train, u_test, z_test, cfg.memory, cfg.order, seed,
                    dict(max_iter=cfg.max_iter))


def true_terms_fit(setup: int, seed: int, cfg: VolterraBenchConfig) -> float:
    """Fit% of least squares on the 14 monomials of (6.36) and a constant: an estimator told
    which terms the system has, the reference that no kernel's Fit should be far above."""
    u_train, y_train, u_test, z_test = setup_data(setup, seed, cfg)
    def design(u: np.ndarray) -> np.ndarray:
        return np.column_stack([np.ones(len(u)), spinelli_monomials(u)])
    coefficients = np.linalg.lstsq(design(u_train), y_train, rcond=None)[0]
    return fit_percent(z_test, design(u_test) @ coefficients)


def wiener_run(order: int, snr_db: float, seed: int, config: dict) -> dict:
    """One run of experiment 2: MPK and SED-MPK on the Wiener system of `order`."""
    cfg = VolterraBenchConfig(**config)
    rng = np.random.default_rng([2, order, int(snr_db), cfg.seed, seed])
    u_train = rng.normal(0.0, 1.0, cfg.wiener_samples)
    u_test = rng.normal(0.0, 1.0, cfg.wiener_samples)
    z_train = wiener_system(u_train, order)
    noise_std = z_train.std() / 10.0 ** (snr_db / 20.0)
    y_train = z_train + rng.normal(0.0, noise_std, cfg.wiener_samples)
    return _fit_all(WIENER_KERNELS, u_train, y_train, u_test, wiener_system(u_test, order),
                    cfg.wiener_memory, order, seed,
                    dict(max_iter=cfg.wiener_max_iter, warm_start=cfg.wiener_warm_start,
                         fine_iter=cfg.wiener_fine_iter))


def _fit_all(kernels: Sequence[str], u_train: np.ndarray, y_train: np.ndarray, u_test: np.ndarray, z_test: np.ndarray,
             memory: int, order: int, seed: int, training: dict) -> dict:
    fits, seconds = {}, {}
    for kernel in kernels:
        start = time.perf_counter()
        model = fit_volterra(u_train, y_train, memory, order, kernel, seed=seed, **training)
        seconds[kernel] = time.perf_counter() - start
        fits[kernel] = fit_percent(z_test, model.predict(u_test))
    return {"fit": fits, "train_s": seconds}


def planned_runs(cfg: VolterraBenchConfig, runs: int | None) -> list[Run]:
    """Every run, round-robin over Setup 1, Setup 2 and the Wiener configurations so that
    a sweep stopped early has results of each kind."""
    config = asdict(cfg)
    setups = [[Run(f"setup{s}_seed{k:03d}", {"setup": s, "seed": k, "config": config})
               for k in range(runs or cfg.runs)] for s in (1, 2)]
    wiener = []
    for order in cfg.wiener_orders:
        for snr in cfg.wiener_snr_db:
            if snr != cfg.wiener_snr_db[0] and order not in cfg.wiener_low_snr_orders:
                continue
            main = order == 3 and snr == cfg.wiener_snr_db[0]
            count = runs or (cfg.wiener_runs_main if main else cfg.wiener_runs_other)
            wiener += [Run(f"wiener_r{order}_snr{int(snr)}_seed{k:03d}",
                           {"order": order, "snr_db": snr, "seed": k, "config": config})
                       for k in range(count)]
    wiener.sort(key=lambda run: run.args["seed"])  # stable: the first seed of every configuration first
    lists = [setups[0], setups[1], wiener]
    merged = []
    for position in range(max(map(len, lists))):
        merged += [items[position] for items in lists if position < len(items)]
    return merged


def _run(**args: float | dict) -> dict:
    return wiener_run(**args) if "order" in args else setup_run(**args)


def cholesky_path_overhead(cfg: VolterraBenchConfig, repeats: int = 5) -> dict:
    """Wall time of our Cholesky solve path against bare torch on the same MPK Gram matrix."""
    rng = np.random.default_rng(cfg.seed)
    u = rng.normal(0.0, 1.0, cfg.samples)
    model = fit_volterra(u, spinelli_system(u) + rng.normal(0, cfg.noise_std, cfg.samples),
                         cfg.memory, cfg.order, "MPK", max_iter=5)
    with torch.no_grad():
        gram = model.gp.hyper_.gram(model.gp.X_)
    rhs = model.gp._residual

    def ours() -> None:
        cholesky_solve(robust_cholesky(gram)[0], rhs)

    def bare() -> None:
        torch.cholesky_solve(rhs[..., None], torch.linalg.cholesky(gram))

    ours_s, bare_s = _best_time(ours, repeats), _best_time(bare, repeats)
    return {"cholesky_path_s": ours_s, "bare_torch_s": bare_s, "ratio": ours_s / bare_s}


def _best_time(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def run(options: BenchOptions) -> BenchReport:
    cfg = bench_config("volterra", VolterraBenchConfig, options)
    runs = planned_runs(cfg, options.seeds)
    results = run_monte_carlo(runs, _run, Path(options.out) / "volterra_runs", resume=options.resume,
                              quiet=options.quiet, label="volterra", workers=options.workers,
                              ray=options.ray)
    metrics = summarise(runs, results, cfg)
    metrics["cholesky_path"] = cholesky_path_overhead(cfg)
    figures = [plot_setups(metrics, Path(options.out) / "volterra_setups.png"),
               plot_wiener(metrics, Path(options.out) / "volterra_wiener.png")]
    head = {**headline(metrics, cfg), "workers": options.workers}
    return BenchReport(headline=head, metrics=metrics, config=cfg,
                       figures=[str(path) for path in figures])


def summarise(runs: list[Run], results: dict, cfg: VolterraBenchConfig) -> dict:
    """Fit% lists and their medians per configuration and kernel, and failed runs."""
    groups: dict[str, dict] = {}
    failed = []
    for run in runs:
        result = results[run.key]
        if result["failed"]:
            failed.append({"key": run.key, "error": result["error"]})
            continue
        group = groups.setdefault(_group(run), {"fit": {}, "train_s": {}})
        for kernel, value in result["fit"].items():
            group["fit"].setdefault(kernel, []).append(value)
            group["train_s"].setdefault(kernel, []).append(result["train_s"][kernel])
        if "setup" in run.args:
            group["fit"].setdefault(TRUE_TERMS, []).append(
                true_terms_fit(run.args["setup"], run.args["seed"], VolterraBenchConfig(**run.args["config"])))
    for group in groups.values():
        group["runs"] = len(next(iter(group["train_s"].values())))
        group["median_fit"] = {k: float(np.median(v)) for k, v in group["fit"].items()}
        group["mean_fit"] = {k: float(np.mean(v)) for k, v in group["fit"].items()}
        group["median_train_s"] = {k: float(np.median(v)) for k, v in group["train_s"].items()}
    return {"groups": groups, "failed": failed}


def _group(run: Run) -> str:
    if "setup" in run.args:
        return f"setup{run.args['setup']}"
    return f"wiener_r{run.args['order']}_snr{int(run.args['snr_db'])}"


def headline(metrics: dict, cfg: VolterraBenchConfig) -> dict:
    groups = metrics["groups"]
    empty = {"runs": 0, "median_fit": {}, "median_train_s": {}}
    head = {}
    for setup in (1, 2):
        group = groups.get(f"setup{setup}", empty)
        head[f"runs_setup{setup}"] = group["runs"]
        for kernel in SETUP_KERNELS:
            head[f"setup{setup}_median_fit_{kernel}"] = group["median_fit"].get(kernel, float("nan"))
        head[f"setup{setup}_median_fit_true_terms_LS"] = group["median_fit"].get(TRUE_TERMS, float("nan"))
    main = groups.get(f"wiener_r3_snr{int(cfg.wiener_snr_db[0])}", empty)
    head["wiener_runs_r3_snr20"] = main["runs"]
    for kernel in WIENER_KERNELS:
        head[f"wiener_r3_snr20_median_fit_{kernel}"] = main["median_fit"].get(kernel, float("nan"))
    head[f"train_s_MPK_n{cfg.samples}"] = groups.get("setup1", empty)["median_train_s"].get("MPK", float("nan"))
    head[f"train_s_SEDMPK_n{cfg.wiener_samples}"] = main["median_train_s"].get("SEDMPK", float("nan"))
    for name, group in sorted(groups.items()):
        if name.startswith("wiener") and name != f"wiener_r3_snr{int(cfg.wiener_snr_db[0])}":
            for kernel, value in group["median_fit"].items():
                head[f"{name}_median_fit_{kernel}"] = value
    if "cholesky_path" in metrics:
        head["cholesky_path_over_bare_torch"] = metrics["cholesky_path"]["ratio"]
    head["runs_failed"] = len(metrics["failed"])
    return head
