"""``robogp bench mcpilco-peers --peers DIR``: the original PILCO beside robogp's MC-PILCO on
robogp's cart-pole protocol (thesis Table 5.1: MC-PILCO 3.8/38.5/69.2/88.5 %, PILCO
0.0/20.0/63.3/76.7 % success after 3/6/9/12 s).

Protocol (robogp's counting, for every learner): one trial of random forces, then 4 policy
trials of 3 s on robogp's Drake cart-pole (PILCO's parameters, g = 9.82, force limit 10 N,
period 0.1 s, the task's error-controlled integrator); x0 ~ N(0, 0.1² I) and measurement
noise σ = 0.01 on every state, drawn from each learner's own random stream (the same
distributions, different streams). Success: the pole within 10° of upright for the last
1 s, judged on the true states. The success rate after 3k s is that of policy trial k over
the seeds, with its 95 % Wilson interval.

- **PILCO**: chaihahaha/pilco_python, a line-by-line NumPy port of the MATLAB PILCO, read
  from ``DIR/pilco_python`` and driven by `robogp.diagrams.benches.peers.pilco_trials`:
  its ``settings_cp`` (RBF controller of 10 centres through gSat, saturating cost of the
  tip distance, width 0.25, the angle through gTrig), its GP training (``train``, full GP)
  and its policy search (``minimize``, 150 line searches) over a 3 s horizon; only the
  simulator is robogp's plant. ``define_settings`` reseeds numpy with 2 (so every seed
  starts from the same policy, as in MATLAB); the seed is applied after it.
- **robogp**: the committed 30-seed run of ``robogp bench mcpilco`` (``benchmarks/mcpilco.json``,
  or the file the config names), not re-run here.
- **Plants**: before any run, each peer's own plant is compared with robogp's on one force
  sequence (`robogp.diagrams.benches.peers.plant_check`); the adapters' run-time fixes to the
  peers' code are listed in that module's docstring.

- **The authors' MC-PILCO**: merlresearch/MC-PILCO, read from ``DIR/MC-PILCO`` and driven
  by `robogp.diagrams.benches.peers.authors_trials`: ``test_mcpilco_cartpole.py``'s GP model
  (RBF + MPK on the speeds, SoD), policy (200 Gaussian bases of the angle's cos and sin,
  squashed, dropout), cost and Adam schedule (2000 steps in the first policy trial, 4000 in
  the others, its early stop), 400 particles; on robogp's protocol: period 0.1 s (its
  default is 0.05), 4 policy trials (its default 5), robogp's x0 distribution (its default
  std is 0.01) and plant (g = 9.82; its ODE has 9.81). Its torch and numpy are seeded with
  the seed as its script seeds them.
- With 5 seeds a success rate's 95 % interval spans about ±40 points: the authors' run can
  show whether their code reaches robogp's figures' range on this protocol, not rank the two.
"""

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from robogp.diagrams.benches.harness import BenchOptions, BenchReport, bench_config
from robogp.diagrams.benches.montecarlo import Run, run_monte_carlo
from robogp.diagrams.benches.peers import (
    AuthorsSettings,
    PeerFolder,
    PeerTrial,
    authors_trials,
    pilco_trials,
    plant_check,
)
from robogp.diagrams.mcpilco_cartpole import cartpole_metrics, cartpole_task

EXPERIENCE_S = (3, 6, 9, 12)
THESIS = {"mcpilco": (0.038, 0.385, 0.692, 0.885), "pilco": (0.0, 0.200, 0.633, 0.767)}
PEERS_VARIABLE = "ROBOGP_PEERS"


@dataclass
class MCPilcoPeersConfig:
    """pilco_seeds: PILCO runs (seeds 0…N−1); policy_trials: after the random one; horizon:
    PILCO's optimisation horizon and every trial's length [periods of 0.1 s]; authors_seeds:
    runs of the authors' MC-PILCO (seeds 0…N−1) with its particles and Adam steps (first
    policy trial, the others); robogp_json: the committed robogp run whose figures stand
    beside the peers'."""

    pilco_seeds: int = 30
    authors_seeds: int = 5
    policy_trials: int = 4
    horizon: int = 30
    authors_particles: int = 400
    authors_first_steps: int = 2000
    authors_later_steps: int = 4000
    robogp_json: str = "benchmarks/mcpilco.json"


def pilco_seed_run(seed: int, peers: str, policy_trials: int, horizon: int) -> dict:
    """One PILCO seed: per trial (0 the random one) success, time up [s], mean |x| [m], and
    the learning's wall and CPU time [s]."""
    trials = pilco_trials(PeerFolder(peers), seed, policy_trials, horizon)
    return {"seed": seed, "trials": [_trial_figures(trial, cartpole_task().period) for trial in trials]}


def authors_seed_run(seed: int, peers: str, policy_trials: int, horizon: int, particles: int, first_steps: int,
                     later_steps: int, log_dir: str) -> dict:
    """One seed of the authors' MC-PILCO, as `pilco_seed_run`; its own logs in `log_dir`."""
    period = cartpole_task().period
    settings = AuthorsSettings(period=period, policy_trials=policy_trials, trial_s=horizon * period,
                               particles=particles, first_steps=first_steps, later_steps=later_steps)
    trials = authors_trials(PeerFolder(peers), seed, settings, Path(log_dir))
    return {"seed": seed, "trials": [_trial_figures(trial, period) for trial in trials]}


def _trial_figures(trial: PeerTrial, period: float) -> dict:
    """A trial's success, time up [s], mean |x| [m], learning wall and CPU time [s] and final state."""
    return {**asdict(cartpole_metrics(trial.states, period)), "learn_wall_s": trial.learn_wall_s,
            "learn_cpu_s": trial.learn_cpu_s, "final_state": trial.states[-1].tolist()}


def wilson_interval(successes: int, total: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate (0, 1 where there are no runs)."""
    if total == 0:
        return 0.0, 1.0
    rate = successes / total
    centre = (rate + z * z / (2 * total)) / (1 + z * z / total)
    half = z * np.sqrt(rate * (1 - rate) / total + z * z / (4 * total * total)) / (1 + z * z / total)
    return max(float(centre - half), 0.0), min(float(centre + half), 1.0)


def summarise_peer(results: dict[str, dict], prefix: str) -> dict:
    """Headline figures of a peer's runs: seeds, success after each experience with its
    interval, mean time up, and the median learning time per trial [s]."""
    ok = [r for r in results.values() if not r["failed"]]
    head: dict = {f"{prefix}_seeds": len(ok), f"{prefix}_runs_failed": len(results) - len(ok)}
    for k, seconds in enumerate(EXPERIENCE_S, start=1):
        trials = [r["trials"][k] for r in ok if len(r["trials"]) > k]
        wins = sum(t["success"] for t in trials)
        low, high = wilson_interval(wins, len(trials))
        head[f"{prefix}_success_{seconds}s"] = _statistic(np.mean, [t["success"] for t in trials])
        head[f"{prefix}_success_{seconds}s_ci95_low"], head[f"{prefix}_success_{seconds}s_ci95_high"] = low, high
        head[f"{prefix}_time_up_{seconds}s"] = _statistic(np.mean, [t["time_up"] for t in trials])
    learning = [t for r in ok for t in r["trials"][1:]]
    head[f"{prefix}_trial_s_median"] = _statistic(np.median, [t["learn_wall_s"] for t in learning])
    head[f"{prefix}_trial_cpu_s_median"] = _statistic(np.median, [t["learn_cpu_s"] for t in learning])
    return head


def _statistic(function: Callable[[list[float]], float], values: list[float]) -> float:
    """function(values) as a float, NaN for no values."""
    return float(function(values)) if values else float("nan")


def robogp_figures(path: Path) -> dict:
    """robogp's success after each experience, seeds and median optimisation time per
    policy trial [s], from a committed ``robogp bench mcpilco`` JSON."""
    if not path.is_file():
        raise ValueError(f"robogp_json: expected the JSON of robogp bench mcpilco, {path} does not exist")
    document = json.loads(path.read_text())
    head = document["headline"]
    figures = {"robogp_seeds": head["seeds"],
               "robogp_trial_s_median": float(np.median(document["metrics"]["trial_opt_s"]))}
    for seconds in EXPERIENCE_S:
        figures[f"robogp_success_{seconds}s"] = head[f"success_{seconds}s"]
        low, high = wilson_interval(round(head[f"success_{seconds}s"] * head["seeds"]), head["seeds"])
        figures[f"robogp_success_{seconds}s_ci95_low"], figures[f"robogp_success_{seconds}s_ci95_high"] = low, high
    return figures


def peer_folder(options: BenchOptions) -> PeerFolder:
    """The peers' folder: --peers, else $ROBOGP_PEERS."""
    folder = options.peers or os.environ.get(PEERS_VARIABLE)
    if folder is None:
        raise ValueError(f"--peers: expected a folder with checkouts of pilco_python and MC-PILCO "
                         f"(or ${PEERS_VARIABLE}), got none")
    return PeerFolder(folder)


def run(options: BenchOptions) -> BenchReport:
    cfg = bench_config("mcpilco-peers", MCPilcoPeersConfig, options)
    peers = peer_folder(options)
    name = "mcpilco-peers_quick" if options.quick else "mcpilco-peers"
    check = plant_check(peers)
    runs = [Run(f"pilco_seed{k:03d}", {"seed": k, "peers": str(peers.folder), "policy_trials": cfg.policy_trials,
                                       "horizon": cfg.horizon})
            for k in range(options.seeds or cfg.pilco_seeds)]
    folder = Path(options.out) / f"{name}_runs"
    results = run_monte_carlo(runs, pilco_seed_run, folder, resume=options.resume,
                              quiet=options.quiet, label="pilco", workers=options.workers, ray=options.ray)
    authors_runs = [Run(f"authors_seed{k:03d}", {
        "seed": k, "peers": str(peers.folder), "policy_trials": cfg.policy_trials, "horizon": cfg.horizon,
        "particles": cfg.authors_particles, "first_steps": cfg.authors_first_steps,
        "later_steps": cfg.authors_later_steps, "log_dir": str(folder / f"authors_seed{k:03d}_log")})
        for k in range(cfg.authors_seeds)]
    authors = run_monte_carlo(authors_runs, authors_seed_run, folder, resume=options.resume, quiet=options.quiet,
                              label="authors", workers=options.workers, ray=options.ray)
    headline = {"pilco_plant_max_abs_diff": check["pilco_max_abs_diff"],
                "authors_plant_max_abs_diff": check["authors_max_abs_diff"],
                **summarise_peer(results, "pilco"), **summarise_peer(authors, "authors_mcpilco"),
                **robogp_figures(Path(cfg.robogp_json))}
    for learner, rates in THESIS.items():
        headline.update({f"thesis_{learner}_success_{s}s": rate for s, rate in zip(EXPERIENCE_S, rates)})
    return BenchReport(headline=headline, metrics={"plant_check": check, "pilco_runs": results,
                                                   "authors_runs": authors}, config=cfg)
