"""Benchmark: the wall time of one orbital episode under each of several controller files.

Run: ``python bench/bench_controllers.py --seed 5033 --controller A.json --controller B.json
[--repeat 3] [--world orbital|known]``.

The benchmark's map ``--seed`` (`map_spec`, 100 m; on the orbital world its rock field at
k = 0.07 and 10 m sensing) is run in MuJoCo once per file per repeat, the files taking turns,
so that load on the machine falls on each alike. Printed for each run: how it ended, its
simulated time and wall time; then each file's median wall per simulated second and its
ratio to the first file's. Episodes that end at different times are compared per simulated
second; equal simulated times say that the files drove alike.
"""

from __future__ import annotations

import argparse
import statistics
import time

from testbed.control.files import load_controller
from testbed.episodes.runner import run_episodes
from testbed.scenario.generate import generate, map_spec, orbital_world


def ratios(walls: dict[str, list[float]]) -> dict[str, tuple[float, float]]:
    """Each file's median wall per simulated second, and its ratio to the first file's."""
    medians = {name: statistics.median(values) for name, values in walls.items()}
    first = next(iter(medians.values()))
    return {name: (m, m / first) for name, m in medians.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=5033)
    parser.add_argument("--controller", action="append", required=True)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--world", choices=("orbital", "known"), default="orbital")
    args = parser.parse_args()
    generated = generate(args.seed, map_spec(args.seed))
    world = orbital_world(generated) if args.world == "orbital" else generated.world
    controllers = {path: load_controller(path)[0] for path in args.controller}
    walls: dict[str, list[float]] = {f: [] for f in args.controller}
    for rep in range(args.repeat):
        for path, controller in controllers.items():
            bound = controller.bind([world])
            t0 = time.perf_counter()
            result = run_episodes([world], bound, "mujoco", exact_energy=True)[0]
            wall = time.perf_counter() - t0
            walls[path].append(wall / result.time_s)
            print(f"{path} #{rep}: {result.reason} at {result.time_s:.1f} s, wall {wall:.2f} s",
                  flush=True)
    for path, (median, ratio) in ratios(walls).items():
        print(f"{path}: {median:.4f} s of wall per simulated s, {ratio:.2f}x the first")


if __name__ == "__main__":
    main()
