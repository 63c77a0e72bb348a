"""Search fBm seeds for a map on which the given paper scenarios are non-trivial yet solvable.

The seed replaces the fBm of an "fbm" terrain, or the fBm base of a "features" terrain. A
candidate passes when, for each scenario (by default test-1..3, which share one map):

* every start and target is at least ``--clearance`` m from an obstacle, on ground flatter
  than ``--flat`` deg within 1.5 m (so that the box starts and ends level);
* some robot's straight start-to-target segment comes within the collision threshold of an
  obstacle, yet a collision-free corridor exists for the team (see testbed.reachability);
* the paper's result is possible: the shortest collision-free paths
  (testbed.reachability.geodesic_lengths) total at most 1 + ``--optimal-share`` x (paper ratio
  - 1) times the straight-line sum, so the optimum leaves a reactive controller some room
  below the path the paper reports;
* obstacles cover at least ``--min-obstacles`` of the map.

Run: ``python scripts/design_map.py --seeds 0 200``.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from testbed.errors import TestbedError
from testbed.paper import paper_ratio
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
    p.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    p.add_argument("--seeds", type=int, nargs=2, default=(0, 100))
    p.add_argument("--hurst", type=float, default=0.9)
    p.add_argument("--relief", type=float, default=1.4)
    p.add_argument("--cutoff", type=float, default=8.0)
    p.add_argument("--clearance", type=float, default=1.5)
    p.add_argument("--flat", type=float, default=2.0)
    p.add_argument("--optimal-share", type=float, default=0.5)
    p.add_argument("--verbose", action="store_true")
    p.add_argument("--min-obstacles", type=float, default=0.10)
    a = p.parse_args()
    root = Path(__file__).resolve().parents[1] / "scenarios"
    base = [load_scenario(root / f"{n}.toml") for n in a.scenarios]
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
            bound = 1.0 + a.optimal_share * (paper_ratio(sc.name) - 1.0)
            good = (frac >= a.min_obstacles and chk.shortest_ratio <= bound
                    and chk.start_clearance_m >= a.clearance and chk.goal_clearance_m >= a.clearance
                    and slope <= a.flat
                    and chk.straight_line_blocked(sc.limits.collision_threshold_m)
                    and chk.corridor_exists)
            notes.append(f"{sc.name}: slope {slope:.1f} clr {chk.start_clearance_m:.1f}/"
                         f"{chk.goal_clearance_m:.1f} line {chk.straight_min_distance_m:.2f}"
                         f" corr {chk.corridor_exists} best {chk.shortest_ratio:.3f}"
                         f" (<= {bound:.3f})")
            ok &= good
            if not ok and not a.verbose:
                break
        if ok or a.verbose:
            verdict = "PASS" if ok else "fail"
            print(f"seed {seed}: {verdict} obstacles {100 * frac:.1f}% | " + " | ".join(notes),
                  flush=True)


if __name__ == "__main__":
    main()
