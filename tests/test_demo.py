"""`robogp demo`: the command line, and the report it writes from real runs of both demos."""

import json
import re
import shutil
from pathlib import Path

import pytest

from robogp.diagrams.benches.harness import load_config
from robogp.diagrams.cli import build_parser
from robogp.diagrams.demo.cartpole import CartPoleDemoConfig
from robogp.diagrams.demo.config import RobotDemoConfig
from robogp.diagrams.demo.run import QUICK_CONFIG, SECTIONS, DemoConfig, DemoOptions, load_demo_config, run_demo


def test_the_demo_command_line_defaults_to_quick_into_results():
    args = build_parser().parse_args(["demo"])
    assert (args.full, args.config, args.out, args.no_meshcat, args.quiet) == (False, None, Path("results"), False,
                                                                               False)
    args = build_parser().parse_args(["demo", "--full", "--out", "elsewhere", "--no-meshcat", "--quiet"])
    assert (args.full, args.out, args.no_meshcat, args.quiet) == (True, Path("elsewhere"), True, True)
    assert (args.robot, args.base_link) == (None, None)
    args = build_parser().parse_args(["demo", "--robot", "arm.urdf", "--base-link", "base", "--config", "c.yaml"])
    assert (args.robot, args.base_link, args.config) == (Path("arm.urdf"), "base", Path("c.yaml"))
    for wrong in (["--seeds", "3"], ["--quick", "--full"], ["--full", "--config", "c.yaml"]):
        with pytest.raises(SystemExit):
            build_parser().parse_args(["demo", *wrong])


def test_the_shipped_quick_config_is_the_quick_demo():
    assert QUICK_CONFIG.is_file()
    assert load_demo_config(QUICK_CONFIG) == DemoConfig(RobotDemoConfig(quick=True), CartPoleDemoConfig(quick=True))


def test_a_config_file_takes_the_quick_or_full_values_for_what_it_omits(tmp_path):
    path = tmp_path / "demo.yaml"
    path.write_text("arm:\n  quick: true\n  seed: 3\n  hold_time: 3.0\n  kinematics: {targets: 1}\n"
                    "cartpole:\n  runs: 2\n")
    config = load_demo_config(path)
    quick = RobotDemoConfig(quick=True, seed=3)
    assert config.arm.hold_time == 3.0 and config.arm.gp_max_iter == quick.gp_max_iter
    assert config.arm.kinematics.targets == 1 and config.arm.kinematics.seed == 3
    assert config.arm.kinematics.camera_width == quick.kinematics.camera_width
    assert (config.cartpole.runs, config.cartpole.quick) == (2, False)
    path.write_text("arm:\n  hold_time: 3.0\n")
    assert load_demo_config(path).arm == RobotDemoConfig(hold_time=3.0)


@pytest.mark.parametrize("text, message", [("arm:\n  reflex: bogus\n", "RobotDemoConfig.reflex"),
                                           ("arm:\n  reflx: hold\n", "reflx"),
                                           ("cartpole: {runs: two}\n", "demo.yaml")])
def test_a_bad_config_file_is_a_clear_value_error(tmp_path, text, message):
    path = tmp_path / "demo.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        load_demo_config(path)
    with pytest.raises(ValueError, match="no such file"):
        load_demo_config(tmp_path / "missing.yaml")


def test_the_demo_writes_the_config_it_ran_and_it_loads_back(demo_document, tiny_ur10_demo_config):
    _, out = demo_document
    ran = DemoConfig(tiny_ur10_demo_config, CartPoleDemoConfig(quick=True))
    assert load_demo_config(out / "demo.config.yaml") == ran
    assert load_config(out / "demo.config.yaml", DemoConfig) == ran


def test_the_demo_shows_its_stages_and_ends_with_the_headline(demo_run):
    document, out, stdout, stderr = demo_run
    stages = ["ur10: camera frames", "ur10: training", "ur10: way-points", "ur10: targets", "ur10: push",
              "cart-pole: swing-ups"]
    where = [stderr.find(stage) for stage in stages]
    assert -1 not in where and where == sorted(where), stderr[-2000:]
    assert "100%" in stderr
    rows = dict(re.findall(r"^(\S.*?)  +(\S.*)$", stdout, re.MULTILINE))
    assert rows["robot"] == "ur10, 6 joints (0 prismatic)" and rows["structure"] == "identified, matches the file"
    assert rows["report"] == str(out / "report.md")
    assert rows["cart-pole"].startswith(f"{document['results']['cartpole']['successes']} / 3 swing-ups")
    assert f"{1000 * document['headline']['fk_rmse_position_m']:.1f} mm" == rows["FK position RMSE"]
    lines = stdout.strip().splitlines()
    assert len({line.index(value) for line, value in zip(lines, rows.values())}) == 1, stdout    # aligned


def assert_report_filled(out: Path) -> str:
    """Every section of out/report.md has content, every linked file exists, no missing number."""
    report = (out / "report.md").read_text()
    for title, _ in SECTIONS:
        body = report.split(f"## {title}\n", 1)[1].split("\n## ", 1)[0]
        assert body.strip(), f"section {title!r} is empty"
    for link in re.findall(r"\]\(([^)]+)\)", report):
        assert (out / link).is_file(), f"the report links {link}, which was not written"
    assert not re.search(r"\b(None|nan)\b", report), report
    return report


def test_the_report_fills_every_section_from_the_two_demos(demo_document):
    document, out = demo_document
    assert set(document["results"]) == {"ur10", "cartpole"}
    assert json.loads((out / "demo.json").read_text())["results"]["ur10"]["structure"]["matches_truth"]
    report = assert_report_filled(out)
    assert "matches the ur10" in report and "False positives" in report
    headline = document["headline"]
    assert document["robot"] == "ur10" and headline["joints"] == 6 and headline["prismatic_joints"] == 0
    assert headline["structure_correct"] and headline["push_detected"]
    assert headline["tracking_rmse_gip_pd"] < headline["tracking_rmse_pd"]
    assert {"fk_rmse_position_m", "controller_error_m", "push_delay_ms", "false_positives", "collision_free_s",
            "wall_s", "training_s", "push_held_fraction", "reaction_switched", "reaction_rest_ms"} <= set(headline)
    assert "switched to its reflex" in report


@pytest.mark.slow
def test_a_quiet_demo_prints_nothing(demo_document, tiny_ur10_demo_config, tmp_path, capsys, one_torch_thread):
    """The session's run again (its trained models copied, so that only the simulations run), quiet."""
    _, out = demo_document
    for models in out.glob("*_demo_models"):
        shutil.copytree(models, tmp_path / models.name)
    capsys.readouterr()
    report = run_demo(DemoOptions(quick=True, out=tmp_path, meshcat=False, arm=tiny_ur10_demo_config, quiet=True))
    assert capsys.readouterr() == ("", "")
    assert json.loads((report.parent / "demo.json").read_text())["results"]["ur10"]["models_loaded"]


@pytest.mark.slow
def test_the_quick_demo_writes_the_report(tmp_path, one_torch_thread):
    assert_report_filled(run_demo(DemoOptions(quick=True, out=tmp_path)).parent)


@pytest.mark.slow
def test_the_demo_on_a_robot_from_its_file_writes_its_headline(tmp_path, one_torch_thread, tiny_ur10_demo_config):
    """`robogp demo --robot stanford5.urdf`: the same pipeline on the shipped RRPRR arm, no cart-pole."""
    from robogp.models.robots import robot_description
    report = run_demo(DemoOptions(quick=True, out=tmp_path, meshcat=False, arm=tiny_ur10_demo_config,
                                  robot=robot_description("stanford5")))
    document = json.loads((report.parent / "demo.json").read_text())
    assert set(document["results"]) == {"stanford5"} and document["robot"] == "stanford5"
    headline = document["headline"]
    assert (headline["joints"], headline["prismatic_joints"]) == (5, 1)
    assert headline["structure_correct"], document["results"]["stanford5"]["structure"]
    assert headline["push_detected"] and headline["tracking_rmse_gip_pd"] < headline["tracking_rmse_pd"]
    assert "Cart-pole" not in report.read_text()
