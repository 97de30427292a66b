"""The cart-pole demo: the swing-up policy shipped with robogp, trained by our MC-PILCO,
in closed loop on the Drake cart-pole (thesis §5.5, Fig. 5.2).

```
cart-pole ─ state + measurement noise ─ MCPilcoPolicy (0.1 s, ZOH) ─ force ─ cart-pole
```

`run_cartpole_demo` runs the policy from a few seeded initial states x0 ~ N(0, 0.1²)
(PILCO's), measures each swing-up and writes ``cartpole_swingup.png`` (q1, q2 and the
force against time) and ``cartpole_demo.html`` (a Meshcat recording of the first run);
with ``train=True`` it runs a policy that MC-PILCO learns there instead. `export_policy`
made the shipped policy from a bench checkpoint:

    export_policy("benchmarks/mcpilco_checkpoints/seed000/trial_04.pt",
                  "models/mcpilco/pretrained/cartpole_swingup.pt")

States are [q1, q2, q̇1, q̇2] [m, rad, m/s, rad/s] (q2 = 0 hanging, ±π upright); forces in N.
"""

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from pydrake.geometry import Meshcat  # noqa: E402

from robogp.diagrams.demo.progress import SILENT, DemoProgress  # noqa: E402
from robogp.diagrams.mcpilco_cartpole import (  # noqa: E402
    CartPoleTrialConfig,
    cartpole_learner,
    cartpole_metrics,
    cartpole_task,
    run_cartpole_trial,
    system_for,
)
from robogp.models.checks import check_seed  # noqa: E402
from robogp.models.mcpilco import (  # noqa: E402
    MCPilcoConfig,
    RBFPolicy,
    Trial,
    load_checkpoint,
    pretrained_policy_path,
    read_policy_metadata,
    run_mcpilco,
)

FIGURE_NAME = "cartpole_swingup.png"
HTML_NAME = "cartpole_demo.html"
QUICK_RUNS = 3
QUICK_DURATION = 5.0  # [s]
BENCH_COMMAND = "robogp bench mcpilco --out benchmarks --resume"
UPRIGHT_TOLERANCE = cartpole_task().success_tolerance[1]   # [rad]
HOLD_TIME = cartpole_task().hold_time                      # [s]


def upright_error(q2: np.ndarray) -> np.ndarray:
    """|q2 − (π + 2πk)| to the nearest upright angle [rad], in [0, π]."""
    return np.abs(np.mod(np.asarray(q2, dtype=np.float64), 2.0 * np.pi) - np.pi)


@dataclass
class CartPoleDemoConfig:
    """The swing-up demo (SI units).

    quick: QUICK_RUNS runs of QUICK_DURATION seconds instead of `runs` × `duration`;
    runs: initial states, each x0 ~ N(0, diag(0.1²)) seeded by (seed, run); duration: of
    each run [s], longer than the 3 s the policy was trained on, so that "stays up" is
    seen; period: the policy's sample time [s]; measurement_noise_std: of the noise on
    each measured state [m, rad, m/s, rad/s]; policy: a shipped policy's name
    (``pretrained/NAME.pt``) or the path of a ``.pt`` written by `RBFPolicy.save`; train:
    instead, learn a policy here from scratch with MC-PILCO (`run_mcpilco` on the bench's
    Drake cart-pole; minutes with the default `learner`, outside the quick budget);
    learner: its config (period and seed replaced by this config's); seed.
    """

    quick: bool = False
    runs: int = 10
    duration: float = 8.0
    period: float = 0.1
    measurement_noise_std: float = 0.01
    policy: str = "cartpole_swingup"
    train: bool = False
    learner: MCPilcoConfig = field(default_factory=cartpole_learner)
    seed: int = 0

    def run_plan(self) -> tuple[int, float]:
        """(runs, duration [s]) that this config asks for, quick mode applied."""
        return (QUICK_RUNS, QUICK_DURATION) if self.quick else (self.runs, self.duration)


def run_cartpole_demo(config: CartPoleDemoConfig, out: Path, meshcat: bool = True,
                      progress: DemoProgress = SILENT) -> dict:
    """Runs the policy of `config` in closed loop from `runs` initial states (shown on
    `progress`); writes
    ``out/cartpole_swingup.png`` and, with `meshcat`, ``out/cartpole_demo.html`` (the
    first run). Returns JSON-serialisable results: success (every run upright within 10°
    for its last 1 s, the bench's criterion), successes, swing_up_time_s (mean, over the
    successful runs, of the time from which the pole stays upright), swing_up_time_s_max,
    final_cart_distance_m (largest |q1(T)|), max_force_n (largest |u|), wall_time_s, one
    entry per run under "runs", the policy's source, the config and the file names
    (figures, html; html None without meshcat)."""
    _check_config(config)
    start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    progress.stage("cart-pole: learning a policy with MC-PILCO" if config.train
                   else f"cart-pole: the policy {config.policy}")
    policy, source = train_policy(config) if config.train else load_policy(config.policy)
    runs, duration = config.run_plan()
    viewer = Meshcat() if meshcat else None
    trials = simulate_swing_ups(policy, runs, duration, config, viewer, progress)
    if viewer is not None:
        (out / HTML_NAME).write_text(viewer.StaticHtml())
    plot_swing_ups(trials, config.period, out / FIGURE_NAME)
    summary = summarise_swing_ups(trials, config.period)
    return {**summary, "wall_time_s": time.perf_counter() - start, "policy": source,
            "config": asdict(config), "figures": [FIGURE_NAME],
            "html": HTML_NAME if meshcat else None}


def load_policy(policy: str) -> tuple[RBFPolicy, dict]:
    """The policy named `policy` (a shipped name or a ``.pt`` path) and its recorded source."""
    path = _policy_path(policy)
    return RBFPolicy.load(path), read_policy_metadata(path).get("source", {"path": str(path)})


def train_policy(config: CartPoleDemoConfig) -> tuple[RBFPolicy, dict]:
    """A policy learned from scratch by MC-PILCO (config.learner, seed config.seed) on the
    Drake cart-pole, and its source: the trial count and the metrics of its last trial."""
    learner = replace(config.learner, period=config.period, seed=config.seed)
    system = CartPoleTrialConfig(measurement_noise_std=config.measurement_noise_std)
    result = run_mcpilco(learner, system_for(learner, system))
    trial = len(result.trials) - 1
    return result.policy, {"trained": True, "learner_seed": learner.seed, "trial": trial,
                           "experience_s": trial * learner.trial_duration,
                           "trial_metrics": asdict(cartpole_metrics(result.trials[-1].true_states,
                                                                    learner.period)),
                           "learner_config": asdict(learner)}


def simulate_swing_ups(policy: RBFPolicy, runs: int, duration: float, config: CartPoleDemoConfig,
                       meshcat: Meshcat | None = None, progress: DemoProgress = SILENT) -> list[Trial]:
    """`runs` closed-loop runs of `duration` [s], the k-th from the initial state and
    noise of seed (config.seed, k); each Trial holds the true states (steps+1, 4). With
    `meshcat`, the first run is drawn there and its recording published (StaticHtml
    then gives a standalone page); a bar of the runs on `progress`."""
    trials = []
    for k in progress.items(range(runs), "cart-pole: swing-ups", "run"):
        if k == 0 and meshcat is not None:
            meshcat.StartRecording()
            trials.append(run_cartpole_trial(_trial_config(config, duration, k), policy, meshcat))
            meshcat.StopRecording()
            meshcat.PublishRecording()
        else:
            trials.append(run_cartpole_trial(_trial_config(config, duration, k), policy))
    return trials


def swing_up_metrics(trial: Trial, period: float) -> dict:
    """One run's figures: success (upright within UPRIGHT_TOLERANCE for the last HOLD_TIME
    seconds), swing_up_time_s (the first sample time from which the pole stays upright to
    the end; None when it is not upright at the end), final_cart_distance_m |q1(T)|,
    max_force_n max |u|, time_up_s and cart_distance_mean_m (Tables 5.2–5.3's)."""
    metrics = cartpole_metrics(trial.true_states, period)
    up = upright_error(trial.true_states[:, 1]) <= UPRIGHT_TOLERANCE
    down = np.flatnonzero(~up)
    swing_up = None if not up[-1] else round(period * (down[-1] + 1 if down.size else 0), 9)
    return {"success": metrics.success, "swing_up_time_s": swing_up,
            "final_cart_distance_m": float(abs(trial.true_states[-1, 0])),
            "max_force_n": float(np.abs(trial.forces).max()), "time_up_s": metrics.time_up,
            "cart_distance_mean_m": metrics.cart_distance}


def summarise_swing_ups(trials: list[Trial], period: float) -> dict:
    """The metrics of every run (`swing_up_metrics`) and their summary over the runs."""
    runs = [swing_up_metrics(trial, period) for trial in trials]
    times = [r["swing_up_time_s"] for r in runs if r["success"]]
    return {"success": all(r["success"] for r in runs), "successes": sum(r["success"] for r in runs),
            "swing_up_time_s": float(np.mean(times)) if times else None,
            "swing_up_time_s_max": float(max(times)) if times else None,
            "final_cart_distance_m": max(r["final_cart_distance_m"] for r in runs),
            "max_force_n": max(r["max_force_n"] for r in runs), "runs": runs}


def plot_swing_ups(trials: list[Trial], period: float, path: Path) -> Path:
    """q1 [m], q2 [rad] and the force [N] against time, one line per run (Fig. 5.2)."""
    figure, axes = plt.subplots(3, 1, figsize=(6.0, 6.5), sharex=True)
    for k, trial in enumerate(trials):
        t = period * np.arange(trial.true_states.shape[0])
        axes[0].plot(t, trial.true_states[:, 0], color=f"C{k % 10}", lw=1)
        axes[1].plot(t, trial.true_states[:, 1], color=f"C{k % 10}", lw=1)
        axes[2].stairs(trial.forces[:, 0], t, color=f"C{k % 10}", lw=1)
    for sign in (-1.0, 1.0):
        axes[1].axhspan(sign * np.pi - UPRIGHT_TOLERANCE, sign * np.pi + UPRIGHT_TOLERANCE,
                        color="0.85", zorder=0)
    for axis, label in zip(axes, ("cart q1 [m]", "pole q2 [rad]", "force u [N]")):
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
    axes[1].set_title(f"grey: upright ±{np.degrees(UPRIGHT_TOLERANCE):.0f}°", fontsize=9)
    axes[2].set_xlabel("time [s]")
    figure.suptitle(f"MC-PILCO swing-up, {len(trials)} initial states", fontsize=10)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def export_policy(checkpoint: str | Path, path: str | Path, runs: int = 20,
                  duration: float = 8.0, seed: int = 1000) -> dict:
    """Writes the policy of a ``robogp bench mcpilco`` checkpoint (`load_checkpoint`) to
    `path` (``.pt`` + ``.json``, `RBFPolicy.save`), after checking that the checkpoint's
    own last trial swung up and that the policy swings up from `runs` fresh initial
    states over `duration` [s] (seeds (seed, k)); ValueError otherwise (the checkpoint's trial
    is judged on its true states, on its measured ones where it has none). The JSON records
    the source (checkpoint, learner seed, trial, experience, learner config, the bench's
    metrics of that trial) and the check. Returns the metadata written."""
    result = load_checkpoint(checkpoint)
    trial = len(result.trials) - 1
    if trial < 1:
        raise ValueError(f"checkpoint: expected a policy trial (trial_KK.pt with KK ≥ 1), got trial {trial}")
    learner = result.config
    last = result.trials[-1]
    own = cartpole_metrics(last.states if last.true_states is None else last.true_states, learner.period)
    check = CartPoleDemoConfig(runs=runs, duration=duration, period=learner.period, seed=seed)
    summary = summarise_swing_ups(simulate_swing_ups(result.policy, runs, duration, check), learner.period)
    if not (own.success and summary["success"]):
        raise ValueError(f"checkpoint: expected a policy that swings up and stays up; its own trial "
                         f"{'succeeded' if own.success else 'failed'}, {summary['successes']} of "
                         f"{runs} checks succeeded")
    metadata = {"source": {"checkpoint": str(checkpoint), "command": BENCH_COMMAND,
                           "learner_seed": learner.seed, "trial": trial,
                           "experience_s": trial * learner.trial_duration,
                           "trial_metrics": asdict(own), "learner_config": asdict(learner)},
                "check": {"runs": runs, "duration_s": duration, "seed": seed,
                          **{k: summary[k] for k in ("successes", "swing_up_time_s_max",
                                                      "final_cart_distance_m", "max_force_n")}},
                "state": "[q1, q2, qd1, qd2] [m, rad, m/s, rad/s], q2 = 0 hanging",
                "force": "N", "period_s": learner.period,
                "produced_by": "robogp.diagrams.demo.cartpole.export_policy"}
    result.policy.save(path, metadata)
    return metadata


def _trial_config(config: CartPoleDemoConfig, duration: float, run: int) -> CartPoleTrialConfig:
    seed = int(np.random.SeedSequence([config.seed, run]).generate_state(1)[0])
    return CartPoleTrialConfig(period=config.period, duration=duration,
                               measurement_noise_std=config.measurement_noise_std, seed=seed)


def _policy_path(policy: str) -> Path:
    """A shipped policy's ``.pt`` by name, else `policy` as a path."""
    if Path(policy).suffix == ".pt":
        return Path(policy)
    return pretrained_policy_path(policy)


def _check_config(config: CartPoleDemoConfig) -> None:
    check_seed(config.seed)
    runs, duration = config.run_plan()
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ValueError(f"config.runs: expected a positive int, got {runs!r}")
    if not config.period > 0:
        raise ValueError(f"config.period: expected > 0 s, got {config.period}")
    if not duration >= HOLD_TIME + config.period:
        raise ValueError(f"config.duration: expected ≥ {HOLD_TIME + config.period:g} s (the last "
                         f"{HOLD_TIME:g} s decide success), got {duration}")
    if config.train and not isinstance(config.learner, MCPilcoConfig):
        raise ValueError(f"config.learner: expected an MCPilcoConfig to train with, "
                         f"got {type(config.learner).__name__}")
    if not config.measurement_noise_std >= 0:
        raise ValueError(f"config.measurement_noise_std: expected ≥ 0, got {config.measurement_noise_std}")
