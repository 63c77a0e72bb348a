"""Golden final positions of the shipped controller, and the check that compares against them."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from testbed.controller import Controller
from testbed.episode import run_episode
from testbed.metrics import episode_metrics
from testbed.scenario import load_scenario
from testbed.world import build_world

# Final positions must match the golden ones to within this distance [m]. MuJoCo and NumPy are
# deterministic on one machine and build, so the same controller reproduces its positions to
# ~1e-9 m; other CPUs, BLAS or library builds can round differently and the closed loop
# amplifies that a little. 2 cm is a tenth of the 0.2 m target tolerance: far above rounding
# noise, far below any change in behaviour worth noticing (tests/test_regression.py shows
# that a small change to the controller moves the team by more).
POSITION_TOL_M = 0.02


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def final_state(scenario_path: Path, controller: Controller) -> dict[str, Any]:
    """Run one MuJoCo episode and return what the goldens record."""
    world = build_world(load_scenario(scenario_path))
    result = run_episode(world, controller, "mujoco")
    m = episode_metrics(result, world)
    return {
        "scenario": world.scenario.name,
        "reason": m["reason"],
        "time_s": m["time_s"],
        "final_position_m": m["final_position_m"],
        "final_error_m": m["final_error_m"],
        "target_tolerance_m": world.scenario.limits.target_tolerance_m,
    }


def compare(state: dict[str, Any], golden: dict[str, Any], tol: float = POSITION_TOL_M
            ) -> list[str]:
    """Differences between an episode's final state and its golden record (empty if none)."""
    problems = []
    if state["reason"] != golden["reason"]:
        problems.append(f"{state['scenario']}: ended with {state['reason']!r}, golden "
                        f"{golden['reason']!r}")
    ours = np.asarray(state["final_position_m"])
    gold = np.asarray(golden["final_position_m"])
    if ours.shape != gold.shape:
        return [*problems, f"{state['scenario']}: {ours.shape[0]} robots, golden {gold.shape[0]}"]
    gap = np.linalg.norm(ours - gold, axis=1)
    for i in np.flatnonzero(gap > tol):
        problems.append(f"{state['scenario']}: robot {i + 1} ends {gap[i]:.4f} m from its "
                        f"golden position (tolerance {tol} m)")
    return problems


def load_goldens(path: Path) -> dict[str, Any]:
    """The golden file."""
    return json.loads(path.read_text())
