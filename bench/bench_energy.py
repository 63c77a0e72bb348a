"""Benchmark: the actuators' work sampled once per control step against integrated every step.

Run: ``python bench/bench_energy.py [--seeds 5000 5001] [--map-size 100]``.

Each controller (the guided GFS, the reactive GFS, the APF and the plan tracker on the
yardstick plan) drives the same generated known-world map twice in MuJoCo, single-threaded,
in one process: once with the power sampled at the end of each control period, times the
period (what the benchmark measured before it integrated), and once with the work summed over
every physics step (what ``evaluate``, ``report`` and now ``benchmark`` print). The episodes
are the same to the last bit (energy is not fed back), so the ratio is the sampling's bias
alone; the wall times of the two runs are side by side, the faster of two each.
"""

from __future__ import annotations

import argparse
import time

from testbed.control.apf import APFController
from testbed.control.files import load_controller
from testbed.episodes.runner import run_episodes
from testbed.planning.follow import PlanFollower, TimedPath
from testbed.results.benchmark import PLAN_SPEED_MPS
from testbed.results.yardstick import plan_for
from testbed.scenario.generate import generate, map_spec


def _run(world, ctrl, exact: bool) -> tuple[float, float]:  # noqa: ANN001
    """The episode's energy [J] and the faster of two runs' wall time [s]."""
    walls = []
    for _ in range(2):
        t0 = time.perf_counter()
        result = run_episodes([world], ctrl, "mujoco", exact_energy=exact)[0]
        walls.append(time.perf_counter() - t0)
    return float(result.energy_j[-1]), min(walls)


def main() -> None:
    """Print a Markdown table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[5000, 5001])
    p.add_argument("--map-size", type=float, default=100.0)
    args = p.parse_args()
    print("| map | controller | sampled [J] | integrated [J] | integrated / sampled | "
          "wall, integrated / sampled |")
    print("| --- | --- | --- | --- | --- | --- |")
    for seed in args.seeds:
        world = generate(seed, map_spec(seed, args.map_size)).world
        controllers = {"gfs-guided": load_controller("gfs-guided")[0],
                       "gfs-reactive": load_controller("gfs-reactive")[0],
                       "apf": APFController(),
                       "planner": PlanFollower([TimedPath.of(plan_for(world), PLAN_SPEED_MPS)])}
        for name, ctrl in controllers.items():
            (sampled, t_s), (integrated, t_i) = _run(world, ctrl, False), _run(world, ctrl, True)
            print(f"| gen-{seed} | {name} | {sampled:.1f} | {integrated:.1f} | "
                  f"{integrated / sampled:.2f} | {t_i / t_s:.2f} |", flush=True)


if __name__ == "__main__":
    main()
