"""Benchmark: where the time of one late training generation goes, part by part.

Run: ``python bench/bench_generation.py [--genomes 51] [--sigma 0.005]``.

A late generation of the default training holds genomes close to the best one, whose
episodes all run about as long. This builds such a generation from the shipped controller's
genome and seeded Gaussian perturbations of it (``--genomes`` in all, clipped to [0, 1]),
evaluates it on train-1 and train-2 in MuJoCo in one lockstep batch, as the training does,
and reports the wall time, the time inside ``mj_step``, and the time inside the controller,
the sensing and the backend's step (timed around each call).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from testbed._repo import scenarios_dir
from testbed.control.files import load_controller, reactive_controller_path
from testbed.control.gfs import GFSController
from testbed.control.sensing import Sensor
from testbed.sim.physics import mujoco as mj_backend
from testbed.training.fitness import TrainingObjective, scenario_paths

SPENT: dict[str, float] = {}


def _timed(owner: type, name: str, label: str) -> None:
    """Wrap owner.name so that its calls add their wall time to SPENT[label]."""
    inner: Callable[..., Any] = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            SPENT[label] = SPENT.get(label, 0.0) + time.perf_counter() - t0

    setattr(owner, name, wrapper)


def main() -> None:
    """Print a Markdown table."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--genomes", type=int, default=51)
    p.add_argument("--sigma", type=float, default=0.005)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    best = load_controller(str(reactive_controller_path()))[0].genomes[0]
    rng = np.random.default_rng(a.seed)
    pop = np.clip(best + rng.normal(0.0, a.sigma, (a.genomes, best.size)), 0.0, 1.0)
    pop[0] = best
    paths = scenario_paths([scenarios_dir() / "train-1.toml", scenarios_dir() / "train-2.toml"])
    obj = TrainingObjective(paths, physics="mujoco")
    obj(pop[:1])  # build the worlds outside the timing
    _timed(GFSController, "__call__", "controller (fuzzy inference and commands)")
    _timed(Sensor, "observe", "sensing")
    _timed(mj_backend.MujocoBackend, "step", "backend step (mj_step included)")
    SPENT.clear()
    mj_backend.STEP_TIMER.update(seconds=0.0, calls=0)
    t0 = time.perf_counter()
    evaluations = obj(pop)
    wall = time.perf_counter() - t0
    step = mj_backend.STEP_TIMER["seconds"]
    calls = mj_backend.STEP_TIMER["calls"]
    backend = SPENT.pop("backend step (mj_step included)")
    parts = {**SPENT, "backend loop and state read-out": backend - step}
    parts["episode bookkeeping and fitness terms"] = wall - step - sum(parts.values())
    print(f"{a.genomes} genomes x 2 scenarios = {2 * a.genomes} episodes in one batch, "
          f"{calls} episode control steps, fitness sum {sum(e.fitness for e in evaluations)!r}")
    print()
    print("| part | wall [s] | per episode and control step [us] |")
    print("| --- | --- | --- |")
    print(f"| inside mj_step | {step:.2f} | {step / calls * 1e6:.1f} |")
    for label, seconds in parts.items():
        print(f"| {label} | {seconds:.2f} | {seconds / calls * 1e6:.1f} |")
    print(f"| all | {wall:.2f} | {wall / calls * 1e6:.1f} |")
    print()
    print(f"wall / mj_step: {wall / step:.3f}")


if __name__ == "__main__":
    main()
