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
* ``energy``: ``energy_per_kj`` per kJ of positive actuator work (0 by default; MuJoCo only);
* ``tracking``: ``tracking_per_m`` per metre of each robot's mean distance from its own path
  of the plan over the episode, summed over the robots (0 by default; guided runs only).

A genome's fitness is the sum of its episodes' terms, and ``terms`` keeps each named sum.

Trained on many maps (``map_cap`` set), one map must not outweigh the others: each
episode's terms are divided by the length of its map's plan as the guided robots hold it
(the guide's total robot path, `testbed.planning.guide`, thinned to a sample every 0.25 m,
so a little shorter than the plan's own length), so a path as long as the plan scores 1,
and the penalty terms of one map together add at most ``map_cap`` plan lengths. A guided
objective (``guidance`` set) steers each robot along its path of its map's plan
(`testbed.control.guided`); the plans are computed once, in the parent, and read by every
worker from ``guides`` (an .npz file). A re-planning objective (``replanning`` set, the
orbital world's) starts each team on its prior's plan and lets it re-plan as it learns the
ground, as the shipped re-planning controller does; its terms are still measured in the
stored plan's lengths.
"""

from __future__ import annotations

import hashlib
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from testbed._io import atomic_write_bytes
from testbed.control.genome import Universes
from testbed.control.gfs import GFSController
from testbed.control.guided import SPACING_M, GuidedController, RobotPaths, heeding, steer
from testbed.control.replanning import Replanning
from testbed.episodes.metrics import path_lengths
from testbed.episodes.result import EpisodeResult, StallRule
from testbed.episodes.runner import run_episodes
from testbed.errors import RunError, SettingError, finite_number
from testbed.planning.guide import Guidance, guide_plan, guide_points
from testbed.scenario.load import load_scenario
from testbed.sim.world import World, build_world
from testbed.training.ga.config import Evaluation

TERM_NAMES = ("path_length", "collision", "tolerance", "clearance", "tilt", "physics", "energy",
              "tracking")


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
    tracking_per_m: float = 0.0  # per metre of mean distance from the plan's paths [-]

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            number = finite_number(value)
            if number is None or number < 0:
                raise ValueError(f"penalty {name!r} must be a finite number >= 0, got {value!r}")

    @classmethod
    def recorded(cls, weights: dict[str, float]) -> Penalties:
        """The penalties a run recorded (``asdict``); a weight added since then was not in
        its fitness, so it is 0, whatever its default now."""
        return cls(**{"tracking_per_m": 0.0, **weights})


def name_values(flag: str, items: tuple[str, ...] | list[str], valid: list[str]
                 ) -> dict[str, float]:
    """``NAME=VALUE`` items as {NAME: float} (NAME one of ``valid``, VALUE finite and >= 0).

    Raises:
        SettingError: Naming the item and the flag.
    """
    values: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or name not in valid:
            raise SettingError(f"--{flag} {item!r}: expected NAME=VALUE, NAME one of "
                               f"{', '.join(valid)}")
        try:
            value = float(text)
        except ValueError:
            raise SettingError(f"--{flag} {item!r}: {text.strip()!r} is not a number") from None
        if not math.isfinite(value) or value < 0:
            raise SettingError(f"--{flag} {item!r}: the value must be a finite number >= 0")
        values[name] = value
    return values


def parse_penalties(items: tuple[str, ...] | list[str]) -> Penalties:
    """The default penalties with ``NAME=VALUE`` overrides (NAME: a field of `Penalties`).

    Raises:
        SettingError: For an unknown name, or a value that is not a finite number >= 0.
    """
    return Penalties(**name_values("penalty", items, [f.name for f in fields(Penalties)]))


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


def normalized_terms(terms: dict[str, float], plan_length_m: float, cap: float
                     ) -> dict[str, float]:
    """One map's terms in plan lengths, its penalty terms scaled down together to at most
    ``cap`` in all (the path term is never capped)."""
    out = {k: v / plan_length_m for k, v in terms.items()}
    penalty = sum(v for k, v in out.items() if k != "path_length")
    if penalty > cap:
        out = {k: (v if k == "path_length" else v * cap / penalty) for k, v in out.items()}
    return out


_WORLDS: dict[tuple[str, ...], list[World]] = {}
_GUIDES: dict[tuple[str, tuple[str, ...]], list[RobotPaths]] = {}
_PLANNED_OF: dict[tuple[str, tuple[str, ...]], list[bool]] = {}
_HEEDING: dict[tuple[str, tuple[str, ...]], list[RobotPaths]] = {}
_PLANNED = "_planned"  # a guides file's flag of a scenario: whether its map has a plan


def _guide_key(scenario: str) -> str:
    """A scenario's key in a guides file (its absolute path, hashed)."""
    return "s" + hashlib.sha256(scenario.encode()).hexdigest()[:24]


def write_guides(worlds: Sequence[World], guidance: Guidance, scenarios: Sequence[str],
                 path: Path) -> None:
    """Plan every world (`testbed.planning.guide`) and store its robot paths in an .npz,
    under its scenario's path (as `scenario_paths` gives it)."""
    buf = io.BytesIO()
    arrays = {}
    for s, w in zip(scenarios, worlds, strict=True):
        arrays[_guide_key(s)] = guide_points(w, guidance)
        arrays[_guide_key(s) + _PLANNED] = np.array(guide_plan(w, guidance) is not None)
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def _guides(path: str, scenarios: tuple[str, ...]) -> list[RobotPaths]:
    """The stored guides of the scenarios, read once per process.

    Raises:
        RunError: For a guides file that is unreadable or lacks a scenario.
    """
    key = (path, scenarios)
    if key not in _GUIDES:
        try:
            with np.load(path) as z:
                _GUIDES[key] = [RobotPaths.of(np.asarray(z[_guide_key(s)], dtype=float),
                                              SPACING_M) for s in scenarios]
                # a file from before the flag: a plan has more samples than a straight line
                _PLANNED_OF[key] = [bool(z[_guide_key(s) + _PLANNED])
                                    if _guide_key(s) + _PLANNED in z.files
                                    else len(p.along) > 2
                                    for s, p in zip(scenarios, _GUIDES[key], strict=True)]
        except (OSError, ValueError, KeyError, EOFError) as exc:
            raise RunError(f"{path}: unreadable plans of the training maps ({exc}); delete "
                           "it and resume to plan them again") from None
    return _GUIDES[key]


def _heeding(path: str, scenarios: tuple[str, ...], worlds: list[World]) -> list[RobotPaths]:
    """The stored guides with the clearance that ``heed_below_plan_m`` reads, once per
    process."""
    key = (path, scenarios)
    if key not in _HEEDING:
        paths = _guides(path, scenarios)
        _HEEDING[key] = [heeding(p, w, planned) for p, w, planned
                         in zip(paths, worlds, _PLANNED_OF[key], strict=True)]
    return _HEEDING[key]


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
        guidance: Steer every robot along its map's plan (a guided GFS), or None (reactive).
        guides: The .npz of the plans' robot paths, one per scenario (`write_guides`);
            needed with ``guidance`` or ``map_cap``.
        map_cap: Per-map terms in plan lengths, each map's penalties capped at this many
            (None: the plain sums in metres, the paper's fitness).
        replanning: With ``guidance``, every team re-plans as its robots learn the ground
            (`testbed.control.replanning`: the orbital world's controller), its first plan
            made on its map's prior; None: it follows the stored plan.
    """

    scenarios: tuple[str, ...]
    physics: str = "mujoco"
    penalties: Penalties = field(default_factory=Penalties)
    universes: Universes = field(default_factory=Universes)
    stall: StallRule | None = field(default_factory=StallRule)
    guidance: Guidance | None = None
    guides: str | None = None
    map_cap: float | None = None
    replanning: Replanning | None = None

    def __post_init__(self) -> None:
        if (self.guidance is not None or self.map_cap is not None) and self.guides is None:
            raise ValueError("a guided or per-map objective needs its guides (write_guides)")
        if self.replanning is not None and self.guidance is None:
            raise ValueError("a re-planning objective needs a guidance (a guided GFS)")

    def _paths(self) -> list[RobotPaths]:
        return _guides(self.guides, self.scenarios)  # type: ignore[arg-type]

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
            gd = self.guidance
            if gd is not None and self.replanning is not None:  # each team plans on its prior
                ctrl = GuidedController(ctrl, gd, replanning=self.replanning).bind(batch)
            elif gd is not None:
                paths = self._paths() if gd.heed_below_plan_m is None else \
                    _heeding(self.guides, self.scenarios, worlds)  # type: ignore[arg-type]
                ctrl = steer(ctrl, [paths[j] for _ in range(n_g) for j in group], gd, batch)
            done = run_episodes(batch, ctrl, self.physics, stall=self.stall,
                                energy=bool(self.penalties.energy_per_kj))
            for i, result in enumerate(done):
                k, j = divmod(i, len(group))
                results[k * n_s + group[j]] = result
        return [w for _ in range(n_g) for w in worlds], results  # type: ignore[return-value]

    def __call__(self, genomes: np.ndarray) -> list[Evaluation]:
        """One Evaluation per genome: fitness = sum of the terms over the scenarios (each
        carrying an equal share of the chunk's mj_step time)."""
        from testbed.sim.physics.mujoco import STEP_TIMER

        before = STEP_TIMER["seconds"]
        worlds, results = self.episodes(genomes)
        n_s = len(self.scenarios)
        share = (STEP_TIMER["seconds"] - before) / max(1, len(results) // n_s)
        paths = self._paths() if self.guides is not None else []
        lengths = ([float(p.along[-1].sum()) or 1.0 for p in paths]
                   if self.map_cap is not None else None)
        track = self.penalties.tracking_per_m if self.guidance is not None else 0.0
        out = []
        for k in range(len(results) // n_s):
            total = dict.fromkeys(TERM_NAMES, 0.0)
            for j in range(n_s):
                result = results[k * n_s + j]
                terms = episode_terms(result, worlds[k * n_s + j], self.penalties)
                if track and result.t.size:
                    terms["tracking"] = track * float(
                        paths[j].off_path(result.robot_pos).mean(axis=0).sum())
                if lengths is not None:
                    terms = normalized_terms(terms, lengths[j], self.map_cap)  # type: ignore[arg-type]
                for name, value in terms.items():
                    total[name] += value
            out.append(Evaluation(fitness=sum(total.values()), terms=total, physics_s=share))
        return out


def scenario_paths(paths: Sequence[Path]) -> tuple[str, ...]:
    """Absolute path strings (the objective's cache key, stable across processes)."""
    return tuple(str(Path(p).resolve()) for p in paths)
