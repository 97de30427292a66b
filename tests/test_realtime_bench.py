"""``robogp bench realtime --quick`` writes the latency of every block and of the whole controller."""

import json

import numpy as np

from robogp.diagrams.benches.harness import load_config
from robogp.diagrams.benches.realtime import QUICK, RealtimeBenchConfig, fixed_arithmetic, jitter_probe, latency
from robogp.diagrams.cli import main

HEADLINE = ("gip_predict_us_p50", "gip_predict_us_p99", "gip_predict_floor_us", "monitor_us_p50",
            "monitor_us_p99", "reaction_us_p99", "controller_us_p50", "controller_us_p99",
            "controller_us_max", "steps")


def test_latency_reads_median_p99_and_max_in_microseconds():
    times = np.arange(1, 101) * 1000                      # 1 … 100 µs
    figures = latency(times)
    assert figures["us_p50"] == 50.5 and figures["us_max"] == 100.0 and figures["steps"] == 100
    assert 99.0 < figures["us_p99"] < 100.0


def test_the_jitter_probe_repeats_the_same_arithmetic_sized_to_the_duration_asked():
    values = np.ones(4)
    fixed_arithmetic(values, 2)
    assert np.allclose(values, (1.0 * 0.999 + 1e-3) * 0.999 + 1e-3)       # two rounds of a · 0.999 + 1e-3
    short, long = jitter_probe(20.0, 50), jitter_probe(200.0, 50)
    assert short["steps"] == 50 and long["rounds"] > 5 * short["rounds"]
    assert 0 < short["us_p50"] <= short["us_p99"] <= short["us_max"]


def test_the_quick_bench_times_every_block_and_the_controller(tmp_path):
    assert main(["bench", "realtime", "--quick", "--quiet", "--out", str(tmp_path)]) == 0
    document = json.loads((tmp_path / "realtime.json").read_text())
    head = document["headline"]
    assert set(HEADLINE) <= set(head)
    assert head["steps"] >= 1000
    for block in ("gip_predict", "monitor", "held_monitor", "reaction", "controller"):
        assert 0 < head[f"{block}_us_p50"] <= head[f"{block}_us_p99"] <= head[f"{block}_us_max"]
    assert head["controller_us_p50"] > head["held_monitor_us_p50"] > head["monitor_us_p50"]   # runs both
    assert 0 < head["gip_predict_floor_us"] < head["gip_predict_us_p50"]
    for probe in ("floor", "controller"):                                     # the machine's spread
        assert head[f"jitter_probe_{probe}_p99_over_p50"] >= 1.0
    for block in ("feedforward_block", "monitor_block", "reaction_block"):         # the Drake blocks
        assert 0 < head[f"{block}_us_p50"] <= head[f"{block}_us_p99"]
    assert load_config(tmp_path / "realtime.config.yaml", RealtimeBenchConfig) == QUICK   # the config it ran
    assert document["config"]["steps"] == QUICK.steps
