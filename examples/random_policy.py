"""The environment loop: random actions, then the shipped guided GFS, on the same scenario.

    python examples/random_policy.py --scenario test-1

A learner replaces ``random_actions`` with its policy. No training framework is needed: the
environments are PettingZoo's and Gymnasium's (the ``envs`` extra).
"""

from __future__ import annotations

import argparse

import numpy as np

import testbed.envs
from testbed.control.files import load_controller


def random_actions(env, rng):  # noqa: ANN001, ANN201
    """Every running agent's action, drawn uniformly from its action space."""
    return {a: rng.uniform(env.action_space(a).low, env.action_space(a).high) for a in env.agents}


def main() -> None:
    """Run one episode with each policy and print its return and how it ended."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="test-1")
    p.add_argument("--steps", type=int, default=3000, help="at most this many steps")
    args = p.parse_args()
    env = testbed.envs.parallel_env(scenario=args.scenario)
    rng = np.random.default_rng(0)
    for name in ("random", "gfs-guided"):
        env.reset(seed=0)
        guided = None if name == "random" else testbed.envs.controller_actions(
            load_controller(name)[0], env)  # the controller's commands as per-agent actions
        total, reason = 0.0, "running"
        for _ in range(args.steps):
            actions = random_actions(env, rng) if guided is None else guided(env.agents)
            _, rewards, _, _, infos = env.step(actions)
            total += sum(rewards.values())
            if not env.agents:  # the episode ended: success, collision, timeout, ...
                reason = next(iter(infos.values()))["reason"]
                break
        print(f"{name:>10}: return {total:8.2f}, {reason}")


if __name__ == "__main__":
    main()
