"""Benchmark: the oracle's plan weighing the tilt on bilinear heights against the feet's.

Run: ``python bench/bench_feet_tilt.py --seed 5000 --maps 50 [--world known|orbital]
[--abundance 0.07] [--workers 2]``.

On each generated map of the orbital world (rocks on the truth, as ``benchmark --world
orbital`` makes it; ``--world known``: the map as it is), the yardstick plans on the truth
twice: once weighing the object's static
tilt on the map's bilinear heights (the benchmark's yardstick), once on the heights the robots'
spheres rest at on MuJoCo's heightfield (``testbed.terrain.contact``, the guidance's
``tilt_on_feet``). The plan tracker then drives each plan in MuJoCo. Printed: how each ends,
the simulated box's largest tilt against the plan's own static tilt, the plan's length, and
the planner's wall time (both in the same process, one after the other).
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor

from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episode
from testbed.planning.follow import PlanFollower, TimedPath
from testbed.results.benchmark import PLAN_SPEED_MPS
from testbed.results.yardstick import yardstick
from testbed.scenario.generate import generate, map_spec, orbital_world


def _one(args: tuple[int, float, float, str]) -> dict:
    seed, abundance, sensing, kind = args
    made = generate(seed, map_spec(seed, 100.0))
    world = orbital_world(made, abundance, sensing) if kind == "orbital" else made.world
    row: dict = {"map": world.scenario.name}
    for name, feet in (("bilinear", False), ("feet", True)):
        t0 = time.perf_counter()
        plan, _ = yardstick(world, on_feet=feet)
        wall = time.perf_counter() - t0
        if plan is None:
            row[name] = None
            continue
        m = episode_metrics(run_episode(world, PlanFollower([TimedPath.of(plan,
                                                                          PLAN_SPEED_MPS)])),
                            world)
        row[name] = {"success": m.success, "reason": m.reason,
                     "tilt_over": not m.within_tilt_limit,
                     "max_tilt_deg": max(m.max_abs_roll_deg, m.max_abs_pitch_deg),
                     "plan_tilt_deg": plan.max_tilt_deg, "length_m": plan.length_m,
                     "plan_wall_s": wall}
    return row


def main() -> None:
    """Print one line a map, then a Markdown table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=5000)
    p.add_argument("--maps", type=int, default=20)
    p.add_argument("--world", choices=("known", "orbital"), default="orbital")
    p.add_argument("--abundance", type=float, default=0.07)
    p.add_argument("--sensing", type=float, default=10.0)
    p.add_argument("--workers", type=int, default=1)
    a = p.parse_args()
    jobs = [(s, a.abundance, a.sensing, a.world) for s in range(a.seed, a.seed + a.maps)]
    with ProcessPoolExecutor(a.workers) as pool:
        rows = list(pool.map(_one, jobs))
    for r in rows:
        print(json.dumps(r))
    planned = [r for r in rows if r["bilinear"] is not None and r["feet"] is not None]
    print(f"\n{len(planned)} of {len(rows)} maps with a plan both ways "
          f"(seeds {a.seed}-{a.seed + a.maps - 1}, {a.world} world"
          f"{f', k = {a.abundance:g}' if a.world == 'orbital' else ''})\n")
    print("| tilt weighed on | success | tilt over | collision | plan tilt over limit, of "
          "the tilted | median plan s |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in ("bilinear", "feet"):
        got = [r[name] for r in planned]
        over = [g for g in got if g["tilt_over"]]
        knew = sum(g["plan_tilt_deg"] >= 3.0 for g in over)
        walls = sorted(g["plan_wall_s"] for g in got)
        print(f"| {name} | {sum(g['success'] for g in got)} | {len(over)} | "
              f"{sum(g['reason'] == 'collision' for g in got)} | {knew} of {len(over)} | "
              f"{walls[len(walls) // 2]:.1f} |")


if __name__ == "__main__":
    main()
