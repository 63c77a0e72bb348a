"""Benchmark: how a control step and an episode grow with the team size and the map size.

Run: ``python bench/bench_scaling.py [--robots 4 8 16 32] [--maps 100 300 1000]
[--dem-cells 25000000] [--seconds 20]``.

* Team size: N robots on a square box of side N / 2 m, N / 4 to a side, 2 m apart (N = 4: the
  paper's 2 m square), on a flat 100 m map, driven by the shipped reactive GFS for
  ``--seconds`` of simulated time in MuJoCo (one episode, no planner). Per control step: the
  whole step and the bare ``mj_step`` calls (the recorded commands replayed into fresh MjData).
* Map size: the four-robot team on fBm maps of the given sides at 0.5 m, and on an elevation
  file of ``--dem-cells`` cells (a ``.npy`` of fBm at 0.5 m): the one-off analysis (terrain,
  traversability, the world and the clearance field), then one episode's control step (its
  own clearance field's build, timed in the analysis, taken out).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_episode import bare_step_time  # noqa: E402
from testbed.control.files import load_controller, reactive_controller_path  # noqa: E402
from testbed.episodes.runner import run_episodes  # noqa: E402
from testbed.scenario.load import parse_scenario  # noqa: E402
from testbed.sim.layout import Pose2D  # noqa: E402
from testbed.sim.world import build_world  # noqa: E402


def team(n: int) -> np.ndarray:
    """(n, 2) attach points: n / 4 per side of a square of side n / 2 m, from each corner."""
    per, half = n // 4, n / 4
    side = np.arange(per) * (2 * half / per) - half
    return np.concatenate([np.stack([side, np.full(per, half)], 1),            # north, east
                           np.stack([np.full(per, half), -side], 1),           # east, south
                           np.stack([-side, np.full(per, -half)], 1),          # south, west
                           np.stack([np.full(per, -half), side], 1)])          # west, north


def scenario(terrain: dict, attach: np.ndarray, size_m: float, seconds: float,
             base: Path) -> dict:
    """A task across the map's diagonal (too far to finish in ``seconds``)."""
    half = float(np.abs(attach).max())
    start = Pose2D(0.1 * size_m + half, 0.1 * size_m + half, 0.0)
    goal = Pose2D(0.9 * size_m - half, 0.9 * size_m - half, 0.0)
    return parse_scenario({
        "name": "scaling", "terrain": terrain,
        "traversability": {"patch_half_width": 2, "max_slope_deg": 3.0},
        "object": {"size_m": [2 * half, 2 * half, 0.3]},
        "team": {"initial": start.apply(attach).tolist(), "target": goal.apply(attach).tolist(),
                 "attach": attach.tolist()},
        "limits": {"target_tolerance_m": 0.2, "collision_threshold_m": 1.0,
                   "max_time_s": seconds}}, base)


def measure(sc, ctrl) -> dict:  # noqa: ANN001
    """Analysis, then one episode: wall per control step, bare mj_step per control step."""
    t0 = time.perf_counter()
    world = build_world(sc)
    world.model  # noqa: B018 - compile, with the analysis
    from testbed.terrain.clearance import ClearanceField

    t1 = time.perf_counter()
    ClearanceField([world.tmap])  # the sensing's one-off KD-tree (each episode builds its own)
    field_s = time.perf_counter() - t1
    analysis = time.perf_counter() - t0
    t0 = time.perf_counter()
    (result,) = run_episodes([world], ctrl, "mujoco")
    wall = time.perf_counter() - t0 - field_s  # the steps, without that one-off build
    steps = len(result.t)
    bare = bare_step_time(world, result.commands)
    return {"cells": world.tmap.traversable.size, "analysis_s": analysis,
            "step_us": 1e6 * wall / steps, "mj_us": 1e6 * bare / steps, "episode_s": wall,
            "reason": result.reason}


def main() -> None:
    """Print two Markdown tables."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--robots", type=int, nargs="*", default=[4, 8, 16, 32])
    p.add_argument("--maps", type=float, nargs="*", default=[100.0, 300.0, 1000.0])
    p.add_argument("--dem-cells", type=int, default=25_000_000, help="0: none")
    p.add_argument("--seconds", type=float, default=20.0, help="simulated time per episode")
    a = p.parse_args()
    ctrl = load_controller(str(reactive_controller_path()))[0]
    tmp = Path(tempfile.mkdtemp())
    flat = {"source": "features", "size_m": 100.0, "resolution_m": 0.5, "base": "flat"}
    measure(scenario(flat, team(4), 100.0, 2.0, tmp), ctrl)  # warm up: imports, caches
    print("| robots | box side [m] | control step [us] | of which mj_step [us] | "
          f"step / 4 robots' | episode of {a.seconds:g} s [s] |")
    print("| --- | --- | --- | --- | --- | --- |")
    first = None
    for n in a.robots:
        m = measure(scenario(flat, team(n), 100.0, a.seconds, tmp), ctrl)
        first = first or m["step_us"]
        print(f"| {n} | {n / 2:g} | {m['step_us']:.0f} | {m['mj_us']:.0f} | "
              f"{m['step_us'] / first:.2f} | {m['episode_s']:.2f} |", flush=True)
    print()
    print("| map | cells | analysis [s] | control step [us] | of which mj_step [us] | "
          "step / smallest map's |")
    print("| --- | --- | --- | --- | --- | --- |")
    rows = [(f"fBm {s:g} m", {"source": "fbm", "size_m": s, "resolution_m": 0.5, "seed": 1,
                              "hurst": 0.9, "relief_m": 0.6 * s / 100, "cutoff_m": 8.0})
            for s in a.maps]
    if a.dem_cells:
        from testbed.scenario.spec import FbmSpec
        from testbed.terrain.synthesis import fbm_surface

        side = int(math.isqrt(a.dem_cells))
        path = tmp / "dem.npy"
        np.save(path, fbm_surface((side, side), 0.5, 0.5,
                                  FbmSpec(seed=2, hurst=0.9, relief_m=0.6 * side * 0.5 / 100,
                                          cutoff_m=8.0)))
        rows.append((f"elevation file {side} x {side}", {"source": "file", "path": str(path),
                                                         "resolution_m": 0.5}))
    first = None
    for label, terrain in rows:
        size = terrain.get("size_m") or math.isqrt(a.dem_cells) * 0.5
        m = measure(scenario(terrain, team(4), size, a.seconds, tmp), ctrl)
        first = first or m["step_us"]
        print(f"| {label} | {m['cells']:,} | {m['analysis_s']:.1f} | {m['step_us']:.0f} | "
              f"{m['mj_us']:.0f} | {m['step_us'] / first:.2f} |", flush=True)


if __name__ == "__main__":
    main()
