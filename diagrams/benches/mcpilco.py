"""``robogp bench mcpilco``: MC-PILCO's cart-pole swing-up (thesis §5.5, Tables 5.1–5.3,
Fig. 5.2, 5.3, 5.5).

One Monte Carlo run is one seed: random exploration, then `trials` policy trials of 3 s on
the Drake cart-pole (measurement noise on), with a checkpoint after each trial. Experience
is counted as the seconds of data the policy was trained on: trial k's policy is the
"3k s" one (exploration included, its own trial excluded). Success: upright within 10°
for the last 1 s. Model study (Fig. 5.5): RBF+MPK and RBF alone fitted on the same 3 s
of exploration, particles rolled out under the seed's final policy, against that
policy's real trial; RMSE of the wrapped pole angle over the particles, per time step.
The headline's optimisation step, and the longest trial optimisation once more, are
timed after the sweep on an idle machine (the seeds' own timings, taken while `workers`
runs share the cores, are kept too).
"""

import math
import shutil
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from robogp.diagrams.benches.harness import BenchOptions, BenchReport, bench_config, quick_config
from robogp.diagrams.benches.mcpilco_figures import plot_experience, plot_model_study, plot_particles
from robogp.diagrams.benches.montecarlo import Run, run_monte_carlo
from robogp.diagrams.benches.pilco_peer import PilcoPeerConfig, peers_available, pilco_seed_run
from robogp.diagrams.mcpilco_cartpole import CartPoleTrialConfig, cartpole_learner, cartpole_metrics, system_for
from robogp.models.arrays import torch_threads
from robogp.models.mcpilco import (
    MCPilcoConfig,
    MCPilcoResult,
    RBFPolicy,
    SpeedIntegrationModel,
    checkpoint_path,
    initial_particles,
    latest_checkpoint,
    learn_policy,
    load_checkpoint,
    rollout,
    run_mcpilco,
    time_optimisation_step,
)

EXPERIENCE_COUNTING = ("experience = seconds of real data the policy was trained on: the policy of "
                       "trial k (k = 1..4) learned from the 3 s exploration and trials 1..k-1, so its "
                       "own trial is the '3k s' one; success, time up and cart distance are of that "
                       "trial's true states")
PILCO_MISSING = ("TorchRL PILCO baseline not run (pilco_* keys are NaN): install the optional extra "
                 "with pip install 'robogp[peers]' and run the bench again (--resume keeps MC-PILCO's runs)")


@dataclass
class MCPilcoBenchConfig:
    """The protocol: `seeds` runs of `learner` (the cart-pole task's, ``models/mcpilco/tasks/
    cartpole.yaml``) on the cart-pole `system` (its seed and
    initial state are set per trial from the learner's); timing_repeats: optimisation
    steps timed at M = timing_particles, H = timing_horizon on one thread; peer: TorchRL
    PILCO's learner, run on the same seeds, trials and system when robogp[peers] is in."""

    seeds: int = 30
    learner: MCPilcoConfig = field(default_factory=cartpole_learner)
    system: CartPoleTrialConfig = field(default_factory=CartPoleTrialConfig)
    timing_repeats: int = 20
    timing_particles: int = 100
    timing_horizon: int = 30
    peer: PilcoPeerConfig = field(default_factory=PilcoPeerConfig)


QUICK = quick_config("mcpilco", MCPilcoBenchConfig)


def seed_run(seed: int, config: dict, checkpoints: str, resume: bool, keep_particles: bool) -> dict:
    """One seed of the protocol; resumes from its checkpoints when asked and they exist.
    The runner gives it one torch thread; seeds run in parallel with --workers."""
    cfg = _bench_config(config)
    learner = replace(cfg.learner, seed=seed)
    folder = Path(checkpoints)
    resuming = resume and folder.is_dir() and any(folder.glob("trial_[0-9][0-9].pt"))
    if not resuming:
        shutil.rmtree(folder, ignore_errors=True)
    result = run_mcpilco(learner, system_for(learner, cfg.system), folder, resume=resuming)
    trials = []
    for k, trial in enumerate(result.trials[1:], start=1):
        metrics = cartpole_metrics(trial.true_states, learner.period)
        log = result.logs[k - 1]
        trials.append({"experience_s": k * learner.trial_duration, **asdict(metrics),
                       "opt_s": log.total_seconds, "opt_cpu_s": log.total_cpu_seconds,
                       "steps": len(log.costs),
                       "step_s_median": float(np.median(log.step_seconds)) if log.step_seconds else math.nan,
                       "cost_first": log.costs[0] if log.costs else math.nan,
                       "cost_last": float(np.mean(log.costs[-10:])) if log.costs else math.nan,
                       "resets": log.resets, "restarts": log.restarts, "kept_step": log.kept_step})
    timing_setup = replace(learner.rollout_setup(cfg.timing_particles), horizon=cfg.timing_horizon)
    step_times, step_cpu_times = time_optimisation_step(result.model, result.policy, timing_setup,
                                                        cfg.timing_repeats, seed)
    study = model_study(result, learner, keep_particles)
    out = {"seed": seed, "trials": trials, "opt_step_s_median": float(np.median(step_times)),
           "opt_step_cpu_s_median": float(np.median(step_cpu_times)),
           "model_study": study}
    if keep_particles:
        out["final_prediction"] = _predicted_particles(result.model, result.policy, learner,
                                                       result.trials[-1].true_states)
    return out


def model_study(result: MCPilcoResult, learner: MCPilcoConfig, keep_particles: bool) -> dict:
    """RBF+MPK vs RBF alone from the exploration trial, under the final policy (Fig. 5.5)."""
    exploration, final = result.trials[0], result.trials[-1]
    study = {}
    for kind in ("rbf+mpk", "rbf"):
        model = SpeedIntegrationModel(learner.space, kind, learner.mpk_degree, learner.period, learner.device,
                                      learner.gp_min_noise_std)
        model.fit([exploration.states], [exploration.forces], seed=learner.seed,
                  max_iter=learner.gp_max_iter)
        prediction = _predicted_particles(model, result.policy, learner, final.true_states)
        rmse = prediction.pop("rmse")
        study[kind] = {"rmse": rmse, "rmse_mean": float(np.mean(rmse))}
        if keep_particles:
            study[kind].update(prediction)
    return study


def _predicted_particles(model: SpeedIntegrationModel, policy: RBFPolicy, learner: MCPilcoConfig,
                         real: np.ndarray) -> dict:
    """Particles of the model under `policy` and their angle RMSE [rad] against `real`."""
    generator = torch.Generator().manual_seed(learner.seed)
    with torch.no_grad():
        start = initial_particles(real[0], learner.initial_std, learner.particles, generator)
        states, _ = rollout(model, policy, start, learner.horizon, generator)
    states = states.cpu().numpy()
    error = np.angle(np.exp(1j * (states[:, :, 1] - real[:, None, 1])))
    rmse = np.sqrt(np.nanmean(error ** 2, axis=1))
    return {"rmse": rmse.tolist(), "q1": states[:, :, 0].tolist(), "q2": states[:, :, 1].tolist(),
            "real_q1": real[:, 0].tolist(), "real_q2": real[:, 1].tolist()}


def _bench_config(config: dict) -> MCPilcoBenchConfig:
    return MCPilcoBenchConfig(seeds=config["seeds"], learner=MCPilcoConfig(**config["learner"]),
                              system=CartPoleTrialConfig(**config["system"]),
                              timing_repeats=config["timing_repeats"],
                              timing_particles=config["timing_particles"],
                              timing_horizon=config["timing_horizon"],
                              peer=PilcoPeerConfig(**config["peer"]))


def run(options: BenchOptions) -> BenchReport:
    cfg = bench_config("mcpilco", MCPilcoBenchConfig, options)
    name = "mcpilco_quick" if options.quick else "mcpilco"
    out = Path(options.out)
    config = asdict(cfg)
    runs = [Run(f"seed{k:03d}", {"seed": k, "config": config,
                                 "checkpoints": str(out / f"{name}_checkpoints" / f"seed{k:03d}"),
                                 "resume": options.resume, "keep_particles": k == 0})
            for k in range(options.seeds or cfg.seeds)]
    results = run_monte_carlo(runs, seed_run, out / f"{name}_runs", resume=options.resume,
                              quiet=options.quiet, label="mcpilco", workers=options.workers,
                              ray=options.ray)
    metrics = summarise(results, cfg)
    metrics["idle_timing"] = idle_step_timing(cfg, Path(runs[0].args["checkpoints"]))
    metrics["idle_longest_trial"] = idle_longest_trial(
        results, {run.key: Path(run.args["checkpoints"]) for run in runs})
    metrics["pilco"] = pilco_peer_metrics(cfg, config, out / f"{name}_pilco_runs", options)
    first = results[runs[0].key]
    figures = [plot_experience(metrics, out / "mcpilco_experience.png")]
    if not first["failed"]:
        figures += [plot_particles(first["final_prediction"], cfg.learner.period,
                                   out / "mcpilco_particles.png"),
                    plot_model_study(first["model_study"], cfg.learner.period,
                                     out / "mcpilco_model_study.png")]
    return BenchReport(headline=headline(metrics, options), metrics=metrics, config=cfg,
                       figures=[str(path) for path in figures])


def idle_step_timing(cfg: MCPilcoBenchConfig, checkpoints: Path) -> dict:
    """One-thread optimisation-step times [s] (M = timing_particles, H = timing_horizon) on
    the final model and policy of the first seed, measured after the sweep, when no other
    run shares the machine; {} when that seed left no model."""
    try:
        result = load_checkpoint(latest_checkpoint(checkpoints))
    except FileNotFoundError:
        return {}
    if result.model is None:
        return {}
    setup = replace(result.config.rollout_setup(cfg.timing_particles), horizon=cfg.timing_horizon)
    wall, cpu = time_optimisation_step(result.model, result.policy, setup, cfg.timing_repeats,
                                       result.config.seed)
    return {"seed": result.config.seed, "training_points": int(result.model.gp_.X_.shape[0]),
            "step_s_median": float(np.median(wall)), "step_cpu_s_median": float(np.median(cpu))}


def idle_longest_trial(results: dict, checkpoints: dict[str, Path]) -> dict:
    """The sweep's longest trial optimisation (by CPU time) run again from its seed's
    checkpoint of the trial before, on one thread after the sweep, when no other run
    shares the machine: its wall and CPU times [s], and whether it took the same number of
    steps as in the sweep (it is deterministic); {} when that checkpoint is gone."""
    candidates = [(t.get("opt_cpu_s", 0.0), key, k) for key, r in results.items() if not r["failed"]
                  for k, t in enumerate(r["trials"], start=1)]
    if not candidates:
        return {}
    sweep_cpu, key, trial = max(candidates)
    path = checkpoint_path(checkpoints[key], trial - 1)
    if not path.is_file():
        return {}
    before = load_checkpoint(path)
    with torch_threads(1):
        start, cpu_start = time.perf_counter(), time.thread_time()
        _, log = learn_policy(before.config, before.trials, before.policy)
        wall, cpu = time.perf_counter() - start, time.thread_time() - cpu_start
    return {"run": key, "trial": trial, "sweep_cpu_s": sweep_cpu, "wall_s": wall, "cpu_s": cpu,
            "same_steps": len(log.costs) == results[key]["trials"][trial - 1]["steps"]}


def pilco_peer_metrics(cfg: MCPilcoBenchConfig, config: dict, store: Path, options: BenchOptions) -> dict:
    """TorchRL PILCO on the seeds of the protocol, summarised as MC-PILCO's experience
    table; a note instead when the optional extra is not installed. Without
    `options.peer_runs` only the seeds already stored are summarised."""
    if not peers_available():
        return {"note": PILCO_MISSING, "experience": {}, "seeds_ok": 0, "failed": []}
    runs = [Run(f"seed{k:03d}", {"seed": k, "config": config}) for k in range(options.seeds or cfg.seeds)]
    if not options.peer_runs:
        runs = [run for run in runs if options.resume and (store / f"{run.key}.json").is_file()]
    results = run_monte_carlo(runs, pilco_seed_run, store, resume=options.resume, quiet=options.quiet,
                              label="pilco", workers=options.workers, ray=options.ray)
    ok = [r for r in results.values() if not r["failed"]]
    return {"note": "TorchRL " + _torchrl_version() + " PILCO; " + EXPERIENCE_COUNTING,
            "experience": experience_table(ok), "seeds_ok": len(ok),
            "failed": [{"key": k, "error": r["error"]} for k, r in results.items() if r["failed"]],
            "trial_opt_s": [[t["opt_s"] for t in r["trials"]] for r in ok]}


def _torchrl_version() -> str:
    import torchrl

    return torchrl.__version__


def experience_table(results: list[dict]) -> dict:
    """Per experience time [s]: success rate [%], time up [s] and cart distance [m] over
    the seeds' results (mean and std, as Tables 5.1–5.3)."""
    by_time: dict[str, dict] = {}
    for result in results:
        for trial in result["trials"]:
            group = by_time.setdefault(f"{trial['experience_s']:g}", {"success": [], "time_up": [],
                                                                       "cart_distance": []})
            for key in group:
                group[key].append(float(trial[key]))
    return {t: {"success_percent": 100.0 * float(np.mean(g["success"])),
                **{f"{k}_mean": float(np.mean(g[k])) for k in ("time_up", "cart_distance")},
                **{f"{k}_std": float(np.std(g[k])) for k in ("time_up", "cart_distance")},
                "seeds": len(g["success"])} for t, g in by_time.items()}


def summarise(results: dict, cfg: MCPilcoBenchConfig) -> dict:
    """Per experience time: success rate [%], time up [s] and cart distance [m] over seeds
    (mean and std, as Tables 5.1–5.3); optimisation times; model-study RMSEs."""
    ok = [r for r in results.values() if not r["failed"]]
    experience = experience_table(ok)
    rmse = {kind: [r["model_study"][kind]["rmse"] for r in ok] for kind in ("rbf+mpk", "rbf")}
    return {
        "experience_counting": EXPERIENCE_COUNTING,
        "experience": experience,
        "seeds_protocol": cfg.seeds,
        "seeds_ok": len(ok),
        "failed": [{"key": k, "error": r["error"]} for k, r in results.items() if r["failed"]],
        "opt_step_s_median_per_seed": [r["opt_step_s_median"] for r in ok],
        "opt_step_cpu_s_median_per_seed": [r["opt_step_cpu_s_median"] for r in ok
                                           if "opt_step_cpu_s_median" in r],
        "trial_opt_s": [[t["opt_s"] for t in r["trials"]] for r in ok],
        "trial_opt_cpu_s": [[t["opt_cpu_s"] for t in r["trials"] if t.get("opt_cpu_s")] for r in ok],  # 0: not measured
        "cost_first_last": [[(t["cost_first"], t["cost_last"]) for t in r["trials"]] for r in ok],
        "model_rmse_per_step": {k: np.mean(v, axis=0).tolist() if v else [] for k, v in rmse.items()},
        "model_rmse_mean": {k: float(np.mean([np.mean(x) for x in v])) if v else math.nan
                            for k, v in rmse.items()},
    }


def headline(metrics: dict, options: BenchOptions) -> dict:
    head = {"seeds": metrics["seeds_ok"]}
    for seconds in (3, 6, 9, 12):
        group = metrics["experience"].get(f"{seconds:g}", {})
        head[f"success_{seconds}s"] = group.get("success_percent", math.nan) / 100.0   # a fraction
        head[f"time_up_{seconds}s"] = group.get("time_up_mean", math.nan)
        head[f"cart_distance_{seconds}s"] = group.get("cart_distance_mean", math.nan)
    pilco = metrics.get("pilco", {"experience": {}, "seeds_ok": 0})
    head["torchrl_pilco_seeds"] = pilco["seeds_ok"]
    for seconds in (3, 6, 9, 12):
        group = pilco["experience"].get(f"{seconds:g}", {})
        head[f"torchrl_pilco_success_{seconds}s"] = group.get("success_percent", math.nan) / 100.0
        head[f"torchrl_pilco_time_up_{seconds}s"] = group.get("time_up_mean", math.nan)
        head[f"torchrl_pilco_cart_distance_{seconds}s"] = group.get("cart_distance_mean", math.nan)
    steps = metrics["opt_step_s_median_per_seed"]
    head["opt_step_s_median_in_sweep"] = float(np.median(steps)) if steps else math.nan
    head["opt_step_s_median"] = metrics.get("idle_timing", {}).get("step_s_median",
                                                                    head["opt_step_s_median_in_sweep"])
    cpu_steps = metrics["opt_step_cpu_s_median_per_seed"]
    head["opt_step_cpu_s_median"] = float(np.median(cpu_steps)) if cpu_steps else math.nan
    trial_times = [t for seed in metrics["trial_opt_s"] for t in seed]
    head["trial_opt_s_max"] = max(trial_times) if trial_times else math.nan
    trial_cpu = [t for seed in metrics["trial_opt_cpu_s"] for t in seed]
    head["trial_opt_cpu_s_max"] = max(trial_cpu) if trial_cpu else math.nan
    head["trial_opt_idle_s"] = metrics.get("idle_longest_trial", {}).get("wall_s", math.nan)
    pairs = [pair for seed in metrics["cost_first_last"] for pair in seed]
    head["cost_fell_fraction"] = float(np.mean([last < first for first, last in pairs])) if pairs else math.nan
    head["model_rmse_rbf_mpk"] = metrics["model_rmse_mean"]["rbf+mpk"]
    head["model_rmse_rbf"] = metrics["model_rmse_mean"]["rbf"]
    head["workers"] = options.workers
    head["runs_failed"] = len(metrics["failed"])
    return head
