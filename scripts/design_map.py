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

With ``--rigid-band LO HI`` (the criterion the test map was chosen by) the bound on the
per-robot shortest paths is replaced by one on the rigid team's: the shortest collision-free
motion of the whole team (`testbed.planning.lattice`, every robot more than the collision
threshold from obstacles and the map's edge, the turn from start to target yaw included)
must detour between LO and HI times the paper's detour (ratio - 1) in every scenario. No
controller takes part.

Run: ``python scripts/design_map.py --seeds 0 200``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from testbed._cli import (
    ArgParser,
    finite_float,
    int_at_least,
    positive_float,
    run_cli,
    scenario_argument,
)
from testbed.errors import TestbedError
from testbed.results.paper import PAPER, paper_ratio
from testbed.results.yardstick import rigid_ratio
from testbed.scenario.load import load_scenario
from testbed.scenario.reachability import check_scenario_map
from testbed.scenario.spec import FbmSpec
from testbed.sim.world import build_world

SCENARIOS = ("test-1", "test-2", "test-3")


def max_slope_near(world, radius: float) -> float:
    """Largest slope in [deg] within radius of any start or target."""
    t = world.tmap
    ny, nx = t.slope_deg.shape
    y, x = np.meshgrid(np.arange(ny) * t.dy, np.arange(nx) * t.dx, indexing="ij")
    pts = np.concatenate([world.scenario.team.initial, world.scenario.team.target])
    near = np.zeros(t.slope_deg.shape, dtype=bool)
    for px, py in pts:
        near |= (x - px) ** 2 + (y - py) ** 2 <= radius**2
    return float(np.nanmax(t.slope_deg[near]))


def _share(text: str) -> float:
    value = finite_float(text)
    if not 0.0 <= value <= 1.0:
        raise ValueError(text)
    return value


_share.__name__ = "share in [0, 1]"


def main(argv: list[str] | None = None) -> int:
    """Print the seeds that pass."""
    p = ArgParser(prog="scripts/design_map.py", description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", default=list(SCENARIOS),
                   help="scenario files, or names in scenarios/ (default: test-1..3)")
    p.add_argument("--seeds", type=int_at_least(0), nargs=2, default=(0, 100),
                   metavar=("FIRST", "END"), help="seeds FIRST..END-1")
    p.add_argument("--hurst", type=finite_float, default=0.9, help="in (0, 1)")
    p.add_argument("--relief", type=finite_float, default=1.4, help="peak to peak [m], >= 0")
    p.add_argument("--cutoff", type=finite_float, default=8.0, help="[m], >= 0")
    p.add_argument("--clearance", type=finite_float, default=1.5, help="[m], >= 0")
    p.add_argument("--flat", type=positive_float, default=2.0, help="[deg]")
    p.add_argument("--optimal-share", type=_share, default=0.5, help="in [0, 1]")
    p.add_argument("--verbose", action="store_true")
    p.add_argument("--min-obstacles", type=_share, default=0.10, help="in [0, 1]")
    p.add_argument("--rigid-band", type=finite_float, nargs=2, default=None,
                   metavar=("LO", "HI"), help="the rigid team's shortest detour must lie in "
                   "LO..HI times the paper's (replaces --optimal-share)")
    a = p.parse_args(argv)
    if not 0.0 < a.hurst < 1.0 or min(a.relief, a.cutoff, a.clearance) < 0:
        p.error("need 0 < --hurst < 1 and --relief, --cutoff and --clearance >= 0")
    if a.seeds[1] <= a.seeds[0]:
        p.error(f"--seeds {a.seeds[0]} {a.seeds[1]} is an empty range (END is excluded)")

    def body() -> int:
        base = [load_scenario(scenario_argument(n)) for n in a.scenarios]
        for sc in base:  # only the paper's scenarios have a ratio to compare with
            if sc.name not in PAPER:
                raise TestbedError(f"{sc.name}: not one of the paper's scenarios "
                                   f"({', '.join(PAPER)})")
        for seed in range(*a.seeds):
            _check_seed(seed, base, a)
        return 0

    return run_cli(body)


def _check_seed(seed: int, base: list, a) -> None:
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
        detour = paper_ratio(sc.name) - 1.0
        # the per-robot paths' bound only without the rigid band: their grid lengths run up
        # to 1.3% long, more than the band of a short detour is wide
        bound = math.inf if a.rigid_band else 1.0 + a.optimal_share * detour
        good = (frac >= a.min_obstacles and chk.shortest_ratio <= bound
                and chk.start_clearance_m >= a.clearance and chk.goal_clearance_m >= a.clearance
                and slope <= a.flat
                and chk.straight_line_blocked(sc.limits.collision_threshold_m)
                and chk.corridor_exists)
        note = (f"{sc.name}: slope {slope:.1f} clr {chk.start_clearance_m:.1f}/"
                f"{chk.goal_clearance_m:.1f} line {chk.straight_min_distance_m:.2f}"
                f" corr {chk.corridor_exists} best {chk.shortest_ratio:.3f}")
        if a.rigid_band and good:  # the planner only where the cheap checks pass
            rigid = rigid_ratio(world)
            lo, hi = (1.0 + b * detour for b in a.rigid_band)
            good = lo <= rigid <= hi
            note += f" rigid {rigid:.4f} (in {lo:.4f}..{hi:.4f})"
        elif not a.rigid_band:
            note += f" (<= {bound:.3f})"
        notes.append(note)
        ok &= good
        if not ok and not a.verbose:
            break
    if ok or a.verbose:
        verdict = "PASS" if ok else "fail"
        print(f"seed {seed}: {verdict} obstacles {100 * frac:.1f}% | " + " | ".join(notes),
              flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
