"""Helpers the tests share: repository paths, a small scenario document, stand-in controllers."""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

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


def bench_module(name: str):  # noqa: ANN201 - a script of bench/, as a module
    """``bench/NAME.py`` loaded as a module (the scripts are not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, REPO / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def flat() -> dict[str, Any]:
    """A deep copy of the flat 30 m test scenario, to edit."""
    return copy.deepcopy(FLAT)


def unmapped(feature: dict[str, Any]) -> dict[str, Any]:
    """The flat map with one feature on the ground that its prior lacks, the team driving
    20 m east along y = 15 and sensing 8 m (a scenario document)."""
    doc = flat()
    doc["team"] = {"initial": [[4, 16], [6, 16], [6, 14], [4, 14]],
                   "target": [[24, 16], [26, 16], [26, 14], [24, 14]]}
    doc["prior"] = dict(doc["terrain"])
    doc["terrain"] = {**doc["terrain"], "features": [feature]}
    doc["sensing"] = {"range_m": 8.0}
    return doc


def save_history(path: Path, n: int = 10, **override: Any) -> Path:
    """Write a history.npz of n samples of a still 4-robot team, with arrays overridden."""
    arrays = {"t": np.arange(n) * 0.1, "robot_pos": np.zeros((n, 4, 3)),
              "box_pos": np.zeros((n, 3)), "box_quat": np.tile([1.0, 0, 0, 0], (n, 1))}
    np.savez(path, **{**arrays, **override})
    return path


@dataclass(frozen=True)
class FixedCommands:
    """Every robot gets a fixed world-frame command (B, N, 2) or (N, 2)."""

    commands: np.ndarray
    name: str = "fixed"

    def __call__(self, obs: Any) -> np.ndarray:
        return np.broadcast_to(self.commands, obs.position.shape).copy()


def one_line(capsys: Any, code: int, *fragments: str) -> str:
    """The single stderr line of a CLI that exited with status 2, containing every fragment."""
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, err
    assert len(err) == 1, err
    for fragment in fragments:
        assert fragment in err[0], err[0]
    return err[0]


def plain_clearance(tmap, pts: np.ndarray, edge: bool = True) -> np.ndarray:  # noqa: ANN001
    """Distance of each of (P, 2) points to every obstacle cell's rectangle of a
    traversability map and (with ``edge``) to the outside of the map, whose edge runs through
    the outermost cell centres, point by point (the reference for `ClearanceField`)."""
    ny, nx = tmap.traversable.shape
    dx, dy = tmap.dx, tmap.dy
    rows, cols = np.nonzero(~tmap.traversable)
    cx, cy = cols * dx, rows * dy
    out = []
    for x, y in np.asarray(pts, dtype=float).reshape(-1, 2):
        ex = np.maximum(np.abs(x - cx) - dx / 2, 0.0)
        ey = np.maximum(np.abs(y - cy) - dy / 2, 0.0)
        d_obs = np.hypot(ex, ey).min() if len(cx) else np.inf
        d_edge = max(min(x, (nx - 1) * dx - x, y, (ny - 1) * dy - y), 0.0) if edge else np.inf
        out.append(min(d_obs, d_edge))
    return np.array(out)
