"""The testbed as PettingZoo and Gymnasium environments, for learners beside the GFS and the APF.

    import testbed.envs
    env = testbed.envs.parallel_env(scenario="test-1")        # PettingZoo ParallelEnv
    obs, infos = env.reset(seed=0)
    obs, rewards, terminations, truncations, infos = env.step(
        {a: env.action_space(a).sample() for a in env.agents})

``gymnasium.make("testbed/Transport-v0", scenario="test-1")`` (after ``import testbed.envs``)
is the same task for a centralized learner. Both need the optional ``envs`` extra
(gymnasium, pettingzoo), which the lock and the test set-up install.
"""

from __future__ import annotations

from typing import Any

try:
    import gymnasium
    import pettingzoo  # noqa: F401
except ImportError as exc:  # pragma: no cover (the extra is in the lock)
    raise ImportError("testbed.envs needs the envs extra: pip install 'testbed[envs]' "
                      f"({exc})") from None

from testbed.envs.gym import TransportGymEnv
from testbed.envs.reward import TERMS, RewardWeights
from testbed.envs.transport import TransportParallelEnv, controller_actions

ENV_ID = "testbed/Transport-v0"


def parallel_env(**options: Any) -> TransportParallelEnv:  # noqa: ANN401
    """The PettingZoo ``ParallelEnv`` of the transport task (`TransportParallelEnv`'s
    keyword arguments: ``scenario``, or generated ``seeds``, ``map_size_m``, ``world``
    "known" or "orbital", ``rock_abundance``, ``sensing_range_m``, ``team``, ``fault``,
    ``fault_seed``, ``physics``, ``plan``, ``reward`` weights by term)."""
    return TransportParallelEnv(**options)


def gym_env(**options: Any) -> TransportGymEnv:  # noqa: ANN401
    """The Gymnasium ``Env`` of the transport task for a centralized learner (the same
    options as `parallel_env`)."""
    return TransportGymEnv(**options)


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="testbed.envs.gym:TransportGymEnv",
                       disable_env_checker=False)

__all__ = ["ENV_ID", "TERMS", "RewardWeights", "TransportGymEnv", "TransportParallelEnv",
           "controller_actions", "gym_env", "parallel_env"]
