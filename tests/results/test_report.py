"""The one-command report: figures, summary rows and the paper check."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from testbed._io import prepare_out_dir
from testbed.control.files import load_controller
from testbed.results.paper import PAPER, paper_ratio
from testbed.results.report import meets_paper, write_report
from testbed.sim.world import load_world


def _report(controller_arg: str | None, out: Path, paths: list[Path]) -> Path:
    """The report as its command makes it (None: the shipped controller)."""
    controller, source = load_controller(controller_arg)
    worlds = [load_world(p) for p in paths]
    prepare_out_dir(out)
    return write_report(controller, source, worlds, paths, out, paper_scenarios=False)

FIGURES = ("trajectory.png", "positions.png", "obstacle_distance.png", "attitude.png")


def test_report_writes_figures_summary_and_metrics(write_scenario, flat_doc, tmp_path) -> None:
    flat_doc["terrain"]["features"] = [
        {"shape": "disc", "center": [12.0, 12.0], "radius": 1.5, "height_m": 2.0}]
    flat_doc["limits"]["max_time_s"] = 20
    path = write_scenario(flat_doc)
    out = tmp_path / "report"
    summary = _report(None, out, [path])  # the shipped controller and the APF
    assert (out / "terrain_flat.png").stat().st_size > 10_000
    for label in ("trained", "apf"):
        for fig in FIGURES:
            assert (out / "flat" / label / fig).stat().st_size > 10_000, fig
        assert (out / "flat" / label / "history.npz").is_file()
    text = summary.read_text()
    rows = [r for r in text.splitlines() if r.startswith("| flat |")]
    assert len(rows) == 4  # the controller, the APF baseline, the shortest paths (2)
    assert "shortest collision-free paths" in rows[2] and "rigid team" in rows[3]
    metrics = json.loads((out / "metrics.json").read_text())
    assert {"flat/trained", "flat/apf", "flat/shortest_ratio", "flat/team_ratio"} <= set(metrics)
    assert metrics["flat/apf"]["meets_paper"] is None  # not one of the paper's scenarios
    assert metrics["flat/shortest_ratio"] > 1.0  # the disc sits on the straight paths
    assert 0.9 < metrics["flat/team_ratio"] < 2.0  # a path exists
    assert "apf" in text and "versions:" in text


def test_report_says_how_failed_episodes_ended(write_scenario, flat_doc, tmp_path) -> None:
    """A limit too short to arrive: both controllers time out while still closing in."""
    flat_doc["limits"]["max_time_s"] = 4
    summary = _report(None, tmp_path / "report", [write_scenario(flat_doc)])
    text = summary.read_text()
    notes = [r for r in text.splitlines() if r.startswith("* flat, ")]
    assert len(notes) == 2 and all("timeout, slow at 4.0 s" in n for n in notes), notes
    assert text.count("no (timeout, slow)") == 2


def test_report_keeps_scenarios_of_the_same_name_apart(write_scenario, flat_doc,
                                                       tmp_path) -> None:
    flat_doc["limits"]["max_time_s"] = 2
    flat_doc["name"] = "Jezero ☄ 1"  # any folder name will do
    first = write_scenario(flat_doc)
    flat_doc["team"]["target"] = [[15, 15], [15, 13], [13, 13], [13, 15]]
    out = tmp_path / "report"
    summary = _report("apf", out, [first, write_scenario(flat_doc)])
    metrics = json.loads((out / "metrics.json").read_text())
    for folder in ("01-Jezero ☄ 1", "02-Jezero ☄ 1"):
        assert (out / folder / "apf" / "history.npz").is_file()
        assert f"{folder}/apf" in metrics
    assert metrics["01-Jezero ☄ 1/apf"] != metrics["02-Jezero ☄ 1/apf"]
    text = summary.read_text()
    assert "| 01-Jezero ☄ 1 | apf |" in text and "| 02-Jezero ☄ 1 | apf |" in text
    # the APF asked for is the baseline: run once, not also shown as a trained controller
    assert "trained" not in text and not any("trained" in k for k in metrics)
    assert not (out / "01-Jezero ☄ 1" / "trained").exists()


def _metrics(name: str, ratio: float, **kw) -> SimpleNamespace:
    """The fields of EpisodeMetrics that the verdict reads."""
    m = {"scenario": name, "success": True, "collided": False, "max_abs_roll_deg": 2.0,
         "max_abs_pitch_deg": 2.0, "path_ratio": ratio}
    m.update(kw)
    return SimpleNamespace(**m)


@pytest.mark.parametrize("name", sorted(PAPER))
def test_meets_paper_checks_every_condition(name: str) -> None:
    r = paper_ratio(name)
    assert meets_paper(_metrics(name, r), 3.0)
    assert not meets_paper(_metrics(name, r + 1e-3), 3.0)
    assert not meets_paper(_metrics(name, 1.0, success=False), 3.0)
    assert not meets_paper(_metrics(name, 1.0, collided=True), 3.0)
    assert not meets_paper(_metrics(name, 1.0, max_abs_pitch_deg=3.0), 3.0)
    assert meets_paper(_metrics("elsewhere", 1.0), 3.0) is None


def test_reference_row_has_every_column() -> None:
    from testbed.results.report import _HEADER, _paper_row, _reference_row

    columns = _HEADER.count("|")  # 15 columns
    assert columns == 16
    for ratio in (1.05, float("nan"), float("inf")):
        assert _reference_row("x", "shortest", ratio, 100.0, ">= 1").count("|") == columns
    assert _paper_row("test-1").count("|") == columns
