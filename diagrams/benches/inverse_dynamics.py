"""``robogp bench inverse-dynamics``: the experiments of thesis §3.4 and the UR10 loop.

SCARA with model bias (Fig. 3.2): per run k, the data come from the SCARA with kinematics
perturbed by seed k (`ScaraConfig.kinematics_seed`), 2000 training and 2000 test samples
(one every 50 ms) of 200-sinusoid trajectories kept inside the joint limits, torque noise
σ = 0.01 N·m; FE, PP and SP use the nominal regressor; nMSE per joint for FE, PP, SP, GIP,
RBF, NN. Data efficiency (Fig. 3.3): nominal SCARA, 4000 + 4000 samples, GMSE against the
training size for NN, PP, RBF, GIP, each size spread evenly over the 200 s record
("efficiency") and, apart, its first samples ("efficiency_prefix": 250 span 12.5 s, so the
test extrapolates). UR10 (with friction): 20-sinusoid exploration about UR10_Q_REF for
training (the GPs on an evenly downsampled subset), another seed's plus the 30 cm circle
for the test — random reaching through position IK ("waypoints", the wrist turned at each
point) visits several IK branches, so that 160 points leave the test configurations far
from every training one (median distance 1.5 in [cos q, sin q]) and every data-driven
estimator extrapolates; nMSE of K_eq i for PP and SP (Φ^d with rotor inertia and kinetic
friction, §3.4.2), GIP with its friction option and as in (3.11) ("GIP_plain"), RBF, NN
(600 units). Loop: the GPs learn from PD on sinusoids as in the UR10 study
(`loop_gp_samples` of `loop_train_samples`; on 1000 of 3000 samples, 24 s of motion, GIP +
PD with friction lost the reference, 0.75 rad RMSE), then the UR10 tracking RMSE of PD,
GIP + PD, RBF + PD and the true-model InverseDynamicsController, without friction ("loop";
the true model is then exact) and with it ("loop_friction": every controller on the same
plant, the true model without its friction).
Speed on one thread: GIP posterior mean for 6 joints, one NLML with its gradient.
"""

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
import torch

from robogp.diagrams.benches.harness import BenchOptions, BenchReport, bench_config, quick_config
from robogp.diagrams.benches.inverse_dynamics_figures import plot_gmse_curve, plot_joint_nmse_bars, plot_nmse_boxes
from robogp.diagrams.benches.montecarlo import Run, run_monte_carlo
from robogp.diagrams.datasets import generate_dataset
from robogp.diagrams.inverse_dynamics_loop import TrackingConfig, compare_tracking, motor_torque
from robogp.diagrams.scara import ScaraConfig
from robogp.diagrams.ur10 import UR10Config
from robogp.models.arrays import even_subset, torch_threads
from robogp.models.datasets import Dataset
from robogp.models.dynamics import (
    FEInverseDynamics,
    GIPInverseDynamics,
    NNInverseDynamics,
    PPInverseDynamics,
    RBFInverseDynamics,
    RigidBodyRegressor,
    SPInverseDynamics,
    gip_features,
    gmse,
    nmse,
)
from robogp.models.gp import ExactGP
from robogp.models.robots import SCARA_NOMINAL, scara_urdf_text, ur10_urdf_text


@dataclass
class InverseDynamicsBenchConfig:
    """Sizes in samples (SCARA every `scara_log_period`, UR10 every 8 ms), durations in s;
    YAML via `yaml_load_typed`.

    The data sizes are the thesis' but for the UR10 test (reaching of `ur10_test_samples`
    plus the circle, 7850 samples, instead of 22324 + 2988); what the thesis leaves to its
    code (optimiser iterations, the subset for hyperparameters, NN epochs) is sized so
    that the full run fits in about half an hour of one CPU. The thesis gives no SCARA
    sample time (its torques come from (3.1) on the known trajectories); at 10 ms, 2000
    samples span 20 s, less than the periods of the slowest of the 200 sinusoids, so train
    and test sat in different parts of the joint space and every test extrapolated
    (seed 0: 70 % of GIP's joint-4 squared error from q4 below the training minimum); at
    50 ms, 100 s cover the excitation's range.
    """

    scara_samples: int = 2000
    scara_runs: int = 20
    scara_log_period: float = 0.05                  # s between SCARA samples
    torque_noise_std: float = 0.01                  # N·m
    efficiency_sizes: list[int] = field(default_factory=lambda: [250, 500, 1000, 2000, 4000])
    efficiency_test: int = 4000
    ur10_train_samples: int = 40000
    ur10_gp_samples: int = 4000
    ur10_test_samples: int = 4000                   # reaching; the circle is added
    ur10_trajectory: str = "sinusoids"              # "sinusoids" about UR10_Q_REF | "waypoints"
    ur10_position_std: float = 0.4                  # rad, of the sinusoids
    ur10_waypoint_period: float = 2.0               # s of trajectory per random point
    ur10_wrist_range: float = 1.5                   # rad, joint 6 turns at each point
    ur10_test_circle: bool = True                   # append the 30 cm circle to the test
    gip_friction: bool = True                       # GIP's friction option on the UR10
    gp_max_iter: int = 60                           # L-BFGS-B iterations
    gp_train_samples: int | None = 300              # hyperparameters on this subset
    nn_epochs: int = 60                             # SCARA: passes over the training set
    nn_epochs_ur10: int = 6                         # UR10: over 40000 samples
    nn_hidden: int = 400
    nn_hidden_ur10: int = 600
    loop_seconds: float = 10.0
    loop_train_samples: int = 40000                 # PD on sinusoids, as ur10_train_samples
    loop_gp_samples: int = 4000                     # downsampled with a constant step
    timing_samples: int = 4000
    seed: int = 0


QUICK = quick_config("inverse-dynamics", InverseDynamicsBenchConfig)


def _xyz(data: Dataset, rows: slice | np.ndarray = slice(None)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return data.q[rows], data.qd[rows], data.qdd[rows]


def _scara_estimators(cfg: InverseDynamicsBenchConfig, seed: int, names: Iterable[str] | None = None) -> dict:
    regressor = RigidBodyRegressor(scara_urdf_text(SCARA_NOMINAL))
    gp = dict(max_iter=cfg.gp_max_iter, train_samples=cfg.gp_train_samples, seed=seed)
    makers = {
        "FE": lambda: FEInverseDynamics(regressor),
        "PP": lambda: PPInverseDynamics(regressor, **gp),
        "SP": lambda: SPInverseDynamics(regressor, **gp),
        "GIP": lambda: GIPInverseDynamics(regressor.joint_types, **gp),
        "RBF": lambda: RBFInverseDynamics(regressor.num_joints, **gp),
        "NN": lambda: NNInverseDynamics(regressor.num_joints, hidden=cfg.nn_hidden,
                                        epochs=cfg.nn_epochs, seed=seed),
    }
    return {name: makers[name]() for name in (names or makers)}


def _scara_data(cfg: InverseDynamicsBenchConfig, samples: int, seed: int, kinematics_seed: int | None) -> Dataset:
    """`samples` SCARA samples every cfg.scara_log_period, torque noise cfg.torque_noise_std."""
    config = ScaraConfig(kinematics_seed=kinematics_seed, log_period=cfg.scara_log_period)
    return generate_dataset("scara", samples * cfg.scara_log_period, seed, config=config,
                            torque_noise_std=cfg.torque_noise_std)


def scara_run(seed: int, config: dict) -> dict:
    """One Monte Carlo run of the model-bias study: nMSE (joints,) per estimator."""
    cfg = InverseDynamicsBenchConfig(**config)
    train = _scara_data(cfg, cfg.scara_samples, 2 * seed, seed)
    test = _scara_data(cfg, cfg.scara_samples, 2 * seed + 1, seed)
    result = {"nmse": {}, "train_s": {}}
    for name, estimator in _scara_estimators(cfg, seed).items():
        start = time.perf_counter()
        estimator.fit(*_xyz(train), train.tau)
        result["train_s"][name] = time.perf_counter() - start
        result["nmse"][name] = nmse(test.tau, estimator.predict(*_xyz(test))).tolist()
    return result


def training_rows(size: int, recorded: int, subset: str) -> np.ndarray:
    """Indices of `size` of `recorded` samples: evenly spaced over the whole record
    ("stride", `even_subset`) or the first `size` ("prefix")."""
    if subset == "stride":
        return even_subset(recorded, size)
    if subset == "prefix":
        return np.arange(size)
    raise ValueError(f"subset: expected 'stride' or 'prefix', got {subset!r}")


def efficiency_run(seed: int, config: dict, subset: str = "stride") -> dict:
    """GMSE against the training size on the nominal SCARA (no model bias), each size's
    samples taken from one record by `training_rows(size, largest size, subset)`."""
    cfg = InverseDynamicsBenchConfig(**config)
    largest = max(cfg.efficiency_sizes)
    train = _scara_data(cfg, largest, 2 * seed, None)
    test = _scara_data(cfg, cfg.efficiency_test, 2 * seed + 1, None)
    curves = {}
    for size in cfg.efficiency_sizes:
        rows = training_rows(size, largest, subset)
        for name, estimator in _scara_estimators(cfg, seed, ("NN", "PP", "RBF", "GIP")).items():
            estimator.fit(*_xyz(train, rows), train.tau[rows])
            curves.setdefault(name, []).append(gmse(test.tau, estimator.predict(*_xyz(test))))
    return {"sizes": list(cfg.efficiency_sizes), "subset": subset, "gmse": curves}


def efficiency_prefix_run(seed: int, config: dict) -> dict:
    """`efficiency_run` on the first samples of the record: fewer samples span less of
    the joint space, so the small sizes measure extrapolation as much as efficiency."""
    return efficiency_run(seed, config, subset="prefix")


def _ur10_data(cfg: InverseDynamicsBenchConfig, samples: int, seed: int, circle: bool) -> Dataset:
    seconds = samples * UR10Config.log_period
    if cfg.ur10_trajectory == "waypoints":
        config = UR10Config(trajectory="waypoints", friction=True, ki=[0.0] * 6,
                            num_waypoints=max(1, int(seconds / cfg.ur10_waypoint_period)),
                            wrist_range=cfg.ur10_wrist_range)
    else:
        config = UR10Config(trajectory="sinusoids", friction=True, ki=[0.0] * 6,
                            position_std=cfg.ur10_position_std)
    data = generate_dataset("ur10", seconds, seed, config=config)
    if not circle:
        return data
    ring = replace(config, trajectory="circle")
    loop = generate_dataset("ur10", 2 * np.pi * ring.circle_radius / ring.circle_speed, seed, config=ring)
    joined = {name: np.concatenate([getattr(data, name), getattr(loop, name)])
              for name in ("time", "q", "qd", "qdd", "tau", "motor_current", "commanded_current",
                           "position_error", "velocity_error", "friction_torque")}
    return Dataset(**joined, metadata=data.metadata)


def ur10_run(seed: int, config: dict) -> dict:
    """UR10 with friction: nMSE of K_eq i per estimator; GIP's training time."""
    cfg = InverseDynamicsBenchConfig(**config)
    train = _ur10_data(cfg, cfg.ur10_train_samples, 100 + seed, circle=False)
    test = _ur10_data(cfg, cfg.ur10_test_samples, 200 + seed, circle=cfg.ur10_test_circle)
    step = max(1, cfg.ur10_train_samples // cfg.ur10_gp_samples)
    regressor = RigidBodyRegressor(ur10_urdf_text(markers=False))
    gp = dict(max_iter=cfg.gp_max_iter, train_samples=cfg.gp_train_samples, seed=seed)
    estimators = {"PP": PPInverseDynamics(regressor, joint_terms=True, **gp),
                  "SP": SPInverseDynamics(regressor, joint_terms=True, **gp),
                  "GIP": GIPInverseDynamics(regressor.joint_types, friction=cfg.gip_friction, **gp),
                  "GIP_plain": GIPInverseDynamics(regressor.joint_types, **gp),
                  "RBF": RBFInverseDynamics(6, **gp),
                  "NN": NNInverseDynamics(6, hidden=cfg.nn_hidden_ur10, epochs=cfg.nn_epochs_ur10,
                                          seed=seed)}
    y_train, y_test = motor_torque(train), motor_torque(test)
    result = {"nmse": {}, "train_s": {}, "gp_samples": len(range(0, train.num_samples, step)),
              "test_samples": test.num_samples}
    for name, estimator in estimators.items():
        rows = slice(None) if name == "NN" else slice(0, None, step)
        start = time.perf_counter()
        estimator.fit(*_xyz(train, rows), y_train[rows])
        result["train_s"][name] = time.perf_counter() - start
        result["nmse"][name] = nmse(y_test, estimator.predict(*_xyz(test))).tolist()
    return result


def loop_run(seed: int, config: dict, friction: bool = False) -> dict:
    """Tracking RMSE on the UR10: the models learn K_eq i under PD on sinusoids of one
    seed, then track those of another. Without friction the true-model inverse dynamics
    is exact; with it, every controller (true-model inverse dynamics included) drives
    the same plant with friction. GIP uses its friction option in both: K_eq i holds the
    drive's motor damping, linear in q̇, which (3.8) lacks."""
    cfg = InverseDynamicsBenchConfig(**config)
    data = generate_dataset("ur10", cfg.loop_train_samples * UR10Config.log_period, 300 + seed,
                            config=UR10Config(ki=[0.0] * 6, friction=friction))
    rows = slice(0, None, max(1, cfg.loop_train_samples // cfg.loop_gp_samples))
    gp = dict(max_iter=cfg.gp_max_iter, train_samples=cfg.gp_train_samples, seed=seed)
    models = {"gip": GIPInverseDynamics(["revolute"] * 6, friction=cfg.gip_friction, **gp),
              "rbf": RBFInverseDynamics(6, **gp)}
    for model in models.values():
        model.fit(*_xyz(data, rows), motor_torque(data)[rows])
    return compare_tracking(models, TrackingConfig(duration=cfg.loop_seconds, friction=friction,
                                                   seed=400 + seed))


def loop_friction_run(seed: int, config: dict) -> dict:
    """`loop_run` on the UR10 with friction."""
    return loop_run(seed, config, friction=True)


def speed(cfg: InverseDynamicsBenchConfig, rounds: int = 20, repeats: int = 10) -> dict:
    """One-thread timings of GIP at N = timing_samples (random UR10-like inputs), and two
    yardsticks of the machine: one plain numpy (6, 28) × (28, N) float64 product (the
    q̈, q̇_v factor of a prediction done by BLAS), and the prediction's floor: its
    multiply-adds (`GIPMean.multiply_adds`) at the rate of a 512 × 512 matrix product.
    The prediction and the yardsticks take turns, `repeats` each in every one of `rounds`,
    so that a busy spell of a shared machine weighs on them alike."""
    with torch_threads(1):
        rng = np.random.default_rng(cfg.seed)
        n, count = 6, cfg.timing_samples
        q, qd, qdd = rng.uniform(-2, 2, (3, count, n))
        tau = rng.normal(size=(count, n))
        model = GIPInverseDynamics(["revolute"] * n, max_iter=1, train_samples=50).fit(q, qd, qdd, tau)
        x, a = np.concatenate([q[0], qd[0]]), qdd[0]
        weights, monomials = rng.normal(size=(n, 28)), rng.normal(size=(28, count))
        square = rng.normal(size=(2, 512, 512))
        timed = {"predict": lambda: model.predict_torque(x, a), "product": lambda: weights @ monomials,
                 "gemm": lambda: square[0] @ square[1]}
        seconds = {name: [] for name in timed}
        for _ in range(rounds):
            for name, fn in timed.items():
                seconds[name] += [_seconds(fn) for _ in range(repeats)]
        gp = model.gps_[0]
        features = torch.as_tensor(gip_features(q, qd, qdd, model.joint_types))
        single = ExactGP(gp.kernels_[0], noise_std=0.1).fit(features, torch.as_tensor(tau[:, 0]),
                                                             optimizer=None)

        def nlml_gradient() -> None:
            for parameter in single.hyper_.parameters():
                parameter.grad = None
            single.negative_log_marginal_likelihood().backward()

        gradient = [_seconds(nlml_gradient) for _ in range(3)]
    gemm_flops = 2 * 512 ** 3 / min(seconds["gemm"])
    return {"samples": count, "predict_us_median": 1e6 * float(np.median(seconds["predict"])),
            "nlml_grad_s_median": float(np.median(gradient)),
            "reference_product_us_median": 1e6 * float(np.median(seconds["product"])),
            "gemm_gflops": gemm_flops / 1e9,
            "predict_floor_us": 1e6 * 2 * model.predict_multiply_adds / gemm_flops}


def _seconds(fn: Callable[[], object]) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def planned_runs(cfg: InverseDynamicsBenchConfig, runs: int | None) -> list[Run]:
    config = asdict(cfg)
    scara = [Run(f"scara_seed{k:03d}", {"kind": "scara", "seed": k, "config": config})
             for k in range(runs or cfg.scara_runs)]
    single = [Run(f"{kind}_seed000", {"kind": kind, "seed": 0, "config": config})
              for kind in ("efficiency", "efficiency_prefix", "ur10", "loop", "loop_friction")]
    return scara[:1] + single + scara[1:]


RUNNERS = {"scara": scara_run, "efficiency": efficiency_run, "efficiency_prefix": efficiency_prefix_run,
           "ur10": ur10_run, "loop": loop_run, "loop_friction": loop_friction_run}


def _run(kind: str, seed: int, config: dict) -> dict:
    return RUNNERS[kind](seed=seed, config=config)


def run(options: BenchOptions) -> BenchReport:
    cfg = bench_config("inverse-dynamics", InverseDynamicsBenchConfig, options)
    runs = planned_runs(cfg, options.seeds)
    results = run_monte_carlo(runs, _run, Path(options.out) / "inverse_dynamics_runs",
                              resume=options.resume, quiet=options.quiet, label="inverse-dynamics",
                              workers=options.workers, ray=options.ray)
    metrics = summarise(runs, results)
    metrics["speed"] = speed(cfg)
    out = Path(options.out)
    figures = [plot_nmse_boxes(metrics["scara"]["nmse"], out / "inverse_dynamics_scara_nmse.png")]
    if metrics.get("efficiency"):
        figures.append(plot_gmse_curve(metrics["efficiency"]["sizes"], metrics["efficiency"]["gmse"],
                                       out / "inverse_dynamics_gmse.png",
                                       prefix=metrics.get("efficiency_prefix", {}).get("gmse")))
    if metrics.get("ur10"):
        figures.append(plot_joint_nmse_bars(metrics["ur10"]["nmse"], out / "inverse_dynamics_ur10_nmse.png"))
    head = {**headline(metrics, cfg), "workers": options.workers}
    return BenchReport(headline=head, metrics=metrics, config=cfg,
                       figures=[str(path) for path in figures])


def summarise(runs: list[Run], results: dict) -> dict:
    """SCARA nMSE lists (runs × joints) per estimator; the single runs as they came."""
    metrics = {"scara": {"nmse": {}, "train_s": {}}, "failed": []}
    for run in runs:
        result = results[run.key]
        if result["failed"]:
            metrics["failed"].append({"key": run.key, "error": result["error"]})
        elif run.args["kind"] == "scara":
            for name, values in result["nmse"].items():
                metrics["scara"]["nmse"].setdefault(name, []).append(values)
                metrics["scara"]["train_s"].setdefault(name, []).append(result["train_s"][name])
        else:
            metrics[run.args["kind"]] = {k: v for k, v in result.items() if k not in ("failed", "args")}
    return metrics


def headline(metrics: dict, cfg: InverseDynamicsBenchConfig) -> dict:
    nan = float("nan")
    scara = metrics["scara"]["nmse"]
    head: dict = {"scara_runs": len(scara.get("GIP", [])), "scara_runs_planned": cfg.scara_runs}
    for name in ("gip", "rbf", "nn", "pp", "sp", "fe"):
        values = np.asarray(scara.get(name.upper(), []))
        for j in range(4):
            head[f"scara_{name}_median_nmse_j{j + 1}"] = float(np.median(values[:, j])) if values.size else nan
    head["scara_gip_max_nmse"] = float(np.max(scara["GIP"])) if scara.get("GIP") else nan
    ur10 = metrics.get("ur10", {}).get("nmse", {})
    head["ur10_joints"] = 6
    if ur10:
        gip, rbf, nn = (np.asarray(ur10[k]) for k in ("GIP", "RBF", "NN"))
        head["ur10_joints_gip_best"] = int(((gip < rbf) & (gip < nn)).sum())
        for name, values in ur10.items():
            for j, value in enumerate(values):
                head[f"ur10_{name.lower()}_nmse_j{j + 1}"] = value
        head[f"gip_train_s_6joints_n{metrics['ur10']['gp_samples']}"] = metrics["ur10"]["train_s"]["GIP"]
    loop = metrics.get("loop", {})
    for name in ("pd", "gip_pd", "rbf_pd", "true_id"):
        head[f"loop_rmse_{name}"] = loop.get(name, {}).get("rmse_rad", nan)
        head[f"loop_friction_rmse_{name}"] = metrics.get("loop_friction", {}).get(name, {}).get("rmse_rad", nan)
    head["loop_realtime_factor"] = loop.get("gip_pd", {}).get("realtime_factor", nan)
    head["loop_pd_over_gip_pd"] = head["loop_rmse_pd"] / head["loop_rmse_gip_pd"]
    head["loop_gip_pd_over_true_id"] = head["loop_rmse_gip_pd"] / head["loop_rmse_true_id"]
    head["loop_friction_pd_over_gip_pd"] = head["loop_friction_rmse_pd"] / head["loop_friction_rmse_gip_pd"]
    head["loop_friction_gip_pd_over_true_id"] = (head["loop_friction_rmse_gip_pd"]
                                                 / head["loop_friction_rmse_true_id"])
    for kind in ("efficiency", "efficiency_prefix"):
        if metrics.get(kind):
            head.update(_efficiency_headline(kind, metrics[kind]))
    head["gip_predict_us_median"] = metrics["speed"]["predict_us_median"]
    head[f"gip_nlml_grad_s_n{metrics['speed']['samples']}"] = metrics["speed"]["nlml_grad_s_median"]
    head["reference_product_us_median"] = metrics["speed"]["reference_product_us_median"]
    head["gip_predict_floor_us"] = metrics["speed"]["predict_floor_us"]
    head["gemm_gflops"] = metrics["speed"]["gemm_gflops"]
    head["runs_failed"] = len(metrics["failed"])
    return head


def _efficiency_headline(kind: str, efficiency: dict) -> dict:
    """The GMSE at the largest size per estimator, the sizes where GIP is below both RBF
    and NN, GIP / PP at its worst size and at the largest, keys prefixed by `kind`."""
    curves = {name: np.asarray(values) for name, values in efficiency["gmse"].items()}
    head = {f"{kind}_{name.lower()}_gmse_n{efficiency['sizes'][-1]}": float(values[-1])
            for name, values in curves.items()}
    gip, pp = curves["GIP"], curves["PP"]
    head[f"{kind}_gip_below_rbf_nn_sizes"] = int(((gip < curves["RBF"]) & (gip < curves["NN"])).sum())
    head[f"{kind}_sizes"] = len(gip)
    head[f"{kind}_gip_over_pp_max"] = float((gip / pp).max())
    head[f"{kind}_gip_over_pp_largest"] = float(gip[-1] / pp[-1])
    return head
