"""``robogp report``: `benchmarks/README.md` and the README's results table, written from
the committed bench JSON, so that no figure on a page can drift from its data.

Each bench has a function ``headline -> list[Row]``: our figure beside the thesis' and the
goal, marked met or missed with its margin. A bench whose JSON is absent gets no section;
a row whose headline keys are absent is left out. The protocol is quoted from the bench
module's docstring, where it is explained once.
"""

from __future__ import annotations

import importlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from robogp.diagrams.benches.harness import BENCHES

RESULTS_START = "<!-- results: written by `robogp report` -->"
RESULTS_END = "<!-- end of results -->"
ROBOTS_START = "<!-- robots: written by `robogp report` -->"
ROBOTS_END = "<!-- end of robots -->"


@dataclass(frozen=True)
class Row:
    """One figure: label, our value (formatted), the thesis' figure, goal and verdict."""

    label: str
    value: str
    thesis: str = ""
    goal: str = ""
    verdict: str = ""
    headline: bool = False          # also in the README's compact table


def fmt(value: float | int | bool | None, unit: str = "") -> str:
    """`value` in `unit`: "%" shows a fraction as a percentage, "x" a ratio."""
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value}{_suffix(unit)}"
    if unit == "%":
        return f"{_digits(100 * value)} %"
    return f"{_digits(value)}{_suffix(unit)}"


def _suffix(unit: str) -> str:
    return "" if not unit else ("×" if unit == "x" else f" {unit}")


def _digits(value: float) -> str:
    if value == 0 or not math.isfinite(value):
        return f"{value:g}"
    magnitude = math.floor(math.log10(abs(value)))
    if magnitude >= 3:
        return f"{value:.0f}"
    if magnitude < -3:
        return f"{value:.2e}"
    return f"{value:.{max(0, 2 - magnitude)}f}"


def row(label: str, value: float | int | bool | None, unit: str = "", *, thesis: str = "",
        at_most: float | None = None, at_least: float | None = None, headline: bool = False) -> Row:
    """A row with an optional goal `value ≤ at_most` or `value ≥ at_least`, judged here."""
    if at_most is None and at_least is None:
        return Row(label, fmt(value, unit), thesis, headline=headline)
    target = at_most if at_most is not None else at_least
    sign = "≤" if at_most is not None else "≥"
    if value is None:
        return Row(label, fmt(value, unit), thesis, f"{sign} {fmt(target, unit)}", "**missed**: not measured",
                   headline)
    met = value <= target if at_most is not None else value >= target
    margin = abs(value - target)
    verdict = "met" if met else f"**missed** by {fmt(float(margin), unit)}"
    return Row(label, fmt(value, unit), thesis, f"{sign} {fmt(target, unit)}", verdict, headline)


def _has(headline: dict, *keys: str) -> bool:
    return all(key in headline for key in keys)


def volterra(h: dict) -> list[Row]:
    rows = []
    setup1 = [h["setup1_median_fit_PK"], h["setup1_median_fit_IPK"], h["setup1_median_fit_MPK"]]
    rows.append(Row("Setup 1 median Fit %, PK / IPK / MPK", " / ".join(fmt(v) for v in setup1),
                    "all three good"))
    rows.append(row("Setup 1 spread of the three medians", max(setup1) - min(setup1), at_most=3.0))
    setup2 = {k: h[f"setup2_median_fit_{k}"] for k in ("PK", "IPK", "MPK")}
    rows.append(Row("Setup 2 median Fit %, PK / IPK / MPK", " / ".join(fmt(v) for v in setup2.values()),
                    "MPK about 10 above PK and IPK"))
    rows.append(row("Setup 2: MPK minus the better of PK and IPK",
                    setup2["MPK"] - max(setup2["PK"], setup2["IPK"]), at_least=5.0, headline=True))
    rows.append(row("Setup 2: least squares on the true monomials (reference)",
                    h["setup2_median_fit_true_terms_LS"]))
    rows.append(row(f"Wiener r = 3, 20 dB, SED-MPK median Fit % ({h['wiener_runs_r3_snr20']} runs)",
                    h["wiener_r3_snr20_median_fit_SEDMPK"], thesis="above 80", at_least=80.0,
                    headline=True))
    rows.append(row("Wiener r = 3, 20 dB, MPK median Fit %", h["wiener_r3_snr20_median_fit_MPK"],
                    thesis="below SED-MPK"))
    for r, snr in ((2, 20), (4, 20), (5, 20), (2, 5), (3, 5)):
        key = f"wiener_r{r}_snr{snr}_median_fit_"
        if _has(h, key + "MPK", key + "SEDMPK"):
            rows.append(Row(f"Wiener r = {r}, {snr} dB, median Fit % MPK / SED-MPK",
                            f"{fmt(h[key + 'MPK'])} / {fmt(h[key + 'SEDMPK'])}", "SED-MPK degrades less"))
    rows.append(row("one MPK training, N = 1000", h["train_s_MPK_n1000"], "s"))
    rows.append(row("one SED-MPK training, N = 3500", h["train_s_SEDMPK_n3500"], "s"))
    if _has(h, "cholesky_path_over_bare_torch"):
        rows.append(row("our Cholesky path over bare torch", h["cholesky_path_over_bare_torch"], "x",
                        at_most=2.0))
    return rows


def sim(h: dict) -> list[Row]:
    return [row("UR10 under PD, 1 ms step, real-time factor", h["ur10_realtime_factor"], "x",
                at_least=5.0),
            row("the same with joint friction", h["ur10_realtime_factor_friction"], "x"),
            row("2000-sample SCARA dataset", h["scara_dataset_2000_s"], "s")]


def kinematics(h: dict) -> list[Row]:
    rows = [row("Monte Carlo noiseless triplets correct", h["mc_noiseless_triplets_correct"],
                thesis="every one", at_least=h["mc_noiseless_triplets_total"]),
            row("noisy chains identified (of 64)", h["mc_noisy_robots_correct"], at_least=62),
            row("UR10 samples to a correct structure", h["ur10_samples_to_correct"],
                thesis="about 1300", at_most=2103, headline=True),
            row("UR10 identification on 2103 samples", h["ur10_identify_s_2103"], "s", at_most=10.0),
            row("MarkerCamera detection at 640×480", h["camera_fps"], "fps")]
    table21 = {"x": 0.0052, "y": 0.0051, "z": 0.0069, "gamma": 0.0169, "beta": 0.0265, "alpha": 0.0358}
    table22 = {"x": 0.0065, "y": 0.0111, "z": 0.0228}
    table22b = {"x": 0.0017, "y": 0.0016, "z": 0.0020}
    for axis, thesis in table21.items():
        unit = "m" if axis in "xyz" else "rad"
        rows.append(row(f"FK RMSE {axis} (Table 2.1)", h[f"fk_rmse_{axis}"], unit, thesis=fmt(thesis, unit),
                        at_most=thesis))
    for prefix, table, name in (("ctrl", table22, "first"), ("ctrl2", table22b, "second")):
        for axis, thesis in table.items():
            rows.append(row(f"controller RMSE {axis} (Table 2.2, {name} row)", h[f"{prefix}_rmse_{axis}"],
                            "m", thesis=fmt(thesis, "m"), at_most=thesis))
    return rows


def inverse_dynamics(h: dict) -> list[Row]:
    rows = []
    for j in range(1, 5):
        gip = h[f"scara_gip_median_nmse_j{j}"]
        rows.append(row(f"SCARA GIP median nMSE, joint {j}", gip, "%", thesis="below 1 %", at_most=0.01))
    rows.append(row("SCARA GIP worst run nMSE", h["scara_gip_max_nmse"], "%", at_most=0.03))
    for j in range(1, 4):
        gip = h[f"scara_gip_median_nmse_j{j}"]
        rows.append(row(f"SCARA RBF / GIP median nMSE, joint {j}", h[f"scara_rbf_median_nmse_j{j}"] / gip,
                        "x", thesis="RBF above 10 %", at_least=5.0))
        rows.append(row(f"SCARA NN / GIP median nMSE, joint {j}", h[f"scara_nn_median_nmse_j{j}"] / gip,
                        "x", thesis="NN above 10 %", at_least=5.0))
    rows += [row("data efficiency: sizes where GIP is below RBF and NN",
                 h["efficiency_gip_below_rbf_nn_sizes"], at_least=h["efficiency_sizes"]),
             row("data efficiency: worst GIP / PP GMSE", h["efficiency_gip_over_pp_max"], "x",
                 thesis="close to PP", at_most=3.0),
             row("UR10 joints where GIP beats RBF and NN", h["ur10_joints_gip_best"],
                 thesis="every joint", at_least=h["ur10_joints"]),
             row("closed loop: PD / (GIP + PD) RMSE", h["loop_pd_over_gip_pd"], "x", at_least=5.0,
                 headline=True),
             row("closed loop: (GIP + PD) / exact-model controller RMSE", h["loop_gip_pd_over_true_id"],
                 "x", at_most=1.5),
             row("GIP prediction, 6 joints, N = 4000, median", h["gip_predict_us_median"], "µs",
                 at_most=100.0),
             row("its arithmetic floor on this machine", h["gip_predict_floor_us"], "µs"),
             row("NLML + gradient, GIP, N = 4000", h["gip_nlml_grad_s_n4000"], "s", at_most=5.0),
             row("training GIP for 6 joints, N = 4000", h["gip_train_s_6joints_n4000"], "s"),
             row("closed loop real-time factor, 2 ms", h["loop_realtime_factor"], "x", at_least=1.0)]
    return rows


def collision(h: dict) -> list[Row]:
    rows = [row("joints where FC's quasi-static RMSE is lowest", h["fc_qs_rmse_best_joints"],
                thesis="every joint", at_least=h["joints"]),
            row("FC / PP dynamic RMSE, worst joint", h["fc_dyn_rmse_over_pp_max"], "x", at_most=1.10),
            row(f"pushes detected by FC (of {h['pushes_total']})", h["pushes_detected_FC"],
                thesis="5 of 5", at_least=h["pushes_total"]),
            Row("pushes detected by SP / PP / MO",
                f"{h['pushes_detected_SP']} / {h['pushes_detected_PP']} / {h['pushes_detected_MO']}",
                "SP misses the first"),
            row("FC false positives", h["false_positives_FC"], at_most=0),
            row("collision-free motion", h["collision_free_s"], "s", at_least=60.0),
            row("σ_CD(FC) / σ_CD(SP), worst joint", h["sigma_cd_FC_over_SP_max"], "x",
                thesis="0.61 (1.28 / 2.10 A)", at_most=0.7),
            row("FC median detection delay", h["delay_ms_median_FC"], "ms", at_most=30.0),
            row("FC monitor step, 5000-sample posterior, median", h["monitor_us_median"], "µs",
                at_most=200.0),
            row("scenario real-time factor, 8 ms", h["scenario_realtime_factor"], "x", at_least=1.0)]
    if _has(h, "pushes_detected_FC_held", "false_positives_FC_held", "delay_ms_median_FC_held"):
        rows += [row("pushes detected by the held flag (FC onset, momentum observer hold)",
                     h["pushes_detected_FC_held"], at_least=h["pushes_total"]),
                 row("held flag: false positives", h["false_positives_FC_held"], at_most=0),
                 row("held flag: median detection delay", h["delay_ms_median_FC_held"], "ms", at_most=30.0)]
    if _has(h, "pushes_detected_FC_widened", "false_positives_FC_widened"):
        rows += [Row("FC, σ_CD widened where the posterior variance leaves the test set's: pushes / "
                     "false positives", f"{h['pushes_detected_FC_widened']} / {h['false_positives_FC_widened']}")]
    if _has(h, "push_held_fraction_min_FC", "push_held_fraction_rest_min_FC"):
        rows += [row("smallest fraction of a push flagged", h["push_held_fraction_min_FC"], "%",
                     at_least=0.9, headline=True),
                 row("smallest fraction of a push at rest flagged", h["push_held_fraction_rest_min_FC"],
                     "%", at_least=0.9)]
    if _has(h, "box_peak_force_N_reaction"):
        rows += [row("box: peak contact force with / without the reaction",
                     h["box_peak_force_N_reaction"] / h["box_peak_force_N_no_reaction"], "x", at_most=0.5),
                 Row("box: peak contact force with / without",
                     f"{fmt(h['box_peak_force_N_reaction'], 'N')} / {fmt(h['box_peak_force_N_no_reaction'], 'N')}"),
                 Row("box: contact impulse with / without",
                     f"{fmt(h['box_impulse_Ns_reaction'], 'N·s')} / {fmt(h['box_impulse_Ns_no_reaction'], 'N·s')}"),
                 row("box: first contact to detection", h["box_detect_ms"], "ms"),
                 row("box: first contact to the arm at rest", h["box_rest_ms"], "ms", at_most=200.0)]
    return rows


def mcpilco(h: dict) -> list[Row]:
    thesis = {3: (0.038, 0.0), 6: (0.385, 0.20), 9: (0.692, 0.633), 12: (0.885, 0.767)}
    rows = []
    for seconds, (ours, pilco) in thesis.items():
        goal = {"at_least": ours} if seconds in (6, 12) else {}
        rows.append(row(f"MC-PILCO success after {seconds} s of experience ({h['seeds']} seeds)",
                        h[f"success_{seconds}s"], "%", thesis=fmt(ours, "%"), headline=seconds in (6, 12),
                        **goal))
        if _has(h, f"torchrl_pilco_success_{seconds}s"):
            rows.append(row(f"TorchRL PILCO success after {seconds} s", h[f"torchrl_pilco_success_{seconds}s"], "%",
                            thesis=f"PILCO {fmt(pilco, '%')}"))
    rows += [row("optimisation step, M = 100, H = 30, median", h["opt_step_s_median"] * 1e3, "ms",
                 at_most=85.0),
             row("longest trial optimisation", h["trial_opt_s_max"], "s", at_most=120.0),
             Row("3 s multi-step RMSE, RBF+MPK / RBF",
                 f"{fmt(h['model_rmse_rbf_mpk'])} / {fmt(h['model_rmse_rbf'])}",
                 "about 10× lower with RBF+MPK")]
    return rows


def mcpilco_peers(h: dict) -> list[Row]:
    thesis = {3: (0.038, 0.0), 6: (0.385, 0.20), 9: (0.692, 0.633), 12: (0.885, 0.767)}
    learners = [("robogp", "robogp MC-PILCO", 0)]
    learners += [("pilco", "original PILCO (pilco_python)", 1)] if h.get("pilco_seeds") else []
    learners += [("authors_mcpilco", "authors' MC-PILCO", 0)] if h.get("authors_mcpilco_seeds") else []
    rows = []
    for seconds, figures in thesis.items():
        for prefix, name, published in learners:
            low, high = h[f"{prefix}_success_{seconds}s_ci95_low"], h[f"{prefix}_success_{seconds}s_ci95_high"]
            rows.append(row(f"{name}, success after {seconds} s ({h[f'{prefix}_seeds']} seeds; 95 %: "
                            f"{fmt(low, '%')} to {fmt(high, '%')})", h[f"{prefix}_success_{seconds}s"], "%",
                            thesis=f"{'PILCO' if published else 'MC-PILCO'} {fmt(figures[published], '%')}",
                            headline=seconds == 12))
    rows += [row("original PILCO seeds", h["pilco_seeds"], at_least=30),
             row("authors' MC-PILCO seeds", h["authors_mcpilco_seeds"], at_least=5)]
    if h.get("pilco_seeds"):
        rows += [row(f"robogp minus PILCO after {seconds} s", h[f"robogp_success_{seconds}s"]
                     - h[f"pilco_success_{seconds}s"], "%", at_least=0.0)
                 for seconds in (6, 12)]
    rows += [row("PILCO's own plant against robogp's, largest difference", h["pilco_plant_max_abs_diff"],
                 at_most=1e-6),
             row("MC-PILCO's own plant against robogp's, largest difference", h["authors_plant_max_abs_diff"],
                 at_most=1e-6)]
    for prefix, name, _ in learners:
        rows.append(row(f"{name}: learning time per policy trial, median", h[f"{prefix}_trial_s_median"], "s"))
    return rows


def robots(h: dict) -> list[Row]:
    return [r for stem in h["robots"] for r in _robot_rows(h, stem)]


def _robot_rows(h: dict, stem: str) -> list[Row]:
    def key(name: str) -> object:
        return h.get(f"{stem}_{name}")
    pd, gip_pd = key("tracking_rmse_pd"), key("tracking_rmse_gip_pd")
    return [Row(f"{stem}: structure correct", fmt(key("structure_correct")), goal="yes",
                verdict="met" if key("structure_correct") else "**missed**"),
            row(f"{stem}: PD / (GIP + PD) tracking RMSE", pd / gip_pd if pd and gip_pd else None, "x",
                at_least=5.0),
            row(f"{stem}: push detection delay", key("push_delay_ms"), "ms", at_most=30.0),
            row(f"{stem}: false positives over {fmt(key('collision_free_s'), 's')}",
                key("false_positives"), at_most=0),
            row(f"{stem}: controller error, worst target",
                None if key("controller_error_m") is None else 1e3 * key("controller_error_m"), "mm",
                at_most=10.0),
            row(f"{stem}: quick demo wall time", key("wall_s"), "s", at_most=180.0)]


def robots_table(h: dict) -> list[str]:
    """The README's table of the robots bench: one line a robot, each goal in its column's
    head and a missed one in bold."""
    lines = ["| robot | joints (prismatic) | structure | PD / (GIP + PD) (≥ 5×) | push delay (≤ 30 ms) "
             "| false positives (0) | controller error (≤ 10 mm) | wall (≤ 180 s), of it training |",
             "|---|---|---|---|---|---|---|---|"]
    for stem in h["robots"]:
        structure, gain, delay, false, error, wall = (
            r.value if r.verdict in ("", "met") else f"**{r.value}**" for r in _robot_rows(h, stem))
        lines.append(f"| {stem} | {h[f'{stem}_joints']} ({h[f'{stem}_prismatic_joints']}) | {structure} | {gain} "
                     f"| {delay} | {false} in {fmt(h[f'{stem}_collision_free_s'], 's')} | {error} "
                     f"| {wall}, {fmt(h.get(f'{stem}_training_s'), 's')} |")
    return lines


def unseen_robots(h: dict) -> list[Row]:
    """The aggregate goals over the seeds, then one row a seed."""
    seeds = h["seeds"]
    ran = seeds - h["stopped"] - h["failed"]
    rows = [row(f"structure identified and correct (of {seeds}; {h['stopped']} stopped with the reason, "
                f"{h['failed']} failed)", h["structure_correct"], at_least=math.ceil(0.9 * seeds)),
            row("PD / (GIP + PD) tracking RMSE, worst seed", h["tracking_ratio_min"], "x", at_least=1.0),
            row(f"seeds tracking ≥ 5× better than PD (of {ran} run)", h["tracking_ratio_ge5"],
                at_least=math.ceil(0.9 * seeds)),
            row(f"seeds whose controller ends within 10 mm (of {ran} run)", h["controller_within_10mm"],
                at_least=math.ceil(0.9 * seeds)),
            row(f"pushes detected within 30 ms (of {ran} run)", h["push_detected_within_30ms"], at_least=seeds),
            row("held fraction of the push, worst seed", h["push_held_fraction_min"], "%", at_least=0.9),
            row(f"reactions switched (of {ran} run)", h["reaction_switched"], at_least=seeds),
            row("false positives, all seeds", h["false_positives"], at_most=0),
            row("quick demo wall time, median seed", h["wall_s_median"], "s", at_most=180.0)]
    for seed in range(seeds):
        def key(name: str, seed: int = seed) -> object:
            return h.get(f"arm{seed}_{name}")
        if key("joints") is None:
            rows.append(Row(f"random_arm({seed})", "failed"))
            continue
        if key("stopped"):
            rows.append(Row(f"random_arm({seed}): {key('joints')} joints ({key('prismatic_joints')} prismatic)",
                            "stopped: structure not identified"))
            continue
        error, delay = key("controller_error_m"), key("push_delay_ms")
        rows.append(Row(f"random_arm({seed}): {key('joints')} joints ({key('prismatic_joints')} prismatic)",
                        f"structure {fmt(key('structure_correct'))}; "
                        f"PD / (GIP + PD) {fmt(key('tracking_ratio'), 'x')}; "
                        f"controller {fmt(None if error is None else 1e3 * error, 'mm')}; push "
                        f"{fmt(delay, 'ms')}, held {fmt(key('push_held_fraction'), '%')}, reaction "
                        f"{fmt(key('reaction_switched'))}; false positives {fmt(key('false_positives'))}; "
                        f"{fmt(key('wall_s'), 's')}"))
    return rows


# The fraction of seeds whose last trial must succeed, per task stem (others: the default).
TASK_SUCCESS_GOALS = {"pendulum": 0.9}
TASK_SUCCESS_GOAL_DEFAULT = 0.7


def mcpilco_tasks(h: dict) -> list[Row]:
    stems = sorted(key[:-len("_seeds")] for key in h if key.endswith("_seeds"))
    rows = []
    for stem in stems:
        seeds, successes = h[f"{stem}_seeds"], h[f"{stem}_successes"]
        first = f"{h[f'{stem}_trials_to_success_median']:g}"
        rows += [row(f"{stem}: seeds whose last trial succeeds ({successes} of {seeds}; first success at "
                     f"trial {first}, median)", successes / seeds, "%",
                     at_least=TASK_SUCCESS_GOALS.get(stem, TASK_SUCCESS_GOAL_DEFAULT), headline=True),
                 row(f"{stem}: first successful trial, median", h[f"{stem}_trials_to_success_median"]),
                 row(f"{stem}: optimisation step, M = 100, H = 30", h[f"{stem}_opt_step_s_median"] * 1e3, "ms")]
    return rows


def unseen_tasks(h: dict) -> list[Row]:
    seeds = h["seeds"]
    return [row(f"seeds whose task is solved within its trials ({h['successes']} of {seeds})",
                h["successes"] / seeds if seeds else None, "%", at_least=0.8, headline=True),
            row("slowest optimisation step / its trial's median, worst trial", h["step_time_ratio_max"], "x",
                at_most=3.0, headline=True),
            row("the same in thread CPU time (the step's own cost)", h["step_cpu_time_ratio_max"], "x"),
            row("sustained: slowest median of 20 steps / its trial's median, worst trial (wall)",
                h["sustained_step_time_ratio_max"], "x"),
            row("sustained, thread CPU time", h["sustained_step_cpu_time_ratio_max"], "x"),
            row("a seed's wall time, longest", h["seed_wall_s_max"], "s", at_most=1200.0, headline=True),
            row("trials stopped by their wall-time cap", h["capped_trials"])]


def realtime(h: dict) -> list[Row]:
    return [row("GIP prediction p99 / its arithmetic floor",
                h["gip_predict_us_p99"] / h["gip_predict_floor_us"], "x", at_most=1.3, headline=True),
            Row("GIP prediction p50 / p99", f"{fmt(h['gip_predict_us_p50'], 'µs')} / "
                f"{fmt(h['gip_predict_us_p99'], 'µs')}"),
            row("the machine's spread: fixed arithmetic as long as the floor, p99 / p50",
                h["jitter_probe_floor_p99_over_p50"], "x"),
            row("monitor step p99", h["monitor_us_p99"], "µs", at_most=200.0, headline=True),
            row("reaction step p99", h["reaction_us_p99"], "µs"),
            row(f"demo controller step p99 ({h['steps']} steps)", h["controller_us_p99"], "µs",
                at_most=500.0, headline=True),
            Row("demo controller step p50 / max", f"{fmt(h['controller_us_p50'], 'µs')} / "
                f"{fmt(h['controller_us_max'], 'µs')}"),
            row("the machine's spread: fixed arithmetic as long as the controller's p50, p99 / p50",
                h["jitter_probe_controller_p99_over_p50"], "x")] + (
        [row("controller step p99 / the p99 of fixed arithmetic as long, same run",
             h["controller_p99_over_probe_p99"], "x", at_most=1.2, headline=True)]
        if _has(h, "controller_p99_over_probe_p99") else [])


def robot_loop(h: dict) -> list[Row]:
    rows = [row("cycles of the 1 kHz loop", h["cycles"], at_least=60000),
            row("status rate", h["status_rate_hz"], "Hz", at_least=990.0),
            row("cycles without a fresh command, SCHED_FIFO", h["cycles_without_fresh_command_fraction"], "%",
                at_most=0.01, headline=True),
            row("the same at normal priority", h["normal_priority_cycles_without_fresh_command_fraction"], "%"),
            row("round trip p50", h["round_trip_ms_p50"], "ms"),
            row("round trip p99", h["round_trip_ms_p99"], "ms", at_most=2.0),
            row("command age p99", h["command_age_ms_p99"], "ms"),
            row("controller step p50 (status in → command out)", h["controller_step_us_p50"], "µs", at_most=300.0),
            row("controller step p99", h["controller_step_us_p99"], "µs", at_most=800.0, headline=True),
            row("watchdog false trips", h["watchdog_false_trips"], at_most=0),
            row(f"status stopped: detected after, max of {h['stale_pauses']} pauses", h["stale_detect_ms_max"], "ms",
                at_most=10.0),
            row("process killed: detected after, max of the kills each way", h["kill_detect_ms_max"], "ms",
                at_most=15.0),
            *([row("controller-kill pairs whose robot braked before the kill (replaced)",
                   h["control_kill_pairs_false_trips"])] if _has(h, "control_kill_pairs_false_trips") else []),
            row("tracking RMSE over one process's", h["tracking_rmse_ratio_to_in_process"], "x", at_most=1.2),
            row("push detected", h["push_detected"]),
            row("push detection delay", h["push_delay_ms"], "ms", at_most=30.0)]
    if _has(h, "load_average_start", "load_average_end"):
        rows.append(Row("load average at the start / end", f"{fmt(h['load_average_start'])} / "
                        f"{fmt(h['load_average_end'])}"))
    return rows


def real_data(h: dict) -> list[Row]:
    rows = []                           # EMPS figures are in percent in the headline: / 100 for fmt
    if _has(h, "emps_idim_ls_cross_pct", "emps_idim_ls_estimation_pct"):
        rows.append(row("EMPS IDIM-LS relative force error, estimation file", h["emps_idim_ls_estimation_pct"] / 100,
                        "%", thesis="4.08 % (published)"))
        rows.append(row("EMPS IDIM-LS relative force error, cross-test file", h["emps_idim_ls_cross_pct"] / 100,
                        "%", thesis="5.98 % (published)"))
        rows.append(row("EMPS IDIM-LS: distance from the published 5.98 %",
                        abs(h["emps_idim_ls_cross_pct"] - 5.98) / 100, "%", at_most=0.001))
        rows.append(row("EMPS IDIM-LS: distance from the published 4.08 %",
                        abs(h["emps_idim_ls_estimation_pct"] - 4.08) / 100, "%", at_most=0.001))
    for model in ("idim_ls_asym", "gip", "rbf", "sp"):
        if _has(h, f"emps_{model}_cross_pct", f"emps_{model}_estimation_pct"):
            rows.append(Row(f"EMPS {model.upper().replace('_', '-')} error, estimation / cross-test",
                            f"{fmt(h[f'emps_{model}_estimation_pct'] / 100, '%')} / "
                            f"{fmt(h[f'emps_{model}_cross_pct'] / 100, '%')}"))
    if _has(h, "emps_best_cross_pct", "emps_best_model"):
        rows.append(row(f"EMPS best GP model ({h['emps_best_model'].upper()}), cross-test error (IDIM-LS "
                        f"{fmt(h.get('emps_idim_ls_cross_pct', math.nan) / 100, '%')}; the force pulses, unseen in "
                        "estimation, bound any static model)", h["emps_best_cross_pct"] / 100, "%", at_most=0.045,
                        headline=True))
    models = [m for m in ("gip", "rbf", "pp", "sp", "fe", "nn") if _has(h, f"ur10_{m}_nmse_mean")]
    if models:
        rows.append(Row("UR10 pick and place, mean test nMSE " + " / ".join(m.upper() for m in models),
                        " / ".join(fmt(h[f"ur10_{m}_nmse_mean"], "%") for m in models)))
    if _has(h, "ur10_gip_best_joints"):
        rows.append(row("UR10: joints where GIP has the lowest nMSE (the recorded τ is not the UR10's "
                        "rigid-body torque)", h["ur10_gip_best_joints"], at_least=5, headline=True))
    if _has(h, "ur10_gip_nmse_mean", "ur10_rbf_nmse_mean"):
        rows.append(row("UR10: GIP mean nMSE over RBF's", h["ur10_gip_nmse_mean"] / h["ur10_rbf_nmse_mean"], "x",
                        at_most=0.5))
    for kernel in ("MPK", "SEDMPK"):
        if _has(h, f"tanks_rmse_{kernel}", f"tanks_rmse_{kernel}_transient_removed"):
            rows.append(Row(f"Cascaded tanks {kernel} simulation RMSE, all / transient removed",
                            f"{fmt(h[f'tanks_rmse_{kernel}'])} / {fmt(h[f'tanks_rmse_{kernel}_transient_removed'])} V",
                            "0.54 V regularised Volterra, transient removed (unverified)"))
    if _has(h, "tanks_rmse_best", "tanks_best_kernel"):
        rows.append(row(f"Cascaded tanks best kernel ({h['tanks_best_kernel']}), simulation RMSE",
                        h["tanks_rmse_best"], "V", thesis="0.45 V PNLSS (unverified)", at_most=0.54, headline=True))
    return rows


SECTIONS: dict[str, tuple[str, Callable[[dict], list[Row]]]] = {
    "volterra": ("Volterra series (ch. 6)", volterra),
    "sim": ("Simulation speed", sim),
    "kinematics": ("Kinematic structure and forward kinematics (ch. 2)", kinematics),
    "inverse-dynamics": ("Inverse dynamics (ch. 3)", inverse_dynamics),
    "collision": ("Collision detection (ch. 4)", collision),
    "mcpilco": ("MC-PILCO (ch. 5)", mcpilco),
    "mcpilco-peers": ("MC-PILCO beside its peers on robogp's protocol", mcpilco_peers),
    "mcpilco-tasks": ("MC-PILCO on other tasks", mcpilco_tasks),
    "robots": ("Your own robot: the demo on robots robogp does not name", robots),
    "unseen-tasks": ("MC-PILCO on random tasks (random_task)", unseen_tasks),
    "unseen-robots": ("Arms that no code names: the demo on random_arm(0 … N−1)", unseen_robots),
    "realtime": ("Every block inside a 1 kHz cycle", realtime),
    "real-data": ("Real data recorded by others", real_data),
    "robot-loop": ("The controller on a robot's loop: two processes at 1 kHz over LCM", robot_loop),
}


def load_benches(directory: Path) -> dict[str, dict]:
    """The bench JSON documents in `directory`, by bench name, in SECTIONS' order."""
    return {name: json.loads((directory / f"{name}.json").read_text())
            for name in SECTIONS if (directory / f"{name}.json").is_file()}


def bench_page(documents: dict[str, dict]) -> str:
    """`benchmarks/README.md`: one section per bench with its table, machine and command."""
    lines = ["# Benchmarks", "",
             "Written by `robogp report` from the JSON files beside this page; do not edit by hand.",
             "Each section quotes the protocol from its bench module, shows our figures beside the",
             "thesis' (Dalla Libera, *Learning Algorithms for Robotics Systems*) and marks each goal.", ""]
    for name, document in documents.items():
        title, rows_of = SECTIONS[name]
        lines += [f"## {title}", "", *_quote(_protocol(name)), "",
                  "| figure | ours | thesis | goal | |", "|---|---|---|---|---|"]
        lines += [f"| {r.label} | {r.value} | {r.thesis} | {r.goal} | {r.verdict} |"
                  for r in rows_of(document["headline"])]
        versions = document.get("versions", {})
        lines += ["", f"`{document['command']}` — {_wall_times(document)} on "
                  f"{versions.get('machine', versions.get('platform', 'an unrecorded machine'))}"
                  f" (drake {versions.get('drake', '?')}, torch {versions.get('torch', '?')})"
                  f"{'; quick size' if document.get('quick') else ''}.", ""]
    return "\n".join(lines)


def _wall_times(document: dict) -> str:
    """The command's wall time, and the sweep's where the command re-summarised a longer one."""
    wall = document["wall_time_s"]
    sweep = document.get("sweep_wall_time_s", wall)
    own = fmt(wall / 60, "min")
    return own if sweep <= wall else f"{own} (the sweep it resumed: {fmt(sweep / 60, 'min')})"


def results_table(documents: dict[str, dict]) -> str:
    """The README's compact table: each bench's headline rows."""
    lines = ["| bench | figure | ours | thesis | goal | |", "|---|---|---|---|---|---|"]
    for name, document in documents.items():
        lines += [f"| {name} | {r.label} | {r.value} | {r.thesis} | {r.goal} | {r.verdict} |"
                  for r in SECTIONS[name][1](document["headline"]) if r.headline]
    return "\n".join(lines)


def readme_with_results(readme: str, documents: dict[str, dict]) -> str:
    """`readme` with the text between RESULTS_START and RESULTS_END replaced by the results
    table and, where the README has ROBOTS_START and ROBOTS_END, that between them by the
    robots table."""
    readme = _replace_between(readme, RESULTS_START, RESULTS_END, results_table(documents))
    if ROBOTS_START in readme and "robots" in documents:
        readme = _replace_between(readme, ROBOTS_START, ROBOTS_END,
                                  "\n".join(robots_table(documents["robots"]["headline"])))
    return readme


def _replace_between(text: str, start_marker: str, end_marker: str, body: str) -> str:
    start, end = text.find(start_marker), text.find(end_marker)
    if start < 0 or end < start:
        raise ValueError(f"README: expected the markers {start_marker!r} and {end_marker!r}")
    return text[:start + len(start_marker)] + "\n" + body + "\n" + text[end:]


def write_report(benchmarks: Path, readme: Path | None = None) -> list[Path]:
    """Writes `benchmarks/README.md` and, given `readme`, its results table; returns the paths."""
    documents = load_benches(benchmarks)
    if not documents:
        raise ValueError(f"--benchmarks: expected bench JSON files in {benchmarks}, found none")
    page = benchmarks / "README.md"
    page.write_text(bench_page(documents))
    written = [page]
    if readme is not None:
        readme.write_text(readme_with_results(readme.read_text(), documents))
        written.append(readme)
    return written


def _protocol(name: str) -> str:
    module = importlib.import_module(BENCHES[name].split(":")[0])
    return (module.__doc__ or "").strip()


def _quote(text: str) -> list[str]:
    """`text` as a Markdown quote, its paragraphs kept."""
    return [f"> {line}".rstrip() for line in text.splitlines()]
