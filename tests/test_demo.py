"""`robogp demo`: the command line, and the report it writes from real runs of both demos."""

import json
import re
from pathlib import Path

import pytest

from robogp.diagrams.cli import build_parser
from robogp.diagrams.demo.run import SECTIONS, DemoOptions, run_demo


def test_the_demo_command_line_defaults_to_quick_into_results():
    args = build_parser().parse_args(["demo"])
    assert (args.full, args.out, args.no_meshcat) == (False, Path("results"), False)
    args = build_parser().parse_args(["demo", "--full", "--out", "elsewhere", "--no-meshcat"])
    assert (args.full, args.out, args.no_meshcat) == (True, Path("elsewhere"), True)
    assert (args.robot, args.base_link) == (None, None)
    args = build_parser().parse_args(["demo", "--robot", "arm.urdf", "--base-link", "base"])
    assert (args.robot, args.base_link) == (Path("arm.urdf"), "base")
    with pytest.raises(SystemExit):
        build_parser().parse_args(["demo", "--seeds", "3"])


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
