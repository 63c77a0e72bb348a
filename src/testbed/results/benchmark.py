"""The benchmark: controllers on many generated maps (and given scenarios), against the planner.

Each map gets the centralized planner's plan (`testbed.planning.lattice`, every robot more
than the collision threshold from obstacles and the map's edge), the yardstick: every
controller's path is reported as a ratio to the plan's. Then every controller runs one
episode on it: the shipped GFS controllers, the APF baseline, and the planner itself (each
robot tracking its own path of the plan, `testbed.planning.follow`). Maps run in chunks, in
lockstep within a chunk, on an executor; every finished chunk is appended to ``rows.jsonl``,
so an interrupted run resumes where it stopped.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from testbed._io import atomic_write_json, atomic_write_text, json_safe
from testbed.control.base import Controller
from testbed.control.gfs import GFSController
from testbed.control.guided import GuidedController
from testbed.episodes.faults import Fault, fault_record
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episodes
from testbed.errors import RunError
from testbed.planning.follow import PlanFollower, TimedPath
from testbed.planning.lattice import LatticePlanner, Plan
from testbed.sim.world import World

ROWS = "rows.jsonl"
GUIDED = "guided:"  # a controller source "guided:FILE": that GFS, guided by each map's plan
SETTINGS = "settings.json"
PLANNER = "planner"
PLAN_SPEED_MPS = 1.0  # the plan follower's fastest robot [m/s]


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

    def to_dict(self) -> dict[str, Any]:
        """As settings.json holds it."""
        d = asdict(self)
        d["scenarios"], d["controllers"] = list(self.scenarios), [list(c) for c in
                                                                  self.controllers]
        return d


def plan_for(world: World, spacing_m: float = 1.0, headings: int = 32) -> Plan | None:
    """The yardstick plan of a world's scenario (every robot more than the collision
    threshold from obstacles and the map's edge), or None where there is none."""
    planner = LatticePlanner(world.tmap, world.layout.offsets,
                             world.scenario.limits.collision_threshold_m, spacing_m, headings)
    return planner.plan(world.layout.start, world.layout.goal)


def rigid_ratio(world: World) -> float:
    """The yardstick plan's total robot path over the straight lines' (inf without a plan):
    the rigid team's shortest collision-free detour, as issue 16's test-map criterion reads it."""
    plan = plan_for(world)
    straight = float(np.linalg.norm(world.scenario.team.target - world.start_positions(),
                                    axis=1).sum())
    return plan.length_m / straight if plan is not None else math.inf


def _row(name: str, world: World, metrics: Any, plan: Plan | None, wall_s: float  # noqa: ANN401
         ) -> dict[str, Any]:
    lim = world.scenario.limits
    tilt = max(metrics.max_abs_roll_deg, metrics.max_abs_pitch_deg) >= lim.max_tilt_deg
    ratio = metrics.path_length_total_m / plan.length_m if plan is not None else math.nan
    return {"controller": name, "map": world.scenario.name, "success": metrics.success,
            "reason": metrics.reason, "timeout_kind": metrics.timeout_kind,
            "collided": metrics.collided, "tilt_violation": bool(tilt),
            "path_length_m": metrics.path_length_total_m,
            "ratio_to_planner": ratio if metrics.success else math.nan,
            "energy_j": metrics.energy_j, "time_s": metrics.time_s, "wall_s": wall_s}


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
        from testbed.scenario.generate import TeamShape, generate, map_spec
        from testbed.sim.world import load_world

        size = self.settings.map_size_m
        team = None if self.settings.team is None else TeamShape.of(load_world(
            self.settings.team))
        worlds = [generate(v, map_spec(v, size, team)).world if kind == "seed"
                  else load_world(v) for kind, v in self.items]
        labels = [item_label(item) for item in self.items]
        t0 = time.perf_counter()
        plans = [plan_for(w, self.settings.spacing_m, self.settings.headings) for w in worlds]
        plan_s = (time.perf_counter() - t0) / len(worlds)
        rows = [{**_map_row(w, p, plan_s), "item": label}
                for w, p, label in zip(worlds, plans, labels, strict=True)]
        by_map = {w.scenario.name: p for w, p in zip(worlds, plans, strict=True)}
        named = [(name, as_guided(load_controller(source.removeprefix(GUIDED))[0],
                                source.startswith(GUIDED)))
                 for name, source in self.settings.controllers]
        run = {"physics": self.settings.physics, "fault_seed": self.settings.seed,
               "fault": None if self.settings.fault is None else Fault.parse(self.settings.fault)}
        for batch in _compatible(worlds):
            for name, ctrl in named:  # a guided GFS plans each map itself, with its margin
                rows += _episodes(name, ctrl, batch, by_map, run)
            planned = [w for w in batch if by_map[w.scenario.name] is not None]
            if planned:  # the planner's own runs: each robot tracks its path of the plan
                follower = PlanFollower([TimedPath.of(by_map[w.scenario.name], PLAN_SPEED_MPS)
                                         for w in planned])
                rows += _episodes(PLANNER, follower, planned, by_map, run)
        return [json_safe(r) for r in rows]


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
            "plan_wall_s": plan_s}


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


def read_rows(out: Path) -> list[dict[str, Any]]:
    """The rows a run has written so far (a line cut by a kill is dropped)."""
    path = out / ROWS
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            break
    return rows


def _append(out: Path, rows: list[dict[str, Any]]) -> None:
    with open(out / ROWS, "a", encoding="utf-8") as handle:
        handle.write("".join(json.dumps(r) + "\n" for r in rows))
        handle.flush()
        os.fsync(handle.fileno())


def _check_settings(out: Path, settings: BenchmarkSettings) -> None:
    """Record the settings, or refuse a resume that asks for other ones."""
    path = out / SETTINGS
    if path.exists():
        try:
            saved = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise RunError(f"{path}: corrupt benchmark settings ({exc})") from None
        saved.setdefault("fault", None)  # a run from before faults had none
        saved.setdefault("team", None)  # nor teams
        if saved != settings.to_dict():
            differ = sorted(k for k in saved if saved.get(k) != settings.to_dict().get(k))
            raise RunError(f"{out}: holds a benchmark with other settings ({', '.join(differ)}"
                           "); choose another --out")
    else:
        atomic_write_json(path, settings.to_dict())


def run_benchmark(settings: BenchmarkSettings, out: Path, executor: Any,  # noqa: ANN401
                  on_progress: Callable[[list[dict[str, Any]], int], None] | None = None
                  ) -> dict[str, Any]:
    """Run (or resume) a benchmark into ``out`` (which must exist) and write its results.

    Returns:
        The summary (benchmark.json's document).
    """
    _check_settings(out, settings)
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
    per_call = max(1, getattr(executor, "n_workers", 1))
    for i in range(0, len(chunks), per_call):
        tasks = [ChunkTask(c, settings) for c in chunks[i:i + per_call]]
        for new in executor.map_chunks(_run_task, tasks):
            _append(out, new)
            rows += new
        if on_progress is not None:
            on_progress(rows, len(items))
    return write_results(rows, settings, out)


def _run_task(task: ChunkTask) -> list[dict[str, Any]]:
    return task()


def item_label(item: tuple[str, Any]) -> str:
    """A map's label in the rows: ``seed:5000`` or ``file:/abs/path.toml``."""
    return f"{item[0]}:{item[1]}"


def wilson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a rate (scipy.stats.binomtest)."""
    from scipy.stats import binomtest

    if n == 0:
        return (0.0, 1.0)
    ci = binomtest(successes, n).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def _stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(rows)

    def rate(key: str) -> float:
        return sum(bool(r[key]) for r in rows) / n if n else math.nan

    ratios = np.array([r["ratio_to_planner"] for r in rows if r["success"]
                       and r["ratio_to_planner"] is not None], dtype=float)
    energy = np.array([r["energy_j"] for r in rows if r["energy_j"] is not None], dtype=float)
    successes = sum(bool(r["success"]) for r in rows)
    return {
        "n": n, "successes": successes, "success_rate": rate("success"),
        "success_ci95": list(wilson(successes, n)),
        "collision_rate": rate("collided"),
        "timeout_rate": sum(r["reason"] == "timeout" for r in rows) / n if n else math.nan,
        "tilt_violation_rate": rate("tilt_violation"),
        "ratio_to_planner_median": float(np.median(ratios)) if ratios.size else math.nan,
        "ratio_to_planner_p90": float(np.percentile(ratios, 90)) if ratios.size else math.nan,
        "energy_j_median": float(np.median(energy)) if energy.size else math.nan,
        "wall_s": float(sum(r["wall_s"] for r in rows)),
        "ends": dict(sorted(_count(r["reason"] + (f", {r['timeout_kind']}" if r["timeout_kind"]
                                                   else "") for r in rows).items())),
    }


def _count(values: Any) -> dict[str, int]:  # noqa: ANN401
    out: dict[str, int] = {}
    for v in values:
        out[v] = out.get(v, 0) + 1
    return out


def write_results(rows: list[dict[str, Any]], settings: BenchmarkSettings, out: Path
                  ) -> dict[str, Any]:
    """benchmark.json, summary.md and the plots, from the rows of every map."""
    from testbed._repo import package_versions

    maps = [r for r in rows if r["controller"] == "map"]
    names = [name for name, _ in settings.controllers] + [PLANNER]
    doc = {"controllers": {name: _stats([r for r in rows if r["controller"] == name])
                           for name in names},
           "fault": settings.fault, "maps": len(maps),
           "plans_found": sum(bool(m["plan_found"]) for m in maps),
           "settings": settings.to_dict(), "versions": package_versions(),
           "map_rows": maps}
    atomic_write_json(out / "benchmark.json", json_safe(doc))
    (out / "summary.md").write_text(_summary(doc))
    _plots(rows, names, out)
    return doc


def _summary(doc: dict[str, Any]) -> str:
    fault = (f", fault {doc['fault']}" if doc.get("fault") else "") + (
        f", team of {Path(doc['settings']['team']).name}" if doc["settings"].get("team") else "")
    lines = [f"# Benchmark: {doc['maps']} maps ({doc['settings']['physics']}{fault}), planner "
             f"plans found on {doc['plans_found']}", "",
             "| controller | success [95% CI] | collision | timeout | tilt over limit | "
             "path / planner's (median, p90) | energy [kJ] (median) | ends |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, s in doc["controllers"].items():
        low, high = s["success_ci95"]
        energy = s["energy_j_median"] / 1000 if s["energy_j_median"] == s["energy_j_median"] \
            else math.nan
        ends = ", ".join(f"{k} {v}" for k, v in s["ends"].items())
        lines.append(f"| {name} | {s['successes']}/{s['n']}, {s['success_rate']:.2f} "
                     f"[{low:.2f}, {high:.2f}] | {s['collision_rate']:.2f} | "
                     f"{s['timeout_rate']:.2f} | {s['tilt_violation_rate']:.2f} | "
                     f"{s['ratio_to_planner_median']:.3f}, {s['ratio_to_planner_p90']:.3f} | "
                     f"{energy:.1f} | {ends} |")
    lines += ["", "Ratios are over successful episodes: the controller's total robot path over "
              "the plan's (the centralized lattice planner, every robot more than the "
              "collision threshold from obstacles and the map's edge). The planner row is "
              "the robots tracking their paths of that plan."]
    return "\n".join(lines) + "\n"


def _plots(rows: list[dict[str, Any]], names: Sequence[str], out: Path) -> None:
    """ratios.png (distributions of path / planner's) and failures.png (ends by cause)."""
    from testbed.results.maps import plt

    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    data = [[r["ratio_to_planner"] for r in rows if r["controller"] == n and r["success"]
             and r["ratio_to_planner"] is not None] for n in names]
    ax.boxplot([d if d else [math.nan] for d in data], tick_labels=list(names))
    ax.set_ylabel("path / planner's path")
    ax.grid(alpha=0.3)
    ax.set_title("successful episodes")
    fig.savefig(out / "ratios.png", dpi=110)
    plt.close(fig)
    causes = ["success", "collision", "out_of_map", "timeout", "physics"]
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    bottom = np.zeros(len(names))
    for cause in causes:
        counts = np.array([sum(r["reason"] == cause for r in rows if r["controller"] == n)
                           for n in names], dtype=float)
        ax.bar(list(names), counts, bottom=bottom, label=cause)
        bottom += counts
    ax.set_ylabel("episodes")
    ax.legend(fontsize=8)
    ax.set_title("how the episodes ended")
    fig.savefig(out / "failures.png", dpi=110)
    plt.close(fig)
