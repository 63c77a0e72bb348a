"""Benchmark: one MuJoCo episode's speed and Python overhead; the kinematic backend's speed-up.

Run: ``python bench/bench_episode.py [--scenario scenarios/train-1.toml] [--batch 1 16]``.

* simulated seconds per wall second of `run_episodes` (APF controller);
* overhead: episode wall time / time of the bare ``mj_step`` calls inside it. The bare time
  is measured by replaying the episode's recorded commands into fresh MjData and timing only
  the ``mj_step`` calls (settling included);
* the kinematic backend's wall time on the same episode, and its speed-up.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco
import numpy as np

from testbed.control.apf import APFController
from testbed.episodes.runner import run_episodes
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world

ROOT = Path(__file__).resolve().parents[1]


def bare_step_time(world, commands: np.ndarray) -> float:
    """Seconds spent in mj_step replaying (T, N, 2) commands."""
    m = world.model
    d = mujoco.MjData(m)
    sim = world.scenario.simulation
    mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
    mujoco.mj_forward(m, d)
    total = 0.0
    settle = int(round(sim.settle_s / sim.timestep_s))
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, settle)
    total += time.perf_counter() - t0
    for cmd in commands[:-1]:
        d.ctrl[:] = cmd.ravel()
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, sim.substeps)
        total += time.perf_counter() - t0
    return total


def main() -> None:
    """Print a Markdown table."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "train-1.toml")
    p.add_argument("--batch", type=int, nargs="+", default=[1, 16])
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    world = build_world(load_scenario(a.scenario))
    world.model  # noqa: B018 - compile outside the timing
    ctrl = APFController()
    print("| episodes in lockstep | sim s / wall s (MuJoCo) | episode wall / bare mj_step | "
          "kinematic speed-up |")
    print("| --- | --- | --- | --- |")
    for b in a.batch:
        walls, kins = [], []
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            res = run_episodes([world] * b, ctrl, "mujoco")
            walls.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            run_episodes([world] * b, ctrl, "kinematic")
            kins.append(time.perf_counter() - t0)
        bare = min(bare_step_time(world, res[0].commands) for _ in range(a.repeat)) * b
        wall, kin = min(walls), min(kins)
        sim_s = sum(r.time_s for r in res)
        print(f"| {b} | {sim_s / wall:.0f} | {wall / bare:.3f} | {wall / kin:.2f} |")
    print(f"\nscenario {world.scenario.name}: episode of {res[0].time_s:.1f} s simulated, "
          f"{world.scenario.simulation.substeps} physics steps of "
          f"{world.scenario.simulation.timestep_s:g} s per control step")


if __name__ == "__main__":
    main()
