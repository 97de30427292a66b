"""``robogp bench kinematics``: structure identification and GP forward kinematics (thesis §2.6).

Monte Carlo (§2.6.1): random chains, n = 6, T = 50 samples of 10-sinusoid joint signals;
every (unordered marker pair, joint) triplet scored by the three tests, noiseless, and
the chain identified again through the ideal camera's noise model. UR10 (§2.6.2–2.6.4):
marker poses from the DH model plus that noise; samples until every triplet is correct;
FK GP on 100 random samples; the controller (2.24) to random targets, reached poses
measured by the same model, then again after adding them to the data. Not yet here: the
rendered-camera UR10 run (camera_* keys are NaN).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import numpy as np
import torch

from robogp.diagrams.bench import BenchOptions, BenchReport
from robogp.diagrams.montecarlo import Run, run_monte_carlo
from robogp.models.kinematics import GPForwardKinematics, identify_structure, score_all_triplets
from robogp.models.kinematics.control import ControllerConfig, pose_vector_of, solve_joint_positions
from robogp.models.kinematics.poses import rotation_to_ypr, wrap_angle
from robogp.models.robots import UR10_Q_REF, random_chain, ur10_camera_pose, ur10_marker_poses
from robogp.models.robots.ur10 import ur10_link_frames


@dataclass(frozen=True)
class KinematicsBenchConfig:
    """Protocol: chains and samples; noise [m, rad] of the ideal camera; thresholds ξ_t [m], ξ_o [rad]."""

    chains: int = 64
    links: int = 6
    samples: int = 50
    position_noise: float = 0.002
    rotation_noise: float = 0.01
    xi_t: float = 0.02
    xi_o: float = 0.1
    ur10_samples: tuple[int, ...] = (50, 100, 200, 400, 800, 1300, 2103)
    fk_train: int = 100
    fk_test: int = 2121
    targets: int = 5
    seed: int = 0


QUICK = KinematicsBenchConfig(chains=2, ur10_samples=(50, 200), fk_test=200, targets=2)


def sinusoid_signals(num_joints: int, samples: int, seed: int, amplitude=(0.05, 0.3)) -> np.ndarray:
    """Each joint a sum of 10 sinusoids, amplitudes U[amplitude] [rad or m], frequencies U[0.05, 0.5] Hz, over 10 s."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 10.0, samples)[:, None, None]
    a = rng.uniform(*amplitude, (10, num_joints))
    f, phase = rng.uniform(0.05, 0.5, (10, num_joints)), rng.uniform(0, 2 * np.pi, (10, num_joints))
    return (a * np.sin(2 * np.pi * f * t + phase)).sum(axis=1)


def add_camera_noise(poses: np.ndarray, position_std: float, rotation_std: float, rng) -> np.ndarray:
    """The ideal camera's noise model (IdealMarkerCamera) on poses (T, M, 4, 4) [m]."""
    from scipy.spatial.transform import Rotation

    noisy = poses.copy()
    noisy[..., :3, 3] += rng.normal(0.0, position_std, poses.shape[:-2] + (3,))
    rotations = Rotation.from_rotvec(rng.normal(0.0, rotation_std, (poses.shape[0] * poses.shape[1], 3)))
    noisy[..., :3, :3] = rotations.as_matrix().reshape(poses.shape[:2] + (3, 3)) @ poses[..., :3, :3]
    return noisy


def chain_run(seed: int, links: int, samples: int, position_noise: float, rotation_noise: float,
              xi_t: float, xi_o: float) -> dict:
    """One Monte Carlo robot: every triplet's labels and verdicts, then the noisy identification."""
    torch.set_num_threads(1)
    chain = random_chain(links, seed)
    q = sinusoid_signals(links - 1, samples, seed)
    poses = chain.marker_poses(q)
    link_of = {m: k for k, m in enumerate(chain.marker_sequence)}
    rows = []
    for r in score_all_triplets(poses, q, xi_t, xi_o, seed=seed):
        lower, upper = sorted((link_of[r.marker_1], link_of[r.marker_2]))
        connected = upper == lower + 1 and chain.joint_signals[lower] == r.joint
        rows.append({"kind": chain.joint_types[lower] if connected else "none", "prismatic": r.prismatic,
                     "rotation_variance": r.rotation_variance, "linear": r.revolute_linear,
                     "nonlinear": r.revolute_nonlinear, "verdict": r.verdict})
    noisy = add_camera_noise(poses, position_noise, rotation_noise, np.random.default_rng([seed, 1]))
    s = identify_structure(noisy, q, xi_t, xi_o, seed=seed)
    correct = s.identified and (s.marker_sequence, s.joint_types, s.joint_signals) == (
        chain.marker_sequence, chain.joint_types, chain.joint_signals)
    return {"triplets": rows, "noisy_correct": bool(correct), "noisy_reason": s.reason}


def ur10_poses(q: np.ndarray) -> np.ndarray:
    """Every UR10 marker's pose in the camera frame (T, 7, 4, 4) [m] at q (T, 6) [rad]."""
    return np.linalg.inv(ur10_camera_pose()) @ ur10_link_frames(q) @ ur10_marker_poses()


def ur10_experiments(config: KinematicsBenchConfig) -> dict:
    rng = np.random.default_rng([config.seed, 10])
    n = max(config.ur10_samples)
    q = UR10_Q_REF + sinusoid_signals(6, n, config.seed + 100, amplitude=(0.05, 0.3))
    poses = add_camera_noise(ur10_poses(q), config.position_noise, config.rotation_noise, rng)
    truth = ((0, 1, 2, 3, 4, 5, 6), ("revolute",) * 6, (0, 1, 2, 3, 4, 5))
    curve, samples_to_correct, identify_s = [], None, float("nan")
    for count in config.ur10_samples:
        start = time.perf_counter()
        s = identify_structure(poses[:count], q[:count], config.xi_t, config.xi_o, seed=config.seed)
        elapsed = time.perf_counter() - start
        ok = s.identified and (s.marker_sequence, s.joint_types, s.joint_signals) == truth
        curve.append({"samples": count, "correct": bool(ok), "reason": s.reason,
                      "linear_f_r": [r.revolute_linear for r in s.residuals]})
        if ok and samples_to_correct is None:
            samples_to_correct, identify_s, structure = count, elapsed, s
    if samples_to_correct is None:
        return {"curve": curve, "samples_to_correct": -1, "identify_s": identify_s}
    return {"curve": curve, "samples_to_correct": samples_to_correct, "identify_s": identify_s,
            **fk_and_control(config, structure, q, poses)}


def fk_and_control(config, structure, q, poses) -> dict:
    rng = np.random.default_rng([config.seed, 20])
    train = rng.choice(len(q), config.fk_train, replace=False)
    fk = GPForwardKinematics(structure, seed=config.seed).fit(q[train], poses[train, 6])
    q_test = UR10_Q_REF + sinusoid_signals(6, config.fk_test, config.seed + 200, amplitude=(0.05, 0.3))
    truth, predicted = ur10_poses(q_test)[:, 6], fk.predict(q_test)
    errors = np.concatenate([predicted[:, :3, 3] - truth[:, :3, 3],
                             wrap_angle(rotation_to_ypr(predicted[:, :3, :3]) - rotation_to_ypr(truth[:, :3, :3]))], 1)
    fk_rmse = np.sqrt(np.mean(errors ** 2, axis=0))
    q_targets = q_test[rng.choice(len(q_test), config.targets, replace=False)]
    first = control_errors(fk, q_targets, q[0])
    reached = np.stack([row["q"] for row in first["runs"]])
    fk2 = GPForwardKinematics(structure, seed=config.seed).fit(np.vstack([q[train], reached]),
                                                              np.concatenate([poses[train, 6], ur10_poses(reached)[:, 6]]))
    second = control_errors(fk2, q_targets, q[0])
    return {"fk_rmse": fk_rmse.tolist(), "ctrl_rmse": first["rmse"], "ctrl2_rmse": second["rmse"]}


def control_errors(fk, q_targets, q_start) -> dict:
    X_targets = ur10_poses(q_targets)[:, 6]
    runs = []
    for X in X_targets:
        q, e_p, iterations = solve_joint_positions(fk, q_start, X, ControllerConfig(step=0.05, max_iterations=300))
        reached = pose_vector_of(ur10_poses(q[None])[0, 6])
        difference = reached - pose_vector_of(X)
        difference[3:] = wrap_angle(difference[3:])
        runs.append({"q": q, "e_p": e_p, "iterations": iterations, "error": difference})
    rmse = np.sqrt(np.mean(np.stack([r["error"] for r in runs]) ** 2, axis=0))
    return {"runs": runs, "rmse": rmse.tolist()}


def confusion(rows: list[dict], config: KinematicsBenchConfig) -> dict:
    """Confusion counts [[TP, FN], [FP, TN]] of the prismatic test, the linear test alone and the pair."""
    tests = {
        "prismatic": ("prismatic", lambda r: r["prismatic"] < config.xi_t and r["rotation_variance"] < config.xi_o ** 2),
        "revolute_linear": ("revolute", lambda r: r["linear"] < config.xi_t),
        "revolute_pair": ("revolute", lambda r: r["linear"] < config.xi_t and r["nonlinear"] < config.xi_o),
    }
    out = {}
    for name, (kind, positive) in tests.items():
        m = np.zeros((2, 2), dtype=int)
        for r in rows:
            m[0 if r["kind"] == kind else 1, 0 if positive(r) else 1] += 1
        out[name] = m.tolist()
    return out


def plot_figures(matrices: dict, curve: list, out) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    for ax, (name, m) in zip(axes, matrices.items()):
        ax.imshow(np.array(m), cmap="Blues")
        for (i, j), value in np.ndenumerate(np.array(m)):
            ax.text(j, i, str(value), ha="center", va="center")
        ax.set(title=name.replace("_", " "), xticks=[0, 1], yticks=[0, 1], xticklabels=["class 1", "class 2"],
               yticklabels=["class 1", "class 2"], xlabel="predicted", ylabel="true")
    fig.tight_layout()
    confusion_path = out / "kinematics_confusion.png"
    fig.savefig(confusion_path, dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(5, 3.4))
    counts = [c["samples"] for c in curve]
    ax.semilogy(counts, [np.median(c["linear_f_r"]) if c["linear_f_r"] else np.nan for c in curve], "o-",
                label="median f_r (2.18) of tested triplets")
    ax.set(xlabel="samples", ylabel="f_r [m]", title="UR10: f_r against samples")
    ax.legend()
    fig.tight_layout()
    curve_path = out / "kinematics_fr_vs_samples.png"
    fig.savefig(curve_path, dpi=120)
    plt.close(fig)
    return [str(confusion_path), str(curve_path)]


def run(options: BenchOptions) -> BenchReport:
    config = QUICK if options.quick else KinematicsBenchConfig()
    if options.seeds is not None:
        config = replace(config, chains=options.seeds)
    runs = [Run(f"chain_{seed}", dict(seed=seed, links=config.links, samples=config.samples,
                                      position_noise=config.position_noise, rotation_noise=config.rotation_noise,
                                      xi_t=config.xi_t, xi_o=config.xi_o)) for seed in range(config.chains)]
    results = run_monte_carlo(runs, chain_run, options.out / "kinematics_runs", resume=options.resume,
                              quiet=options.quiet, label="chains", workers=options.workers,
                              ray=options.ray)
    finished = [r for r in results.values() if not r["failed"]]
    rows = [row for r in finished for row in r["triplets"]]
    matrices = confusion(rows, config)
    pair_correct = sum(all(_pair_correct(row, config) for row in r["triplets"]) for r in finished)
    triplets_correct = sum(_pair_correct(row, config) for row in rows)
    ur10 = ur10_experiments(config)
    nan6 = [float("nan")] * 6
    fk, ctrl, ctrl2 = ur10.get("fk_rmse", nan6), ur10.get("ctrl_rmse", nan6), ur10.get("ctrl2_rmse", nan6)
    headline = {
        "mc_noiseless_triplets_correct": int(triplets_correct), "mc_noiseless_triplets_total": len(rows),
        "mc_noiseless_robots_all_correct": int(pair_correct),
        "mc_linear_alone_false_positives": matrices["revolute_linear"][1][0],
        "mc_noisy_robots_correct": int(sum(r["noisy_correct"] for r in finished)),
        "mc_noisy_robots_total": len(finished),
        "ur10_samples_to_correct": ur10["samples_to_correct"], "ur10_identify_s": ur10["identify_s"],
        "camera_fps": float("nan"), "camera_median_pos_err_m": float("nan"), "camera_median_rot_err_deg": float("nan"),
        **{f"fk_rmse_{k}": v for k, v in zip(("x", "y", "z", "gamma", "beta", "alpha"), fk)},
        **{f"ctrl_rmse_{k}": v for k, v in zip(("x", "y", "z"), ctrl[:3])},
        **{f"ctrl2_rmse_{k}": v for k, v in zip(("x", "y", "z"), ctrl2[:3])},
        "runs_failed": len(results) - len(finished), "workers": options.workers,
    }
    figures = plot_figures(matrices, ur10["curve"], options.out)
    metrics = {"confusion": matrices, "ur10_curve": [{k: v for k, v in c.items() if k != "linear_f_r"}
                                                    for c in ur10["curve"]],
               "ctrl_rmse": ctrl, "ctrl2_rmse": ctrl2, "fk_rmse": fk,
               "noisy_reasons": [r["noisy_reason"] for r in finished]}
    return BenchReport(headline, metrics, asdict(config), figures)


def _pair_correct(row: dict, config: KinematicsBenchConfig) -> bool:
    """The prismatic test and the revolute pair both give the triplet's true class."""
    prismatic = row["prismatic"] < config.xi_t and row["rotation_variance"] < config.xi_o ** 2
    revolute = row["linear"] < config.xi_t and row["nonlinear"] < config.xi_o
    return prismatic == (row["kind"] == "prismatic") and revolute == (row["kind"] == "revolute")
