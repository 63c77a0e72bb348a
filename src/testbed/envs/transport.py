"""The transport task as a PettingZoo ``ParallelEnv``: one agent per robot, the runner's steps.

An episode is `testbed.episodes.runner.Lockstep` on one world: the same physics, control
step, limits, collision rule and end rules as ``python -m testbed.evaluate``, which drives
the very same class with a controller. Each agent's action is its robot's world-frame
velocity command [m/s] (capped at the robot's speed, as every controller's is; a missing
agent's action is no command). An episode terminates on success, collision, an exit off the
map or a physics failure, and truncates at the time limit; every agent's info carries
``reason`` and the reward's ``terms`` (`testbed.envs.reward`).

Maps: one scenario file (every reset the same world), or generated maps, one drawn per
reset from ``seeds`` (the benchmark's generator, `testbed.scenario.generate.map_spec`, with
the benchmark's orbital world if asked): ``reset(seed=s)`` seeds the draw, so the same seed
gives the same map and, with the same actions, the same episode, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from testbed._repo import scenario_path
from testbed.control.guided import RobotPaths
from testbed.control.sensing import Observation
from testbed.envs.reward import RewardWeights, reward_terms
from testbed.envs.spaces import OBS_DIM, Bounds, agent_vectors, lookahead, tilt_deg
from testbed.episodes.faults import Fault
from testbed.episodes.result import EpisodeResult
from testbed.episodes.runner import Lockstep
from testbed.planning.guide import Guidance, guide_points
from testbed.scenario.spec import RobotSpec
from testbed.sim.world import World

WORLDS = ("known", "orbital")
PATH_STEP_M = 0.5  # the look-ahead's path samples [m]
DEV_SEEDS = (5000, 100)  # the benchmark's development maps: the first seed and how many


class TransportParallelEnv(ParallelEnv):
    """N robots carrying a box to its target; see the module docstring and `parallel_env`."""

    metadata = {"name": "testbed_transport_v0", "render_modes": []}

    def __init__(self, scenario: str | None = None, *, seeds: tuple[int, int] = DEV_SEEDS,
                 map_size_m: float = 100.0, world: str = "known",
                 rock_abundance: float | None = None, sensing_range_m: float | None = None,
                 team: str | None = None, fault: str | Fault | None = None,
                 fault_seed: int = 0, physics: str = "mujoco", exact_energy: bool = True,
                 plan: bool = True, lookahead_m: float = Guidance().lookahead_m,
                 reward: RewardWeights | dict[str, Any] | None = None,
                 render_mode: str | None = None) -> None:
        from testbed.scenario.generate import ORBITAL_ABUNDANCE, ORBITAL_RANGE_M, TeamShape
        from testbed.sim.world import load_world

        if world not in WORLDS:
            raise ValueError(f"world must be one of {', '.join(WORLDS)}, got {world!r}")
        if render_mode is not None:
            raise ValueError("the environment has no render mode: film an episode with "
                             "python -m testbed.render")
        if len(seeds) != 2 or seeds[1] < 1 or seeds[0] < 0:
            raise ValueError(f"seeds must be (first seed >= 0, count >= 1), got {seeds!r}")
        self.render_mode = None
        self.weights = RewardWeights.of(reward)
        self.fault = Fault.parse(fault) if isinstance(fault, str) else fault
        self.fault_seed, self.physics, self.exact_energy = fault_seed, physics, exact_energy
        self.plan, self.lookahead_m = plan, float(lookahead_m)
        self.seeds, self.map_size_m, self.world_kind = tuple(seeds), float(map_size_m), world
        self.rock_abundance = ORBITAL_ABUNDANCE if rock_abundance is None else rock_abundance
        self.sensing_range_m = ORBITAL_RANGE_M if sensing_range_m is None else sensing_range_m
        self._fixed = None if scenario is None else load_world(scenario_path(scenario))
        self._team = None if team is None else TeamShape.of(load_world(scenario_path(team)))
        if self._fixed is not None:
            n, extent = self._fixed.n_robots, self._fixed.elevation.extent
            speed = self._fixed.scenario.robot.max_speed_mps
            reach = self._fixed.sensing_range_m
        else:
            shape = self._team or TeamShape()
            n = len(shape.attach or shape.object_vertices) or 4
            extent, speed = (self.map_size_m, self.map_size_m), RobotSpec().max_speed_mps
            reach = self.sensing_range_m if world == "orbital" else np.inf
        self.bounds = Bounds.of(tuple(extent), reach, speed)
        self.max_speed_mps = speed
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agents: list[str] = []
        self._obs_space = spaces.Box(self.bounds.low, self.bounds.high, (OBS_DIM,), np.float32)
        self._act_spaces = {a: spaces.Box(-speed, speed, (2,), np.float32)
                            for a in self.possible_agents}
        self._rng = np.random.default_rng()
        self._worlds: dict[int, World] = {}
        self.world: World | None = None
        self.observation: Observation | None = None
        self.result: EpisodeResult | None = None
        self._run: Lockstep | None = None

    def observation_space(self, agent: str) -> spaces.Box:
        """Every agent's observation space (`testbed.envs.spaces`)."""
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        """An agent's world-frame velocity command [m/s], each component within the speed cap
        (the command's norm is capped at it too)."""
        return self._act_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode: on the scenario, or on a generated map drawn with ``seed``."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        first, count = self.seeds
        self.world = self._fixed or self._generated(first + int(self._rng.integers(count)))
        # each robot's path, a point every PATH_STEP_M at most along the farthest-going one's
        self._paths = RobotPaths.of(guide_points(self.world, Guidance()), PATH_STEP_M).points \
            if self.plan else None
        self._run = Lockstep([self.world], self.physics, exact_energy=self.exact_energy,
                             fault=self.fault, fault_seed=self.fault_seed)
        self.result = None
        self.agents = list(self.possible_agents)
        self.observation = self._run.observe()
        k = self._run.k
        self._dist = self._run.h.dtgt[k, 0].copy()
        self._energy = float(self._run.h.energy[k, 0])
        obs = self._vectors()
        infos = {a: {"reason": "", "map": self.world.scenario.name} for a in self.agents}
        if self.observation is None:  # it ended before it began (at its target already)
            self._finish()
        return obs, infos

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """One control step: every running robot's command, then sensing and the end rules."""
        if self._run is None or not self.agents:
            raise RuntimeError("the episode has ended: call reset()")
        run = self._run
        cmd = np.zeros((1, len(self.possible_agents), 2))
        for i, agent in enumerate(self.possible_agents):
            if agent in actions and actions[agent] is not None:
                cmd[0, i] = np.asarray(actions[agent], dtype=float).reshape(2)
        run.act(cmd)
        self.observation = run.observe()
        reason = run.h.reasons[0] if self.observation is None else ""
        k = run.k
        dist, energy = run.h.dtgt[k, 0], float(run.h.energy[k, 0])
        over = tilt_deg(run.h.quat[k, 0]) - self.world.scenario.limits.max_tilt_deg
        over = over if over > 0 else 0.0  # NaN (a broken state's attitude) counts as 0
        terms = reward_terms(self.weights, self._dist - dist, run.dt, energy - self._energy,
                             over, reason)
        self._dist, self._energy = dist.copy(), energy
        total = sum(terms.values())
        obs = self._vectors()
        agents = self.agents
        rewards = {a: float(total[i]) for i, a in enumerate(agents)}
        ended = self.observation is None
        terminated = {a: ended and reason != "timeout" for a in agents}
        truncated = {a: ended and reason == "timeout" for a in agents}
        infos = {a: {"reason": reason, "terms": {t: float(v[i]) for t, v in terms.items()}}
                 for i, a in enumerate(agents)}
        if ended:
            self._finish()
        return obs, rewards, terminated, truncated, infos

    def _vectors(self) -> dict[str, np.ndarray]:
        """Each agent's observation vector of the step just sensed."""
        run = self._run
        seen = run.sensed if self.observation is None else self.observation
        pos = seen.position[0]
        ahead = np.zeros_like(pos) if self._paths is None else lookahead(
            self._paths, pos, self.lookahead_m)
        frac = min(run.k * run.dt / float(self.world.scenario.limits.max_time_s), 1.0)
        vec = agent_vectors(seen, 0, frac, ahead, self.bounds)
        return {a: vec[i] for i, a in enumerate(self.possible_agents)}

    def _finish(self) -> None:
        """The episode's result (`testbed.episodes.result.EpisodeResult`), and no agents."""
        self.result = self._run.results()[0]
        self.agents = []

    def _generated(self, seed: int) -> World:
        """Generated map ``seed``'s world (kept: a map is built once per environment)."""
        from testbed.scenario.generate import generate, map_spec, orbital_world

        if seed not in self._worlds:
            made = generate(seed, map_spec(seed, self.map_size_m, self._team))
            self._worlds[seed] = orbital_world(made, self.rock_abundance,
                                               self.sensing_range_m) \
                if self.world_kind == "orbital" else made.world
            while len(self._worlds) > 8:  # a few maps' worlds at most
                self._worlds.pop(next(iter(self._worlds)))
        return self._worlds[seed]

    def render(self) -> None:
        """No live rendering: ``python -m testbed.render`` films an episode."""
        return None

    def close(self) -> None:
        """Release the simulation of a running episode."""
        if self._run is not None and self.agents:
            self._run.backend.release()
        self.agents = []


def controller_actions(controller: Any, env: TransportParallelEnv  # noqa: ANN401
                       ) -> Callable[[Sequence[str] | None], dict[str, np.ndarray]]:
    """A controller as per-agent policies: a function of the environment's last observation
    that returns every agent's action, each robot's computed from its own row (bound to the
    episode's world first if the controller plans). Call it after each ``reset``."""
    bind = getattr(controller, "bind", None)
    bound = bind([env.world]) if bind is not None else controller

    def act(agents: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        cmd = bound(env.observation)
        return {a: cmd[0, i] for i, a in enumerate(env.possible_agents)
                if agents is None or a in agents}

    return act
