"""Benchmark: GA training wall time against the bare physics time inside it.

Run: ``python bench/bench_training.py [--generations 3] [--population 64]``.

Runs the default training set-up (train-1 and train-2, expert-seeded population) for a few
generations, in MuJoCo and then with the kinematic backend, and reports wall time, the time
spent inside ``mj_step`` (timed around every call) and their ratio. The full default training
(``python -m testbed.train``) is timed by its own progress bar and recorded in BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from testbed._repo import scenarios_dir
from testbed.control.genome import N_GENES, initial_population
from testbed.sim.physics import mujoco as mj_backend
from testbed.training.fitness import TrainingObjective, scenario_paths
from testbed.training.ga.config import GAConfig
from testbed.training.ga.loop import run_ga


def main() -> None:
    """Print a Markdown table."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--generations", type=int, default=3)
    p.add_argument("--population", type=int, default=64)
    a = p.parse_args()
    paths = scenario_paths([scenarios_dir() / "train-1.toml", scenarios_dir() / "train-2.toml"])
    config = GAConfig(population=a.population, generations=a.generations, seed=0)
    init = initial_population(a.population, 0)
    rows = []
    for physics in ("mujoco", "kinematic"):
        obj = TrainingObjective(paths, physics=physics)
        obj(init[:1])  # build and compile the worlds outside the timing
        mj_backend.STEP_TIMER.update(seconds=0.0, calls=0)
        t0 = time.perf_counter()
        res = run_ga(config, N_GENES, obj, initial_population=init)
        wall = time.perf_counter() - t0
        evals = res.history[-1].total_evaluations
        rows.append((physics, wall, mj_backend.STEP_TIMER["seconds"], evals))
    print(f"| physics ({a.population} x {a.generations + 1} generations) | wall [s] | "
          "mj_step [s] | wall / mj_step | evaluations / s |")
    print("| --- | --- | --- | --- | --- |")
    for physics, wall, step, evals in rows:
        ratio = f"{wall / step:.2f}" if step > 0 else "-"
        print(f"| {physics} | {wall:.1f} | {step:.1f} | {ratio} | {evals / wall:.2f} |")
    print(f"\nkinematic speed-up over MuJoCo: {rows[0][1] / rows[1][1]:.2f}x")
    print(f"(scenarios: {', '.join(Path(s).stem for s in paths)})")


if __name__ == "__main__":
    main()
