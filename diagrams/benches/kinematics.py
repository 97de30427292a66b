"""``robogp bench kinematics``: structure identification and GP forward kinematics (thesis §2.6).

Monte Carlo (§2.6.1): random chains, n = 6, T = 50 samples of 10-sinusoid joint signals;
every (unordered marker pair, joint) triplet scored by the three tests, noiseless, and
the chain identified again through the ideal camera's noise model. UR10 (§2.6.2–2.6.4):
D_tr (2103 samples) and D_test (2121) through the same 25 random way-points in another
order, marker poses measured by the rendered camera (`--quick`: the DH model plus the
ideal camera's noise); the structure from growing prefixes of D_tr; the FK GP on 100
random samples of D_tr tested against the true poses on the D_test samples where the
camera sees the last marker (Table 2.1: the thesis' D_test is camera observations), and
on all of D_test (`fk_rmse_all_test`), and again trained on the same samples measured by
the ideal camera (DH model plus Gaussian noise); the controller (2.24) from all of D_tr
to 5 random seen poses of D_test, reached poses measured by the camera, then again with
those added to the data (Table 2.2). Camera: MarkerCamera
speed and pose errors on random rendered views.
"""

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from robogp.diagrams.benches.harness import BenchOptions, BenchReport, bench_config, quick_config
from robogp.diagrams.benches.montecarlo import Run, run_monte_carlo
from robogp.diagrams.kinematics_camera import UR10_WORKSPACE_CENTER, RenderedUR10, pose_errors
from robogp.models.kinematics import GPForwardKinematics, KinematicStructure, identify_structure, score_all_triplets
from robogp.models.kinematics.control import ControllerConfig, nearest_samples, solve_from_starts
from robogp.models.kinematics.poses import rotation_to_ypr, wrap_angle
from robogp.models.kinematics.waypoints import train_test_joint_signals
from robogp.models.robots import random_chain, ur10_camera_pose, ur10_marker_poses
from robogp.models.robots.ur10 import ur10_link_frames

UR10_TRUTH = ((0, 1, 2, 3, 4, 5, 6), ("revolute",) * 6, (0, 1, 2, 3, 4, 5))
CONTROLLER = ControllerConfig(step=0.05, max_iterations=1000)
RENDER_CHUNK = 100                 # D_tr frames a rendering run


@dataclass
class KinematicsBenchConfig:
    """Protocol: chains and samples; noise [m, rad] of the ideal camera; thresholds ξ_t [m],
    ξ_o [rad]; UR10 way-points (count, ± span [rad] about UR10_WORKSPACE_CENTER), D_tr and
    D_test sizes, prefixes of D_tr identified, FK training samples and the restarts of its
    marginal-likelihood training, controller targets and the recorded samples nearest
    each target that (2.24) also starts from (`solve_from_starts`; 0: the fixed start only);
    camera: "rendered" | "ideal" and the rendered image size [px]; camera_check_frames:
    random views for the MarkerCamera speed and error figures. YAML via `yaml_load_typed`."""

    chains: int = 64
    links: int = 6
    samples: int = 50
    position_noise: float = 0.002
    rotation_noise: float = 0.01
    xi_t: float = 0.02
    xi_o: float = 0.1
    waypoints: int = 25
    waypoint_span: float = 0.5
    train_samples: int = 2103
    ur10_samples: list[int] = field(default_factory=lambda: [100, 200, 400, 600, 800, 1000, 1300, 1600, 2103])
    fk_train: int = 100
    fk_restarts: int = 2
    fk_test: int = 2121
    targets: int = 5
    controller_starts: int = 4
    camera: str = "rendered"
    camera_width: int = 1280
    camera_height: int = 960
    camera_check_frames: int = 24
    seed: int = 0


QUICK = quick_config("kinematics", KinematicsBenchConfig)


def sinusoid_signals(num_joints: int, samples: int, seed: int,
                     amplitude: tuple[float, float] = (0.05, 0.3)) -> np.ndarray:
    """Each joint a sum of 10 sinusoids, amplitudes U[amplitude] [rad or m], frequencies U[0.05, 0.5] Hz, over 10 s."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 10.0, samples)[:, None, None]
    a = rng.uniform(*amplitude, (10, num_joints))
    f, phase = rng.uniform(0.05, 0.5, (10, num_joints)), rng.uniform(0, 2 * np.pi, (10, num_joints))
    return (a * np.sin(2 * np.pi * f * t + phase)).sum(axis=1)


def add_camera_noise(poses: np.ndarray, position_std: float, rotation_std: float,
                     rng: np.random.Generator) -> np.ndarray:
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
    """Every UR10 marker's pose in the camera frame (T, 7, 4, 4) [m] at q (T, 6) [rad] (DH model)."""
    return np.linalg.inv(ur10_camera_pose()) @ ur10_link_frames(q) @ ur10_marker_poses()


class UR10Camera:
    """What measures the UR10's marker poses: the rendered camera (`rendered`) or the DH model
    plus the ideal camera's noise. `measure(q)` → poses (T, 7, 4, 4) [m], NaN where unseen."""

    def __init__(self, config: KinematicsBenchConfig):
        self.config, self.rendered = config, config.camera == "rendered"
        self._rig = RenderedUR10(config.camera_width, config.camera_height) if self.rendered else None
        self._rng = np.random.default_rng([config.seed, 10])

    def measure(self, q: np.ndarray) -> np.ndarray:
        if not self.rendered:
            return add_camera_noise(ur10_poses(q), self.config.position_noise, self.config.rotation_noise, self._rng)
        return self._rig.marker_poses(q).poses


def camera_check(config: KinematicsBenchConfig) -> dict:
    """MarkerCamera speed and pose errors at 640×480, 1280×960 and the run's size on random views."""
    _, q, _ = train_test_joint_signals(UR10_WORKSPACE_CENTER, config.waypoint_span, config.waypoints,
                                       config.camera_check_frames, 2, seed=config.seed + 7)
    out = {}
    for width, height in sorted({(640, 480), (1280, 960), (config.camera_width, config.camera_height)}):
        frames = RenderedUR10(width, height).marker_poses(q)
        position, angle = pose_errors(frames.poses, frames.truth)
        out[f"{width}x{height}"] = {
            "detect_fps": len(q) / frames.detect_s, "render_fps": len(q) / frames.render_s,
            "median_position_error_m": float(np.median(position)), "median_rotation_error_deg": float(np.median(angle)),
            "seen_fraction": np.isfinite(frames.poses[..., 0, 0]).mean(0).tolist()}
    return out


def ur10_experiments(config: KinematicsBenchConfig, out: Path, resume: bool = False, workers: int = 1) -> dict:
    """§2.6.2–2.6.4 on D_tr / D_test through the same way-points, measured by `config.camera`."""
    q, q_test = ur10_train_signals(config)
    camera = UR10Camera(config)

    def measured(split: str, joints: np.ndarray) -> np.ndarray:
        """The split's marker poses: rendered in stored chunks, or through the ideal camera."""
        return render_set(config, split, out, resume, workers) if camera.rendered else camera.measure(joints)

    poses = measured("train", q)
    curve, samples_to_correct, identify_s, structure = [], -1, float("nan"), None
    for count in config.ur10_samples:
        start = time.perf_counter()
        s = identify_structure(poses[:count], q[:count], config.xi_t, config.xi_o, seed=config.seed)
        elapsed = time.perf_counter() - start
        ok = s.identified and (s.marker_sequence, s.joint_types, s.joint_signals) == UR10_TRUTH
        curve.append({"samples": count, "correct": bool(ok), "reason": s.reason, "identify_s": elapsed,
                      "f_r": residual_summary(s)})
        if ok and structure is None:
            samples_to_correct, identify_s, structure = count, elapsed, s
    result = {"curve": curve, "samples_to_correct": samples_to_correct, "identify_s": identify_s,
              "seen_fraction": np.isfinite(poses[..., 0, 0]).mean(0).tolist()}
    if structure is None:
        return result
    last = curve[-1]
    if last["samples"] == len(q):
        result["identify_s_all_samples"], result["all_samples_correct"] = last["identify_s"], last["correct"]
    return {**result, **fk_and_control(config, structure, q, poses, q_test, measured("test", q_test), camera)}


def ur10_train_signals(config: KinematicsBenchConfig) -> tuple[np.ndarray, np.ndarray]:
    """q of D_tr (train_samples, 6) and of D_test (fk_test, 6) [rad]."""
    _, q, q_test = train_test_joint_signals(UR10_WORKSPACE_CENTER, config.waypoint_span, config.waypoints,
                                            config.train_samples, config.fk_test, seed=config.seed + 100)
    return q, q_test


SPLITS = ("train", "test")         # D_tr, D_test


def render_chunk(config: dict, start: int, stop: int, path: str, split: str = "train") -> dict:
    """Renders frames start:stop of D_tr (or D_test), saves their marker poses
    (stop − start, 7, 4, 4) at `path`."""
    torch.set_num_threads(1)
    config = KinematicsBenchConfig(**config)
    q = ur10_train_signals(config)[SPLITS.index(split)]
    frames = RenderedUR10(config.camera_width, config.camera_height).marker_poses(q[start:stop])
    np.save(path, frames.poses)
    return {"frames": stop - start, "render_s": frames.render_s, "detect_s": frames.detect_s}


def render_set(config: KinematicsBenchConfig, split: str, out: Path, resume: bool, workers: int) -> np.ndarray:
    """D_tr's (split "train") or D_test's marker poses through the rendered camera, in
    chunks of RENDER_CHUNK frames run (and stored, for --resume) as Monte Carlo runs; a
    chunk whose record is stored without its frames (they are not committed) is rendered
    again."""
    size = f"{config.camera_width}x{config.camera_height}"
    store = out / (f"ur10_render_{size}" if split == "train" else f"ur10_render_{split}_{size}")
    count = config.train_samples if split == "train" else config.fk_test
    bounds = list(range(0, count, RENDER_CHUNK)) + [count]
    runs = [Run(f"frames_{a:05d}", dict(config=asdict(config), start=a, stop=b, split=split,
                                        path=str(store / f"frames_{a:05d}.npy")))
            for a, b in zip(bounds[:-1], bounds[1:])]
    for run in runs:
        if not Path(run.args["path"]).is_file():
            (store / f"{run.key}.json").unlink(missing_ok=True)
    results = run_monte_carlo(runs, render_chunk, store, resume=resume, quiet=True, label="frames", workers=workers)
    failed = [key for key, r in results.items() if r["failed"]]
    if failed:
        raise RuntimeError(f"rendering D_{split} failed in chunks {failed}: {results[failed[0]].get('error')}")
    return np.concatenate([np.load(run.args["path"]) for run in runs])


def residual_summary(s: KinematicStructure) -> dict:
    """f_r (2.18) [m] of the tested triplets, connected (class 1) and not (class 2); on the
    UR10 marker m sits on link m and joint k joins links k and k + 1."""
    classes = {"class1": [], "class2": []}
    for r in s.residuals:
        connected = abs(r.marker_1 - r.marker_2) == 1 and r.joint == min(r.marker_1, r.marker_2)
        classes["class1" if connected else "class2"].append(r.revolute_linear)
    return classes


def fk_and_control(config: KinematicsBenchConfig, structure: KinematicStructure, q: np.ndarray, poses: np.ndarray,
                   q_test: np.ndarray, test_poses: np.ndarray, camera: UR10Camera) -> dict:
    """FK GP on fk_train random samples of D_tr tested on D_test (Table 2.1), then the
    controller to `targets` random poses from all of D_tr, and again with the reached
    poses added (Table 2.2). As in the thesis, where D_test and the targets are camera
    observations, the test set and the targets are the D_test samples in which the camera
    sees the last marker (`test_poses` finite); the RMSE over all of D_test is reported
    beside. Errors against the true poses."""
    last = structure.marker_sequence[-1]
    seen = np.flatnonzero(np.isfinite(poses[:, last, 0, 0]))
    test_seen = np.flatnonzero(np.isfinite(test_poses[:, last, 0, 0]))
    rng = np.random.default_rng([config.seed, 20])
    train = rng.choice(seen, config.fk_train, replace=False)
    start = time.perf_counter()
    fk = GPForwardKinematics(structure, restarts=config.fk_restarts, seed=config.seed).fit(q[train], poses[train, last])
    fk_train_s = time.perf_counter() - start
    truth = ur10_poses(q_test)[:, last]
    fk_errors = pose_differences(fk.predict(q_test), truth)
    ideal = add_camera_noise(ur10_poses(q[train])[:, last:last + 1], config.position_noise, config.rotation_noise,
                             np.random.default_rng([config.seed, 30]))[:, 0]
    fk_ideal = GPForwardKinematics(structure, restarts=config.fk_restarts, seed=config.seed).fit(q[train], ideal)
    ideal_errors = pose_differences(fk_ideal.predict(q_test), truth)
    train_errors = np.linalg.norm(poses[train, last, :3, 3] - ur10_poses(q[train])[:, last, :3, 3], axis=1)
    fk_all = fk.condition_on(q[seen], poses[seen, last])
    q_targets = q_test[rng.choice(test_seen, config.targets, replace=False)]
    samples = (q[seen], poses[seen, last])
    first = control_errors(fk_all, q_targets, q[0], camera, last, samples, config.controller_starts)
    reached = np.stack([row["q"] for row in first["runs"]])
    measured = camera.measure(reached)[:, last]
    added = np.isfinite(measured[:, 0, 0])
    samples = (np.vstack([samples[0], reached[added]]), np.concatenate([samples[1], measured[added]]))
    fk_more = fk_all.condition_on(*samples)
    second = control_errors(fk_more, q_targets, q[0], camera, last, samples, config.controller_starts)
    return {"fk_rmse": _rmse(fk_errors[test_seen]), "fk_rmse_all_test": _rmse(fk_errors),
            "test_seen_samples": int(test_seen.size), "fk_train_s": fk_train_s,
            "fk_ideal_camera_rmse": _rmse(ideal_errors[test_seen]),
            "fk_ideal_camera_rmse_all_test": _rmse(ideal_errors),
            "fk_train_position_error_quantiles_m": dict(zip(("50", "90", "99", "100"), np.quantile(
                train_errors, [0.5, 0.9, 0.99, 1.0]).tolist())), "ctrl_rmse": first["rmse"],
            "ctrl_true_rmse": first["true_rmse"], "ctrl2_rmse": second["rmse"],
            "ctrl2_true_rmse": second["true_rmse"], "reached_poses_added": int(added.sum()),
            "ctrl_runs": [_summary(r) for r in first["runs"]], "ctrl2_runs": [_summary(r) for r in second["runs"]]}


def pose_differences(X_hat: np.ndarray, X: np.ndarray) -> np.ndarray:
    """[x, y, z, γ, β, α] of X_hat minus X (N, 6) [m, rad], angles wrapped; poses (N, 4, 4)."""
    return np.concatenate([X_hat[:, :3, 3] - X[:, :3, 3],
                           wrap_angle(rotation_to_ypr(X_hat[:, :3, :3]) - rotation_to_ypr(X[:, :3, :3]))], 1)


def control_errors(fk: GPForwardKinematics, q_targets: np.ndarray, q_start: np.ndarray, camera: UR10Camera, last: int,
                   samples: tuple[np.ndarray, np.ndarray], starts: int) -> dict:
    """(2.24) to the pose of marker `last` at each target q, from q_start and from the q of
    the `starts` recorded samples (q (N, 6), poses (N, 4, 4)) nearest the target; errors of
    the pose the camera measures there (the true pose where the camera misses the tag) and
    true ones."""
    X_targets = ur10_poses(q_targets)[:, last]
    runs = []
    for X in X_targets:
        candidates = np.vstack([q_start, nearest_samples(*samples, X, starts)])
        q, e_p, iterations, start = solve_from_starts(fk, candidates, X, CONTROLLER)
        runs.append({"q": q, "e_p": e_p, "iterations": iterations, "start": start})
    reached = np.stack([r["q"] for r in runs])
    true = ur10_poses(reached)[:, last]
    measured = camera.measure(reached)[:, last]
    unseen = ~np.isfinite(measured[:, 0, 0])
    measured[unseen] = true[unseen]
    errors, true_errors = pose_differences(measured, X_targets), pose_differences(true, X_targets)
    for r, e, unseen_t in zip(runs, errors, unseen):
        r["error"], r["measured"] = e, not unseen_t
    return {"runs": runs, "rmse": _rmse(errors), "true_rmse": _rmse(true_errors)}


def _rmse(errors: np.ndarray) -> list[float]:
    """Per-component RMSE of pose differences (N, 6)."""
    return np.sqrt(np.mean(errors ** 2, axis=0)).tolist()


def _summary(run: dict) -> dict:
    return {"e_p": run["e_p"], "iterations": run["iterations"], "start": run["start"],
            "error": run["error"].tolist(), "measured_by_camera": run["measured"]}


def confusion(rows: list[dict], config: KinematicsBenchConfig) -> dict:
    """Confusion counts [[TP, FN], [FP, TN]] of the prismatic test, the linear test alone and the pair."""
    tests = {
        "prismatic": ("prismatic",
                      lambda r: r["prismatic"] < config.xi_t and r["rotation_variance"] < config.xi_o ** 2),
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


def plot_figures(matrices: dict, curve: list, out: Path) -> list[str]:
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
    fig, (ax, bottom) = plt.subplots(2, 1, figsize=(5.5, 5), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    counts = [c["samples"] for c in curve]
    for name, colour in (("class1", "green"), ("class2", "red")):
        values = [np.array(c["f_r"][name]) for c in curve]
        mean = [v.mean() if v.size else np.nan for v in values]
        ax.semilogy(counts, mean, "o-", color=colour, label=f"mean f_r (2.18), {name.replace('class', 'class ')}")
        ax.fill_between(counts, [v.min() if v.size else np.nan for v in values],
                        [v.max() if v.size else np.nan for v in values], color=colour, alpha=0.2)
    ax.set(ylabel="f_r [m]", title="UR10: f_r of the tested triplets against samples (Fig. 2.6)")
    ax.legend(fontsize=8)
    bottom.step(counts, [0 if c["correct"] else 1 for c in curve], where="post")
    bottom.set(xlabel="samples of D_tr", ylabel="wrong", yticks=[0, 1])
    fig.tight_layout()
    curve_path = out / "kinematics_fr_vs_samples.png"
    fig.savefig(curve_path, dpi=120)
    plt.close(fig)
    return [str(confusion_path), str(curve_path)]


def run(options: BenchOptions) -> BenchReport:
    config = bench_config("kinematics", KinematicsBenchConfig, options)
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
    camera = camera_check(config)
    ur10 = ur10_experiments(config, options.out / "kinematics_runs", options.resume, options.workers)
    nan6 = [float("nan")] * 6
    fk, ctrl, ctrl2 = ur10.get("fk_rmse", nan6), ur10.get("ctrl_rmse", nan6), ur10.get("ctrl2_rmse", nan6)
    low, used = camera["640x480"], camera[f"{config.camera_width}x{config.camera_height}"]
    headline = {
        "mc_noiseless_triplets_correct": int(triplets_correct), "mc_noiseless_triplets_total": len(rows),
        "mc_noiseless_robots_all_correct": int(pair_correct),
        "mc_linear_alone_false_positives": matrices["revolute_linear"][1][0],
        "mc_noisy_robots_correct": int(sum(r["noisy_correct"] for r in finished)),
        "mc_noisy_robots_total": len(finished),
        "ur10_camera": config.camera,
        "ur10_samples_to_correct": ur10["samples_to_correct"], "ur10_identify_s": ur10["identify_s"],
        "ur10_identify_s_2103": ur10.get("identify_s_all_samples", float("nan")),
        "camera_fps": low["detect_fps"], "camera_render_fps": low["render_fps"],
        "camera_resolution": f"{config.camera_width}x{config.camera_height}",
        "camera_median_pos_err_m": used["median_position_error_m"],
        "camera_median_rot_err_deg": used["median_rotation_error_deg"],
        **{f"camera_median_{kind}_{size.split('x')[0]}": camera[size][f"median_{name}"] for size in camera
           for kind, name in (("pos_err_m", "position_error_m"), ("rot_err_deg", "rotation_error_deg"))},
        **{f"fk_rmse_{k}": v for k, v in zip(POSE_KEYS, fk)},
        **{f"fk_ideal_camera_rmse_{k}": v for k, v in zip(POSE_KEYS, ur10.get("fk_ideal_camera_rmse", nan6))},
        **{f"fk_rmse_all_test_{k}": v for k, v in zip(POSE_KEYS, ur10.get("fk_rmse_all_test", nan6))},
        "fk_test_seen_samples": ur10.get("test_seen_samples", 0),
        **{f"ctrl_rmse_{k}": v for k, v in zip(POSE_KEYS, ctrl)},
        **{f"ctrl2_rmse_{k}": v for k, v in zip(POSE_KEYS, ctrl2)},
        "runs_failed": len(results) - len(finished), "workers": options.workers,
    }
    figures = plot_figures(matrices, ur10["curve"], options.out)
    metrics = {"confusion": matrices, "camera": camera,
               "ur10": {k: v for k, v in ur10.items() if k != "curve"},
               "ur10_curve": [{k: v for k, v in c.items() if k != "f_r"} for c in ur10["curve"]],
               "thesis": THESIS, "noisy_reasons": [r["noisy_reason"] for r in finished]}
    return BenchReport(headline, metrics, config, figures)


POSE_KEYS = ("x", "y", "z", "gamma", "beta", "alpha")
THESIS = {"fk_rmse": [0.0052, 0.0051, 0.0069, 0.0169, 0.0265, 0.0358],          # Table 2.1 [m, rad]
          "ctrl_rmse": [0.0065, 0.0111, 0.0228, 0.1853, 0.0853, 0.1167],        # Table 2.2, D_tr
          "ctrl2_rmse": [0.0017, 0.0016, 0.0020, 0.0988, 0.0269, 0.0419],       # Table 2.2, reached added
          "ur10_samples_to_correct": 1300}


def _pair_correct(row: dict, config: KinematicsBenchConfig) -> bool:
    """The prismatic test and the revolute pair both give the triplet's true class."""
    prismatic = row["prismatic"] < config.xi_t and row["rotation_variance"] < config.xi_o ** 2
    revolute = row["linear"] < config.xi_t and row["nonlinear"] < config.xi_o
    return prismatic == (row["kind"] == "prismatic") and revolute == (row["kind"] == "revolute")
