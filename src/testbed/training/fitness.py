"""GA fitness: total path length plus named penalty terms, over all training scenarios.

For one episode, the terms are (all in "metres of path", to be minimized):

* ``path_length``: the team's total path length (paper Eq. 10, sum of d_i);
* ``collision``: ``collision`` plus ``remaining`` times the distance still to go (sum over
  robots), when a robot hit an obstacle or left the map;
* ``tolerance``: ``tolerance`` plus ``remaining`` times the distance beyond the tolerance
  (sum over robots), when the team did not end within tolerance (timeout, stall);
* ``clearance``: ``clearance_per_m`` per metre by which the closest approach to an obstacle
  fell short of the collision threshold plus ``clearance_margin_m`` (a soft safety margin:
  without it the GA learns to skim obstacles at the threshold on the training maps, which
  does not carry over to new terrain);
* ``tilt``: ``tilt`` plus ``tilt_per_deg`` per degree, when the box's max |roll| or |pitch|
  exceeded the limit;
* ``physics``: ``physics`` when the simulation failed;
* ``energy``: ``energy_per_kj`` per kJ of positive actuator work (0 by default; MuJoCo only).

A genome's fitness is the sum of its episodes' terms, and ``terms`` keeps each named sum.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from testbed.control.genome import Universes
from testbed.control.gfs import GFSController
from testbed.episodes.metrics import path_lengths
from testbed.episodes.result import EpisodeResult, StallRule
from testbed.episodes.runner import run_episodes
from testbed.errors import finite_number
from testbed.scenario.load import load_scenario
from testbed.sim.world import World, build_world
from testbed.training.ga.config import Evaluation

TERM_NAMES = ("path_length", "collision", "tolerance", "clearance", "tilt", "physics", "energy")


@dataclass(frozen=True)
class Penalties:
    """Penalty weights (see the module docstring), in metres of path unless noted."""

    collision: float = 1000.0
    tolerance: float = 200.0
    remaining: float = 10.0  # per metre left to go [-]
    clearance_margin_m: float = 0.5  # wanted clearance beyond the collision threshold [m]
    clearance_per_m: float = 100.0  # per metre of missing clearance [-]
    tilt: float = 100.0
    tilt_per_deg: float = 50.0  # per degree over the limit [m/deg]
    physics: float = 5000.0
    energy_per_kj: float = 0.0  # per kJ of positive actuator work [m/kJ]

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            number = finite_number(value)
            if number is None or number < 0:
                raise ValueError(f"penalty {name!r} must be a finite number >= 0, got {value!r}")


def episode_terms(result: EpisodeResult, world: World, p: Penalties) -> dict[str, float]:
    """The named fitness terms of one episode."""
    sc = world.scenario
    err = result.target_distance[-1]
    left = float(np.maximum(err - sc.limits.target_tolerance_m, 0.0).sum())
    terms = dict.fromkeys(TERM_NAMES, 0.0)
    terms["path_length"] = float(path_lengths(result.robot_pos).sum())
    if result.reason == "physics":
        terms["physics"] = p.physics
    elif result.collided:
        terms["collision"] = p.collision + p.remaining * float(err.sum())
    elif not result.success:
        terms["tolerance"] = p.tolerance + p.remaining * left
    closest = float(result.obstacle_distance.min()) if result.t.size else float("inf")
    wanted = sc.limits.collision_threshold_m + p.clearance_margin_m
    if np.isfinite(closest) and closest < wanted:
        terms["clearance"] = p.clearance_per_m * (wanted - closest)
    rpy = np.degrees(np.abs(result.rpy[:, :2])) if result.t.size else np.zeros((1, 2))
    excess = float(rpy.max()) - sc.limits.max_tilt_deg
    if excess > 0:
        terms["tilt"] = p.tilt + p.tilt_per_deg * excess
    energy = float(result.energy_j[-1]) if result.energy_j.size else float("nan")
    if p.energy_per_kj and np.isfinite(energy):
        terms["energy"] = p.energy_per_kj * energy / 1000.0
    return terms


_WORLDS: dict[tuple[str, ...], list[World]] = {}


def _worlds(paths: tuple[str, ...]) -> list[World]:
    """Worlds for the scenario files, built once per process (workers reuse them)."""
    if paths not in _WORLDS:
        _WORLDS[paths] = [build_world(load_scenario(Path(p))) for p in paths]
    return _WORLDS[paths]


def _batch_groups(worlds: list[World]) -> list[list[int]]:
    """Indices of the worlds that can run in one lockstep batch, in first-seen order."""
    groups: dict[tuple, list[int]] = {}
    for j, w in enumerate(worlds):
        groups.setdefault((w.n_robots, w.scenario.simulation), []).append(j)
    return list(groups.values())


@dataclass(frozen=True)
class TrainingObjective:
    """Picklable fitness of a chunk of genomes: every genome on every scenario, in lockstep.

    Attributes:
        scenarios: Scenario file paths (absolute).
        physics: "mujoco" or "kinematic".
        penalties: Penalty weights.
        universes: FIS variable ranges.
        stall: Stall rule that ends stuck training episodes early (None to disable).
    """

    scenarios: tuple[str, ...]
    physics: str = "mujoco"
    penalties: Penalties = field(default_factory=Penalties)
    universes: Universes = field(default_factory=Universes)
    stall: StallRule | None = field(default_factory=StallRule)

    def worlds(self) -> list[World]:
        """The training worlds, built once per process.

        Raises:
            TestbedError: For a scenario that does not build (naming its file).
        """
        worlds = _worlds(self.scenarios)
        if self.physics == "mujoco":
            for w in worlds:
                w.model  # noqa: B018 - compiled once, here, so that a refusal comes first
        return worlds

    def episodes(self, genomes: np.ndarray) -> tuple[list[World], list[EpisodeResult]]:
        """Run every genome on every scenario; results are genome-major.

        Scenarios that can share a lockstep batch (the same team size and [simulation]
        settings; usually all of them) run in one.
        """
        worlds = _worlds(self.scenarios)
        g = np.atleast_2d(genomes)
        n_g, n_s = g.shape[0], len(worlds)
        results: list[EpisodeResult | None] = [None] * (n_g * n_s)
        for group in _batch_groups(worlds):
            batch = [worlds[j] for _ in range(n_g) for j in group]
            ctrl = GFSController(np.repeat(g, len(group), axis=0), self.universes)
            done = run_episodes(batch, ctrl, self.physics, stall=self.stall,
                                energy=bool(self.penalties.energy_per_kj))
            for i, result in enumerate(done):
                k, j = divmod(i, len(group))
                results[k * n_s + group[j]] = result
        return [w for _ in range(n_g) for w in worlds], results  # type: ignore[return-value]

    def __call__(self, genomes: np.ndarray) -> list[Evaluation]:
        """One Evaluation per genome: fitness = sum of the terms over the scenarios."""
        worlds, results = self.episodes(genomes)
        n_s = len(self.scenarios)
        out = []
        for k in range(len(results) // n_s):
            total = dict.fromkeys(TERM_NAMES, 0.0)
            for j in range(n_s):
                terms = episode_terms(results[k * n_s + j], worlds[k * n_s + j], self.penalties)
                for name, value in terms.items():
                    total[name] += value
            out.append(Evaluation(fitness=sum(total.values()), terms=total))
        return out


def scenario_paths(paths: Sequence[Path]) -> tuple[str, ...]:
    """Absolute path strings (the objective's cache key, stable across processes)."""
    return tuple(str(Path(p).resolve()) for p in paths)
