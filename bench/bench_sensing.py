"""Benchmark: the sensing's exact nearest-point look-up against the old nearest-centre one.

Run: ``python bench/bench_sensing.py [--batch 1 16 128] [--seconds 2]``. On train-1 and
train-2 (alternating through the batch), four robots per episode at seeded random places:
`ClearanceField.sense` (the nearest point of an obstacle cell or of the map's edge, exact:
what the robots sense and the collision rule reads) and `NearestObstacleBatch.query` (the
nearest cell centre from a distance transform, O(1), what they sensed before), timed side by
side, alternating, best of three rounds, in microseconds per episode and control step.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from testbed._repo import scenarios_dir
from testbed.sim.world import load_world
from testbed.terrain.clearance import ClearanceField
from testbed.terrain.nearest import NearestObstacleBatch


def _per_call(fn, seconds: float) -> float:
    """Best of three rounds of about ``seconds`` each: seconds per call."""
    fn()
    best = float("inf")
    for _ in range(3):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / 3:
            fn()
            n += 1
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    """Print a Markdown table."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--batch", type=int, nargs="+", default=[1, 16, 128])
    p.add_argument("--seconds", type=float, default=2.0)
    a = p.parse_args()
    maps = [load_world(scenarios_dir() / f"{n}.toml") for n in ("train-1", "train-2")]
    print("| episodes | exact nearest point [us / episode-step] | nearest centre (old) "
          "[us / episode-step] | exact / old |")
    print("| --- | --- | --- | --- |")
    for b in a.batch:
        worlds = [maps[i % 2] for i in range(b)]
        xy = np.random.default_rng(0).uniform(2.0, 48.0, size=(b, 4, 2))
        exact = ClearanceField([w.tmap for w in worlds])
        old = NearestObstacleBatch([w.nearest for w in worlds])
        t_exact = _per_call(lambda: exact.sense(xy), a.seconds) / b * 1e6  # noqa: B023
        t_old = _per_call(lambda: old.query(xy), a.seconds) / b * 1e6  # noqa: B023
        print(f"| {b} | {t_exact:.1f} | {t_old:.1f} | {t_exact / t_old:.2f} |")


if __name__ == "__main__":
    main()
