"""Benchmark: the same short training on each executor, on the machine it runs on.

Run: ``python bench/bench_executors.py [--generations 2] [--workers 2] [--physics mujoco]``.

Trains the default set-up (train-1 and train-2, expert-seeded population of 64, seed 0) for
``--generations`` bred generations on the serial, process-pool and Ray executors (Ray only if
it is installed), and reports each run's wall time (pool and Ray start-up included, since a
user pays for them) and whether every run ended at the serial run's best genome, bit for bit.
A serial run steps a whole generation in one lockstep batch; a pool splits it into one chunk
per worker, so it gains only where the workers get a core each.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import time

import numpy as np

from testbed._repo import scenarios_dir
from testbed.control.genome import N_GENES, initial_population
from testbed.training.executors import make_executor
from testbed.training.fitness import TrainingObjective, scenario_paths
from testbed.training.ga.config import GAConfig
from testbed.training.ga.loop import run_ga


def main() -> None:
    """Print a Markdown table."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--generations", type=int, default=2)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--physics", choices=("mujoco", "kinematic"), default="mujoco")
    a = p.parse_args()
    paths = scenario_paths([scenarios_dir() / "train-1.toml", scenarios_dir() / "train-2.toml"])
    config = GAConfig(population=64, generations=a.generations, seed=0)
    init = initial_population(64, 0)
    obj = TrainingObjective(paths, physics=a.physics)
    obj(init[:1])  # the serial run's worlds are built outside its timing
    names = ["serial", "process"] + (["ray"] if importlib.util.find_spec("ray") else [])
    rows, best = [], None
    for name in names:
        t0 = time.perf_counter()
        with make_executor(name, None if name == "serial" else a.workers) as ex:
            res = run_ga(config, N_GENES, obj, executor=ex, initial_population=init)
        wall = time.perf_counter() - t0
        best = res.best_genome if best is None else best
        rows.append((name, wall, res.history[-1].total_evaluations,
                     bool(np.array_equal(res.best_genome, best))))
    print(f"| executor ({a.physics}, 64 x {a.generations + 1} generations, {a.workers} workers; "
          f"{os.cpu_count()} CPUs) | wall [s] | evaluations / s | vs serial | "
          "same best genome as serial |")
    print("| --- | --- | --- | --- | --- |")
    for name, wall, evals, same in rows:
        print(f"| {name} | {wall:.1f} | {evals / wall:.2f} | {rows[0][1] / wall:.2f}x | "
              f"{'yes' if same else 'NO'} |")


if __name__ == "__main__":
    main()
