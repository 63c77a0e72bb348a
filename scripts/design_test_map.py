"""Size the features of the paper's test map so each test scenario's rigid detour is in band.

The test map (one map, shared by test-1..3, as in the paper) is an artificial map: a gently
rolling fBm base (seed 6, H 0.9, relief 1.1 m; the first seed of 0..8 on which every test
scenario's rigid-team plan is within 0.5% of the straight lines and every start and target
is clear and level) and three raised features, one across each scenario's straight line, away
from the other two lines:

* test-1: a wall 3 m thick, perpendicular to the line 55 m from the start; its length is sized;
* test-2: a disc on the line 24 m from the start; its radius is sized;
* test-3: a disc of 1 m radius at the line's midpoint, moved off the line to its left; the
  offset is sized (at 0 offset even the smallest disc detours more than the band allows).

Each size is found by bisection on the rigid team's lattice-plan detour
(`testbed.results.yardstick.rigid_ratio`: every robot more than the collision threshold from
obstacles and the map's edge, the turn included), aiming at about the middle of the band of
the criterion (0.4-0.9 times the paper's detour). No controller takes part. The sizes the scenario
files hold were picked from the bisection's trace and rounded (22.0 m, 2.75 m, 0.7 m);
``python scripts/design_map.py --rigid-band 0.4 0.9
--hurst 0.9 --relief 1.1 --flat 2.5 --min-obstacles 0.05 --seeds 6 7`` then checks the files.

Run: ``python scripts/design_test_map.py`` (about 4 minutes).
"""

from __future__ import annotations

import dataclasses

from testbed._cli import ArgParser, int_at_least, run_cli
from testbed._repo import scenarios_dir
from testbed.results.paper import paper_ratio
from testbed.results.yardstick import rigid_ratio
from testbed.scenario.load import load_scenario
from testbed.scenario.spec import FbmSpec, Feature
from testbed.sim.world import build_world

BASE = FbmSpec(seed=6, hurst=0.9, relief_m=1.1, cutoff_m=8.0)
# the ratios aimed at: about the middle of each band (1 + 0.4..0.9 times the paper's detour)
AIM = {"test-1": 1.15, "test-2": 1.022, "test-3": 1.012}


def feature(name: str, size: float) -> Feature:
    """The feature across one scenario's straight line, of the given size."""
    if name == "test-1":  # a wall across the line (15, 10) -> (30, 80), 55 m from the start
        return Feature("rect", (26.5, 63.8), 3.0, size_m=(size, 3.0), yaw_deg=-12.1,
                       flank_m=2.0)
    if name == "test-2":  # a disc on the line (70, 90) -> (15, 5), 24 m from the start
        return Feature("disc", (56.96, 69.85), 3.0, radius_m=size, flank_m=2.0)
    # a disc at the midpoint of (10, 40) -> (90, 30), moved off the line along its normal
    return Feature("disc", (50.0 + 0.124 * size, 35.0 + 0.9923 * size), 3.0, radius_m=1.0,
                   flank_m=2.0)


def detour_ratio(name: str, features: tuple[Feature, ...]) -> float:
    """The rigid team's plan over the straight lines, on the base with these features."""
    sc = load_scenario(scenarios_dir() / f"{name}.toml")
    terrain = dataclasses.replace(sc.terrain, source="features", fbm=BASE, features=features)
    return rigid_ratio(build_world(dataclasses.replace(sc, terrain=terrain)))


def size(name: str, lo: float, hi: float, grows: bool, steps: int = 6) -> float:
    """Bisect the feature's size for the aimed detour (``grows``: the detour grows with it)."""
    aim = AIM[name]
    for _ in range(steps):
        mid = (lo + hi) / 2
        ratio = detour_ratio(name, (feature(name, mid),))
        print(f"{name}: size {mid:.3f} -> {ratio:.4f} (aim {aim:.4f}, paper "
              f"{paper_ratio(name):.3f})", flush=True)
        if (ratio < aim) == grows:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


def main(argv: list[str] | None = None) -> int:
    """Print the bisection and the brackets it ends with."""
    p = ArgParser(prog="scripts/design_test_map.py", description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int_at_least(1), default=6, help="bisection steps")
    a = p.parse_args(argv)

    def body() -> int:
        sizes = {"test-1": size("test-1", 6.0, 40.0, True, a.steps),
                 "test-2": size("test-2", 0.2, 8.0, True, a.steps),
                 "test-3": size("test-3", 0.0, 6.0, False, a.steps)}
        print("sizes (the last brackets' middles):", {k: round(v, 3) for k, v in sizes.items()})
        return 0

    return run_cli(body)


if __name__ == "__main__":
    raise SystemExit(main())
