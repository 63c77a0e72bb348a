"""Shared fixtures: small scenario files written on the fly."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from testbed.scenario_toml import to_toml

REPO = Path(__file__).resolve().parents[1]
SCENARIO_DIR = REPO / "scenarios"
SCENARIO_FILES = sorted(SCENARIO_DIR.glob("*.toml"))
PAPER_SCENARIOS = ("train-1", "train-2", "test-1", "test-2", "test-3")
MOLA_DEM = REPO / "tests" / "data" / "MOLA_R_KOROLEV_TIGHTEST.tif"  # tests/data/README.md

FLAT: dict[str, Any] = {
    "name": "flat",
    "terrain": {"source": "features", "size_m": 30.0, "resolution_m": 0.5, "base": "flat"},
    "traversability": {"patch_half_width": 2, "max_slope_deg": 3.0},
    "team": {
        "initial": [[4, 6], [6, 6], [6, 4], [4, 4]],
        "target": [[21, 21], [21, 19], [19, 19], [19, 21]],
    },
    "limits": {"target_tolerance_m": 0.2, "collision_threshold_m": 1.0, "max_time_s": 60},
}


@pytest.fixture
def flat_doc() -> dict[str, Any]:
    """A deep copy of the flat 30 m test scenario, to edit."""
    return copy.deepcopy(FLAT)


@pytest.fixture
def write_scenario(tmp_path: Path):
    """Write a scenario document to a TOML file and return its path."""
    counter = {"n": 0}

    def write(doc: dict[str, Any], name: str | None = None) -> Path:
        counter["n"] += 1
        path = tmp_path / (name or f"scenario{counter['n']}.toml")
        path.write_text(to_toml(doc), encoding="utf-8")
        return path

    return write


def save_history(path: Path, n: int = 10, **override: Any) -> Path:
    """Write a history.npz of n samples of a still 4-robot team, with arrays overridden."""
    arrays = {"t": np.arange(n) * 0.1, "robot_pos": np.zeros((n, 4, 3)),
              "box_pos": np.zeros((n, 3)), "box_quat": np.tile([1.0, 0, 0, 0], (n, 1))}
    np.savez(path, **{**arrays, **override})
    return path
