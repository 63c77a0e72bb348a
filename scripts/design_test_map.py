"""Search fBm seeds for a test map on which the paper's three test scenarios are non-trivial.

A candidate passes when, for each of test-1..3: every start and target is at least
``--clearance`` m from an obstacle and on ground flatter than ``--flat`` deg within 1.5 m (so
that the box starts and ends level), some robot's straight start-to-target segment comes within
the collision threshold of an obstacle, and a collision-free corridor exists for the team
(see testbed.reachability). Run: ``python scripts/design_test_map.py --seeds 0 200``.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from testbed.errors import TestbedError
from testbed.reachability import check_scenario_map
from testbed.scenario import FbmSpec, load_scenario
from testbed.world import build_world

SCENARIOS = ("test-1", "test-2", "test-3")


def max_slope_near(world, radius: float) -> float:  # noqa: ANN001
    """Largest slope in [deg] within radius of any start or target."""
    t = world.tmap
    ny, nx = t.slope_deg.shape
    y, x = np.meshgrid(np.arange(ny) * t.dy, np.arange(nx) * t.dx, indexing="ij")
    pts = np.concatenate([world.scenario.team.initial, world.scenario.team.target])
    near = np.zeros(t.slope_deg.shape, dtype=bool)
    for px, py in pts:
        near |= (x - px) ** 2 + (y - py) ** 2 <= radius**2
    return float(np.nanmax(t.slope_deg[near]))


def main() -> None:
    """Print the seeds that pass."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seeds", type=int, nargs=2, default=(0, 100))
    p.add_argument("--hurst", type=float, default=0.8)
    p.add_argument("--relief", type=float, default=8.0)
    p.add_argument("--cutoff", type=float, default=3.0)
    p.add_argument("--clearance", type=float, default=1.5)
    p.add_argument("--flat", type=float, default=2.0)
    a = p.parse_args()
    root = Path(__file__).resolve().parents[1] / "scenarios"
    base = [load_scenario(root / f"{n}.toml") for n in SCENARIOS]
    for seed in range(*a.seeds):
        fbm = FbmSpec(seed=seed, hurst=a.hurst, relief_m=a.relief, cutoff_m=a.cutoff)
        ok, notes, frac = True, [], 0.0
        for sc in base:
            terrain = dataclasses.replace(sc.terrain, fbm=fbm)
            try:
                world = build_world(dataclasses.replace(sc, terrain=terrain))
            except TestbedError as exc:
                ok, notes = False, [str(exc)[:60]]
                break
            frac = float(world.tmap.obstacles.mean())
            chk = check_scenario_map(world)
            slope = max_slope_near(world, 1.5)
            good = (chk.start_clearance_m >= a.clearance and chk.goal_clearance_m >= a.clearance
                    and slope <= a.flat
                    and chk.straight_line_blocked(sc.limits.collision_threshold_m)
                    and chk.corridor_exists)
            notes.append(f"{sc.name}: slope {slope:.1f} clr {chk.start_clearance_m:.1f}/"
                         f"{chk.goal_clearance_m:.1f} line {chk.straight_min_distance_m:.2f}"
                         f" corr {chk.corridor_exists}")
            ok &= good
        if ok:
            print(f"seed {seed}: PASS obstacles {100 * frac:.1f}% | " + " | ".join(notes),
                  flush=True)


if __name__ == "__main__":
    main()
