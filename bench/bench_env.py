"""Benchmark: the environment's step rate against `evaluate`'s own control-step rate.

Run: ``python bench/bench_env.py [--scenario test-1] [--controller apf] [--repeat 3]``.

Both sides run the same episode with the same controller, single-threaded, in one process:
``evaluate``'s `run_episodes` call (one episode, exact energy), and the PettingZoo env driven
by the controller's commands as per-agent policies (`testbed.envs.controller_actions`), so
that the ratio is what the environment adds: its observation vectors, rewards and dicts. The
two alternate ``--repeat`` times and the fastest of each is kept (the machines are noisy).
"""

from __future__ import annotations

import argparse
import time

from testbed._cli import scenario_argument
from testbed.control.files import load_controller
from testbed.episodes.runner import run_episodes


def main() -> None:
    """Print a Markdown table."""
    import testbed.envs as envs

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="test-1")
    p.add_argument("--controller", default="apf")
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    env = envs.parallel_env(scenario=str(scenario_argument(args.scenario)))
    best_run, best_env, steps = float("inf"), float("inf"), 0
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        ref = run_episodes([env.world or env._fixed], load_controller(args.controller)[0],
                           "mujoco", exact_energy=True)[0]
        best_run = min(best_run, time.perf_counter() - t0)
        env.reset(seed=0)
        act = envs.controller_actions(load_controller(args.controller)[0], env)
        t0 = time.perf_counter()
        n = 0
        while env.agents:
            env.step(act(env.agents))
            n += 1
        best_env = min(best_env, time.perf_counter() - t0)
        steps = len(ref.t) - 1
        assert n == steps, (n, steps)  # the same episode, step for step
    print(f"| scenario | controller | control steps | evaluate steps/s | env steps/s | "
          f"evaluate / env |\n| --- | --- | --- | --- | --- | --- |\n| {args.scenario} | "
          f"{args.controller} | {steps} | {steps / best_run:,.0f} | {steps / best_env:,.0f} | "
          f"{best_env / best_run:.2f} |")


if __name__ == "__main__":
    main()
