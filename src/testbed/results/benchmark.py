"""The benchmark: controllers on many generated maps (and given scenarios), against the planner.

Each map gets the centralized planner's plan (`testbed.planning.lattice`, every robot more
than the collision threshold from obstacles and the map's edge), the yardstick: every
controller's path is reported as a ratio to the plan's. Then every controller runs one
episode on it: the shipped GFS controllers, the APF baseline, and the planner itself (each
robot tracking its own path of the plan, `testbed.planning.follow`). Maps run in chunks, in
lockstep within a chunk, on an executor; a free worker takes the next chunk at once, and every
finished chunk is appended to ``rows.jsonl``, so an interrupted run resumes where it stopped.

On the ``orbital`` world the generated maps have rocks on their truth, the small ones off the
team's prior map, and a finite sensing range (`testbed.scenario.generate.orbital_world`); the
yardstick knows every rock, and a second planner row, ``planner-prior``, tracks the prior's plan.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from testbed._io import atomic_write_json, atomic_write_text, json_safe
from testbed.control.base import Controller
from testbed.control.gfs import GFSController
from testbed.control.guided import GuidedController
from testbed.episodes.faults import Fault, fault_record
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episodes
from testbed.errors import RunError
from testbed.planning.follow import PlanFollower, TimedPath
from testbed.planning.lattice import Plan
from testbed.results.benchmark_tables import (
    common_ratios,
    controller_stats,
    plots,
    summary,
    world_record,
)
from testbed.results.rows import ROWS, append_rows, in_order, item_label, read_rows
from testbed.results.yardstick import plan_for, way_slack, yardstick
from testbed.scenario.generate import ORBITAL_ABUNDANCE, ORBITAL_RANGE_M
from testbed.sim.world import World
from testbed.training.executors import as_finished

GUIDED = "guided:"  # a controller source "guided:FILE": that GFS, guided by each map's plan
SETTINGS = "settings.json"
PLANNER = "planner"
PLANNER_PRIOR = "planner-prior"  # the plan made on the prior map, tracked blind to the rest
WORLDS = ("known", "orbital")  # the generated maps as they are, or with unmapped rocks
PLAN_SPEED_MPS = 1.0  # the plan follower's fastest robot [m/s]
# how a row's energy_j was measured: the actuators' positive work integrated every physics
# step, the same number evaluate and report print for the episode (rows of earlier runs,
# which sampled the power once per control step, have no such field)
ENERGY_METHOD = "integrated"


@dataclass(frozen=True)
class BenchmarkSettings:
    """What a benchmark run measures (a resume must ask for the same).

    Attributes:
        maps: Generated maps, seeds ``seed .. seed + maps - 1``.
        seed: The first map's seed.
        scenarios: Scenario files that count as maps too (absolute paths).
        controllers: Controller names -> where they come from (``apf``, a file, or
            ``guided:FILE``: that GFS steered along each map's plan).
        physics: "mujoco" or "kinematic".
        chunk: Maps per lockstep batch.
        spacing_m: The planner's lattice spacing in [m].
        headings: The planner's yaws over a turn.
        map_size_m: Side of the generated maps in [m] (their relief and distances scale).
        fault: An injected fault, ``KIND[=VALUE]`` (`testbed.episodes.faults`; its draws
            come from ``seed`` and each map's name), on every controller; None for none.
        team: A scenario file whose box and robots' places the generated maps use (an
            absolute path); None for the default four robots on a 2 m square.
        world: "known" (the generated maps as they are: the team knows the truth) or
            "orbital" (rocks on their truth, the small ones off the prior map, and a
            finite sensing range; scenario files run as they are either way).
        rock_abundance: The orbital world's rock abundance k, in [0, 1].
        sensing_range_m: The orbital world's sensing range in [m].
    """

    maps: int = 100
    seed: int = 5000
    scenarios: tuple[str, ...] = ()
    controllers: tuple[tuple[str, str], ...] = ()
    physics: str = "mujoco"
    chunk: int = 8
    spacing_m: float = 1.0
    headings: int = 32
    map_size_m: float = 100.0
    fault: str | None = None
    team: str | None = None
    world: str = "known"
    rock_abundance: float = ORBITAL_ABUNDANCE
    sensing_range_m: float = ORBITAL_RANGE_M

    def __post_init__(self) -> None:
        if self.world not in WORLDS:
            raise RunError(f"world {self.world!r} is not one of {', '.join(WORLDS)}")

    @property
    def orbital(self) -> bool:
        """Whether the generated maps are the orbital world's."""
        return self.world == "orbital"

    def planner_rows(self) -> list[str]:
        """The planner rows: PLANNER_PRIOR (on the orbital world), then PLANNER."""
        return [PLANNER_PRIOR, PLANNER] if self.orbital else [PLANNER]

    def to_dict(self) -> dict[str, Any]:
        """As settings.json holds it."""
        d = asdict(self)
        d["scenarios"], d["controllers"] = list(self.scenarios), [list(c) for c in
                                                                  self.controllers]
        return d


def _row(name: str, world: World, metrics: Any, plan: Plan | None, wall_s: float  # noqa: ANN401
         ) -> dict[str, Any]:
    ratio = metrics.path_length_total_m / plan.length_m if plan is not None else math.nan
    return {"controller": name, "map": world.scenario.name, "success": metrics.success,
            "reached": metrics.reached, "reason": metrics.reason,
            "timeout_kind": metrics.timeout_kind, "collided": metrics.collided,
            "tilt_violation": not metrics.within_tilt_limit,
            "max_tilt_deg": max(metrics.max_abs_roll_deg, metrics.max_abs_pitch_deg),
            "path_length_m": metrics.path_length_total_m,
            "ratio_to_planner": ratio if metrics.success else math.nan,
            "energy_j": metrics.energy_j, "energy_per_m_j": metrics.energy_per_m_j,
            "internal_force_p95_n": metrics.internal_force_p95_n, "time_s": metrics.time_s,
            "wall_s": wall_s, "replans": (metrics.link or {}).get("replans"),
            "energy_method": ENERGY_METHOD}


@dataclass(frozen=True)
class ChunkTask:
    """A chunk of maps for one worker (picklable): how to build them and what to run.

    Attributes:
        items: ("seed", n) for a generated map or ("file", path) for a scenario file.
        settings: The run's settings.
    """

    items: tuple[tuple[str, Any], ...]
    settings: BenchmarkSettings

    def __call__(self, _: Any = None) -> list[dict[str, Any]]:  # noqa: ANN401
        """Build the chunk's worlds, plan, run every controller; one row per episode."""
        from testbed.control.files import load_controller
        from testbed.sim.world import load_world

        s = self.settings
        worlds = [self._generated(v) if kind == "seed" else load_world(v)
                  for kind, v in self.items]
        labels = [item_label(item) for item in self.items]
        t0 = time.perf_counter()
        made = [yardstick(w, s.spacing_m, s.headings) for w in worlds]
        plans = [p for p, _ in made]
        plan_s = (time.perf_counter() - t0) / len(worlds)
        priors = [plan_for(w, s.spacing_m, s.headings, prior=True) if s.orbital else None
                  for w in worlds]
        rows = [{**_map_row(w, p, plan_s), "plan_spacing_m": spacing,
                 **(_orbital_row(w, q, way_slack(w, spacing, s.spacing_m, s.headings))
                    if s.orbital else {}), "item": label}
                for w, (p, spacing), q, label in zip(worlds, made, priors, labels, strict=True)]
        by_map = {w.scenario.name: p for w, p in zip(worlds, plans, strict=True)}
        by_prior = {w.scenario.name: q for w, q in zip(worlds, priors, strict=True)}
        named = [(name, as_guided(load_controller(source.removeprefix(GUIDED))[0],
                                source.startswith(GUIDED)))
                 for name, source in self.settings.controllers]
        run = {"physics": self.settings.physics, "fault_seed": self.settings.seed,
               "exact_energy": True,  # the work of every physics step, as evaluate's
               "fault": None if self.settings.fault is None else Fault.parse(self.settings.fault)}
        for batch in _compatible(worlds):
            for name, ctrl in named:  # a guided GFS plans each map itself, with its margin
                rows += _episodes(name, ctrl, batch, by_map, run)
            for name in self.settings.planner_rows():  # each robot tracks its path of a plan
                made = by_prior if name == PLANNER_PRIOR else by_map
                planned = [w for w in batch if made[w.scenario.name] is not None]
                if planned:  # path ratios against the yardstick's plan, as every row's
                    follower = PlanFollower([TimedPath.of(made[w.scenario.name],
                                                          PLAN_SPEED_MPS) for w in planned])
                    rows += _episodes(name, follower, planned, by_map, run)
        return [json_safe(r) for r in rows]

    def _generated(self, seed: int) -> World:
        """Generated map ``seed``'s world (the orbital world's, with ``world`` orbital)."""
        from testbed.scenario.generate import TeamShape, generate, map_spec, orbital_world
        from testbed.sim.world import load_world

        s = self.settings
        team = None if s.team is None else TeamShape.of(load_world(s.team))
        made = generate(seed, map_spec(seed, s.map_size_m, team))
        return orbital_world(made, s.rock_abundance, s.sensing_range_m) if s.orbital \
            else made.world


def as_guided(ctrl: Controller, guided: bool) -> Controller:
    """A controller, or for ``guided:FILE`` that file's GFS with the default guidance.

    Raises:
        RunError: For ``guided:`` on a controller that is not a GFS.
    """
    if guided and isinstance(ctrl, GFSController):
        return GuidedController(ctrl)
    if guided and not isinstance(ctrl, GuidedController):
        raise RunError(f"guided: needs a GFS controller file, not {ctrl.name}")
    return ctrl


def _map_row(world: World, plan: Plan | None, plan_s: float) -> dict[str, Any]:
    """What a map is: its obstacles, the team's turn and distance, and its plan."""
    lay = world.layout
    turn = math.degrees(math.remainder(lay.goal.yaw - lay.start.yaw, 2 * math.pi))
    return {"controller": "map", "map": world.scenario.name,
            "obstacle_share": float(world.tmap.obstacles.mean()), "turn_deg": turn,
            "distance_m": float(math.hypot(lay.goal.x - lay.start.x, lay.goal.y - lay.start.y)),
            "plan_found": plan is not None,
            "plan_length_m": None if plan is None else plan.length_m,
            "plan_min_clearance_m": None if plan is None else plan.min_clearance_m,
            "plan_slack_m": None if plan is None else
            plan.min_clearance_m - world.scenario.limits.collision_threshold_m,
            "plan_wall_s": plan_s}


def _orbital_row(world: World, prior_plan: Plan | None, slack: float | None
                 ) -> dict[str, Any]:
    """What the orbital world adds to a map's row: the prior's obstacles, the rocks (all,
    and those off the prior), whether the prior has a plan, and the room the truth's widest
    way leaves (`testbed.results.yardstick.way_slack`)."""
    return {"way_slack_m": slack,
            "prior_obstacle_share": float(world.prior_tmap.obstacles.mean()),
            "rocks": 0 if world.rocks is None else len(world.rocks),
            "unmapped_rocks": 0 if world.unmapped_rocks is None else len(world.unmapped_rocks),
            "prior_plan_found": prior_plan is not None,
            "prior_plan_length_m": None if prior_plan is None else prior_plan.length_m}


def _episodes(name: str, ctrl: Controller, batch: list[World], plans: dict[str, Plan | None],
              run: dict[str, Any]) -> list[dict[str, Any]]:
    t0 = time.perf_counter()
    results = run_episodes(batch, ctrl, **run)
    wall = (time.perf_counter() - t0) / len(batch)
    fault = run["fault"]
    return [{**_row(name, w, episode_metrics(r, w), plans[w.scenario.name], wall),
             **({} if fault is None else fault_record(fault, run["fault_seed"], w))}
            for w, r in zip(batch, results, strict=True)]


def _compatible(worlds: list[World]) -> list[list[World]]:
    """Worlds that can share a lockstep batch (team size, simulation settings), in order."""
    groups: dict[tuple, list[World]] = {}
    for w in worlds:
        groups.setdefault((w.n_robots, w.scenario.simulation), []).append(w)
    return list(groups.values())


# --- a run: chunks, resume, summary -------------------------------------------------------


def controller_hashes(settings: BenchmarkSettings) -> dict[str, str]:
    """SHA-256 of each controller file of a run, by controller name: the JSON file, or the
    Python file that defines a factory (a built-in's too)."""
    from testbed._repo import file_sha256
    from testbed.control.files import source_file

    paths = {name: source_file(source.removeprefix(GUIDED))
             for name, source in settings.controllers}
    return {name: file_sha256(path) for name, path in paths.items() if path is not None}


def provenance(settings: BenchmarkSettings) -> dict[str, Any]:
    """What a reader needs to trace a benchmark's numbers: the controller files' SHA-256, the
    commit (with "+local changes" for a dirty tree), the package versions and the CPU."""
    from testbed._repo import cpu_model, git_commit, package_versions

    return {"controller_sha256": controller_hashes(settings), "commit": git_commit(),
            "versions": package_versions(), "cpu": cpu_model()}


def _check_settings(out: Path, settings: BenchmarkSettings) -> None:
    """Record the settings and the controller files' hashes, or refuse a resume that asks for
    other settings or whose controller files changed since its start."""
    path = out / SETTINGS
    hashes = controller_hashes(settings)
    if path.exists():
        try:
            saved = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise RunError(f"{path}: corrupt benchmark settings ({exc})") from None
        saved.setdefault("fault", None)  # a run from before faults had none
        saved.setdefault("team", None)  # nor teams
        for key in ("world", "rock_abundance", "sensing_range_m"):  # nor worlds
            saved.setdefault(key, getattr(BenchmarkSettings(), key))
        recorded = saved.pop("controller_sha256", None)  # nor hashes: nothing to check
        if saved != settings.to_dict():
            differ = sorted(k for k in saved if saved.get(k) != settings.to_dict().get(k))
            raise RunError(f"{out}: holds a benchmark with other settings ({', '.join(differ)}"
                           "); choose another --out")
        changed = sorted(n for n in hashes if recorded is not None
                         and recorded.get(n) != hashes[n])
        if changed:
            raise RunError(f"{out}: the controller file of {', '.join(changed)} changed since "
                           "this benchmark began; choose another --out")
    else:
        atomic_write_json(path, {**settings.to_dict(), "controller_sha256": hashes})


def run_benchmark(settings: BenchmarkSettings, out: Path, executor: Any,  # noqa: ANN401
                  on_progress: Callable[[list[dict[str, Any]], int], None] | None = None
                  ) -> dict[str, Any]:
    """Run (or resume) a benchmark into ``out`` (which must exist) and write its results.

    Returns:
        The summary (benchmark.json's document).
    """
    _check_settings(out, settings)
    began = provenance(settings)  # the code and machine as the run (or its resume) began
    rows = read_rows(out)
    if (out / ROWS).exists():  # drop a line cut by a kill, so that new rows follow sound ones
        atomic_write_text(out / ROWS, "".join(json.dumps(r) + "\n" for r in rows))
    done = {r["item"] for r in rows if r["controller"] == "map"}
    items = [("seed", settings.seed + i) for i in range(settings.maps)]
    items += [("file", path) for path in settings.scenarios]
    todo = [item for item in items if item_label(item) not in done]
    chunks = [tuple(todo[i:i + settings.chunk]) for i in range(0, len(todo), settings.chunk)]
    if on_progress is not None:
        on_progress(rows, len(items))
    tasks = [ChunkTask(c, settings) for c in chunks]
    for _, new in as_finished(executor, _run_task, tasks):  # each as it ends, in any order
        append_rows(out, new)
        rows += new
        if on_progress is not None:
            on_progress(rows, len(items))
    return write_results(in_order(rows, items), settings, out, began)


def _run_task(task: ChunkTask) -> list[dict[str, Any]]:
    return task()


def energy_method(rows: list[dict[str, Any]]) -> str:
    """How the episodes' energies were measured: "integrated" (every physics step),
    "sampled" (the power once per control step, as runs before the field were: it reads 1.0
    to 2.9 times below the integrated work, by controller) or "mixed" (a run resumed across
    the change)."""
    methods = {r.get("energy_method", "sampled") for r in rows if r["controller"] != "map"}
    return methods.pop() if len(methods) == 1 else "mixed" if methods else ENERGY_METHOD


def write_results(rows: list[dict[str, Any]], settings: BenchmarkSettings, out: Path,
                  began: dict[str, Any] | None = None) -> dict[str, Any]:
    """benchmark.json, summary.md and the plots, from the rows of every map (``began``: the
    provenance as the run began; default: as it ends)."""
    maps = [r for r in rows if r["controller"] == "map"]
    names = [name for name, _ in settings.controllers] + settings.planner_rows()
    doc = {"controllers": controller_stats(rows, names, maps),
           "common": common_ratios(rows, names),
           "fault": settings.fault, "world": world_record(settings.to_dict()), "maps": len(maps),
           "plans_found": sum(bool(m["plan_found"]) for m in maps),
           "energy_method": energy_method(rows),
           "settings": settings.to_dict(), "provenance": began or provenance(settings),
           "map_rows": maps}
    atomic_write_json(out / "benchmark.json", json_safe(doc))
    (out / "summary.md").write_text(summary(doc))
    plots(rows, names, out)
    return doc
