"""Benchmark: the guided plan on the benchmark's maps, part by part, and the plan store.

Run: ``python bench/bench_planner.py [--maps 5] [--seed 5000] [--size 100]``.

For each generated map (`testbed.scenario.generate.map_spec`, the benchmark's seeds): the
guided plan of the default `Guidance` (a 1 m, 32-heading lattice with the 0.5 m band), timed
in its parts: the clearance raster, the lattice graph, the search and straightening; then
the same plan read back from a plan store (`testbed.planning.store`), which must be the plan
computed, bit for bit.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import fields

import numpy as np

from testbed.planning import guide, store
from testbed.planning.guide import Guidance, guide_plan
from testbed.scenario.generate import generate, map_spec


def main() -> None:
    """Print a Markdown table."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--maps", type=int, default=5)
    p.add_argument("--seed", type=int, default=5000)
    p.add_argument("--size", type=float, default=100.0, help="map side [m]")
    a = p.parse_args()
    g = Guidance()
    print("| map | lattice nodes | edges | raster [s] | graph [s] | search and straighten [s] "
          "| plan [s] | from the store [ms] |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    totals = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(a.seed, a.seed + a.maps):
            world = generate(seed, map_spec(seed, a.size)).world
            thr = world.scenario.limits.collision_threshold_m
            t0 = time.perf_counter()
            planner = guide.world_planner(world, thr, g.spacing_m, g.headings, g.margin_m,
                                          g.margin_weight, g.tilt_margin_deg, g.tilt_weight)
            t1 = time.perf_counter()
            graph = planner.graph()
            t2 = time.perf_counter()
            plan = planner.plan(world.layout.start, world.layout.goal)
            t3 = time.perf_counter()
            os.environ[store.ENV] = tmp
            try:
                guide._PLANS.clear()
                stored = guide_plan(world, g)  # computed again, and stored
                guide._PLANS.clear()
                t4 = time.perf_counter()
                again = guide_plan(world, g)
                t5 = time.perf_counter()
            finally:
                del os.environ[store.ENV]
            for got in (stored, again):
                assert (got is None) == (plan is None)
                if plan is not None:
                    for f in fields(plan):
                        assert np.array_equal(getattr(got, f.name), getattr(plan, f.name),
                                              equal_nan=True)
            totals.append(t3 - t0)
            print(f"| gen-{seed} | {planner.nx * planner.ny * planner.headings:,} | "
                  f"{graph.nnz:,} | {t1 - t0:.2f} | {t2 - t1:.2f} | {t3 - t2:.2f} | "
                  f"{t3 - t0:.2f} | {1e3 * (t5 - t4):.1f} |")
    print(f"\nplan: median {np.median(totals):.2f} s over {len(totals)} maps")


if __name__ == "__main__":
    main()
