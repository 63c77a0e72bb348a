"""The transport task as one Gymnasium ``Env`` for a centralized learner (``testbed/Transport-v0``).

The observation is every robot's observation (`testbed.envs.spaces`) concatenated, robot 0
first: N x 10 numbers. The action is every robot's command concatenated, N x 2 numbers in
[-1, 1]: each a fraction of the robots' speed cap (so the space is the normalized one learners
expect; the parallel environment's actions are in m/s). The reward is the sum of the robots'
rewards, and ``info["terms"]`` sums each term over them.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from testbed.envs.spaces import OBS_DIM
from testbed.envs.transport import TransportParallelEnv


class TransportGymEnv(gymnasium.Env):
    """The whole team as one agent; the keyword arguments are `TransportParallelEnv`'s."""

    metadata = {"render_modes": []}

    def __init__(self, **options: Any) -> None:  # noqa: ANN401
        self.team = TransportParallelEnv(**options)
        self.render_mode = None
        n = len(self.team.possible_agents)
        low, high = self.team.bounds.low, self.team.bounds.high
        self.observation_space = spaces.Box(np.tile(low, n), np.tile(high, n), (n * OBS_DIM,),
                                            np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (n * 2,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None
              ) -> tuple[np.ndarray, dict]:
        """Start an episode (``seed`` draws the generated map, as the parallel env's)."""
        super().reset(seed=seed)
        obs, infos = self.team.reset(seed=seed, options=options)
        return self._flat(obs), dict(next(iter(infos.values())))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Every robot's command at once."""
        a = np.asarray(action, dtype=float).reshape(-1, 2) * self.team.max_speed_mps
        agents = self.team.agents
        obs, rewards, terminated, truncated, infos = self.team.step(
            {name: a[i] for i, name in enumerate(self.team.possible_agents) if name in agents})
        terms: dict[str, float] = {}
        for info in infos.values():
            for k, v in info["terms"].items():
                terms[k] = terms.get(k, 0.0) + v
        reason = next(iter(infos.values()))["reason"] if infos else ""
        return (self._flat(obs), float(sum(rewards.values())), any(terminated.values()),
                any(truncated.values()), {"reason": reason, "terms": terms})

    def _flat(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.concatenate([obs[a] for a in self.team.possible_agents]).astype(np.float32)

    def close(self) -> None:
        """Release the simulation."""
        self.team.close()
