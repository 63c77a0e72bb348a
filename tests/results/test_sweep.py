"""The sweep: success counts, Wilson intervals and its files."""

from __future__ import annotations

import json
import math

import pytest

from testbed.control.files import load_controller
from testbed.results.sweep import success_interval, sweep
from testbed.scenario.spec import GeneratorSpec
from testbed.sweep import main

# relief is peak to peak over the map: a smaller map needs less for the same slopes
SMALL = GeneratorSpec(size_m=40.0, relief_m=0.6, min_distance_m=20.0, margin_m=5.0,
                      max_time_s=60.0)


def test_wilson_interval_matches_the_formula() -> None:
    k, n, z = 8, 10, 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    low, high = success_interval(k, n)
    assert low == pytest.approx(centre - half, abs=1e-9)
    assert high == pytest.approx(centre + half, abs=1e-9)
    assert success_interval(0, 0) == (0.0, 1.0)


def test_sweep_counts_and_writes(tmp_path) -> None:
    controller, source = load_controller(None)  # the shipped controller
    summary = sweep(controller, source, 3, 10, "kinematic", tmp_path, SMALL)
    doc = json.loads((tmp_path / "sweep.json").read_text())
    assert [r["seed"] for r in doc["episodes"]["apf"]] == [10, 11, 12]
    assert [s["controller"] for s in summary["results"]][1] == "apf"
    for s, label in zip(summary["results"], ("trained", "apf"), strict=True):
        assert s["episodes"] == 3 and sum(s["reasons"].values()) == 3
        assert sum(s["timeout_kinds"].values()) == s["reasons"].get("timeout", 0)
        assert s["successes"] == sum(r["success"] for r in doc["episodes"][label])
        low, high = s["success_ci95"]
        assert low <= s["success_rate"] <= high
    assert "| apf |" in (tmp_path / "summary.md").read_text()


def test_sweep_of_the_baseline_runs_it_once(tmp_path) -> None:
    summary = sweep(*load_controller("apf"), 2, 10, "kinematic", tmp_path, SMALL)
    doc = json.loads((tmp_path / "sweep.json").read_text())
    assert list(doc["episodes"]) == ["apf"] and len(summary["results"]) == 1


def test_sweep_cli_rejects_zero_maps(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--maps", "0", "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--maps" in err[0]
