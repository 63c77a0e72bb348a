"""The report: scenarios in MuJoCo for a controller and the APF baseline, with the paper's
numbers beside each row, every figure, shortest-path references and optional videos."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from testbed import _repo
from testbed._format import against
from testbed._io import json_safe
from testbed.control.base import Controller
from testbed.control.files import with_baseline
from testbed.episodes.metrics import TIMEOUT_KINDS, EpisodeMetrics, episode_metrics
from testbed.episodes.runner import run_episode
from testbed.results.figures import episode_figures, terrain_figure
from testbed.results.paper import PAPER, paper_ratio
from testbed.scenario.load import output_names
from testbed.scenario.reachability import (
    check_scenario_map,
    grid_fine_enough,
    world_clearance_ratios,
)
from testbed.sim.world import World

_HEADER = ("| scenario | controller | success | collision | path [m] | path / straight | "
           "min d_o [m] | max abs roll [deg] | max abs pitch [deg] | energy [kJ] | "
           "energy per m [J/m] | internal force p95 [N] | "
           "max final error [m] | time [s] | meets the paper |")
_NOTES = [
    "* paper rows: the paper reports success without collision, roll and pitch within "
    "3 deg and every robot in tolerance for all five; its path lengths are Section 4's",
    "* meets the paper: success, no collision, roll and pitch under the limit, and path / "
    "straight no more than the paper's",
    "* shortest collision-free paths: each robot's shortest path keeping the collision "
    "threshold (a 32-direction grid geodesic, high by at most 1.3%), summed; no "
    "controller can do better by more than that error",
    "* rigid team: the robots bolted to the object, every one more than the collision "
    "threshold from obstacles; N times the shortest path of their mean through the points "
    "where some yaw is clear (testbed.scenario.reachability.team_clearance_ratios), an "
    "estimate that sees gaps too narrow for the object",
]


def meets_paper(m: EpisodeMetrics, max_tilt_deg: float) -> bool | None:
    """Whether an episode meets everything the paper reports for its scenario (None: no row).

    Success (every robot within tolerance), no collision, |roll| and |pitch| below the limit,
    and a path no longer, relative to the straight-line sum, than the paper's.
    """
    if m.scenario not in PAPER:
        return None
    return bool(m.success and not m.collided and m.max_abs_roll_deg < max_tilt_deg
                and m.max_abs_pitch_deg < max_tilt_deg
                and m.path_ratio <= paper_ratio(m.scenario))


def _row(scenario: str, label: str, m: EpisodeMetrics, meets: bool | None, world: World
         ) -> str:
    """A table row; a value shown beside a limit has enough digits for its verdict."""
    energy = "-" if m.energy_j is None else f"{m.energy_j / 1000:.1f}"
    per_m = "-" if m.energy_per_m_j is None else f"{m.energy_per_m_j:.0f}"
    squeeze = "-" if m.internal_force_p95_n is None else f"{m.internal_force_p95_n:.0f}"
    verdict = "-" if meets is None else ("yes" if meets else "no")
    lim = world.scenario.limits
    ratio = (against(m.path_ratio, paper_ratio(m.scenario), 3) if m.scenario in PAPER
             else f"{m.path_ratio:.3f}")
    return (f"| {scenario} | {label} | {'yes' if m.success else 'no'} ({m.end_label}) | "
            f"{'yes' if m.collided else 'no'} | {m.path_length_total_m:.2f} | "
            f"{ratio} | {against(m.min_obstacle_distance_m, lim.collision_threshold_m)} | "
            f"{against(m.max_abs_roll_deg, lim.max_tilt_deg)} | "
            f"{against(m.max_abs_pitch_deg, lim.max_tilt_deg)} | {energy} | {per_m} | "
            f"{squeeze} | "
            f"{against(max(m.final_error_m), lim.target_tolerance_m, 3)} | "
            f"{m.time_s:.1f} | {verdict} |")


def _paper_row(name: str) -> str:
    path, straight = PAPER[name]
    return (f"| {name} | paper (Choi & Kim) | yes | no | {path:.2f} | {path / straight:.3f} | "
            "> 1 | < 3 | < 3 | - | - | - | < 0.2 | - | - |")


def _reference_row(name: str, label: str, ratio: float, straight: float, min_do: str) -> str:
    """A row for a shortest-path reference (no episode behind it)."""
    if not math.isfinite(ratio):  # NaN: not computed; inf: no collision-free path
        path = "not computed (map too large, or cells too coarse)" if math.isnan(ratio) else "none"
        return f"| {name} | {label} | - | - | {path} | " + "- | " * 9 + "- |"
    return (f"| {name} | {label} | - | no | {ratio * straight:.2f} | {ratio:.3f} | {min_do} | "
            "- | - | - | - | - | 0 | - | - |")


def team_ratio(world: World) -> float:
    """The rigid-team path estimate at the collision threshold (see
    :func:`testbed.scenario.reachability.team_clearance_ratios`); NaN where the map is too
    large to search on a grid of half its cell size (at least 0.25 m), or its cells are too
    coarse for the paths."""
    sc = world.scenario
    spacing = max(0.25, 0.5 * min(world.tmap.dx, world.tmap.dy))
    if not grid_fine_enough(world.tmap.dx, world.tmap.dy, sc.team.initial, sc.team.target):
        return math.nan
    try:
        return float(world_clearance_ratios(world, [sc.limits.collision_threshold_m],
                                            spacing_m=spacing)[0])
    except ValueError:
        return math.nan


def _render(scenario: Path, history: Path, out: Path) -> None:
    """Film a stored episode with `python -m testbed.render` (its own process picks the GL)."""
    cmd = [sys.executable, "-m", "testbed.render", "--scenario", str(scenario), "--history",
           str(history), "--camera", "chase", "--fps", "10", "--width", "640", "--height",
           "368", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        lines = proc.stderr.strip().splitlines() or ["failed"]
        print(f"warning: video {out.name}: {lines[-1]}", file=sys.stderr)


@dataclass
class _Tables:
    """What the report gathers, scenario by scenario."""

    rows: list[str] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    terrains: dict[str, Path] = field(default_factory=dict)


def _scenario_rows(tables: _Tables, world: World, path: Path, folder: str,
                   runs: list[tuple[str, Controller]], out: Path, videos: bool) -> None:
    """Run every controller on one world; add its rows, metrics, notes and figures."""
    name = world.scenario.name
    key = repr(world.scenario.terrain)
    if key not in tables.terrains:
        tables.terrains[key] = terrain_figure(world, out / f"terrain_{folder}.png")
    straight = 0.0
    for label, ctrl in runs:
        result = run_episode(world, ctrl, "mujoco", exact_energy=True)
        m = episode_metrics(result, world)
        meets = meets_paper(m, world.scenario.limits.max_tilt_deg)
        where = out / folder / label
        episode_figures(result, world, where)
        np.savez_compressed(where / "history.npz", **result.to_npz_dict())
        if videos and label == runs[0][0]:
            _render(path, where / "history.npz", where / "video.mp4")
        tables.metrics[f"{folder}/{label}"] = {**m.to_dict(), "meets_paper": meets}
        shown = label if label == "apf" else (
            "guided GFS" if getattr(ctrl, "name", "") == "gfs-guided" else "trained GFS")
        if not m.success:
            tables.notes.append(f"* {folder}, {shown}: {m.end_note()}")
        tables.rows.append(_row(folder, shown, m, meets, world))
        straight = m.straight_line_total_m
    optimum = check_scenario_map(world).shortest_ratio
    tables.metrics[f"{folder}/shortest_ratio"] = optimum
    tables.rows.append(_reference_row(folder, "shortest collision-free paths", optimum,
                                      straight, ">= 1"))
    team = team_ratio(world)
    tables.metrics[f"{folder}/team_ratio"] = team
    thr = world.scenario.limits.collision_threshold_m
    tables.rows.append(_reference_row(folder, f"rigid team, {thr:g} m clearance (estimate)",
                                      team, straight, f"> {thr:g}"))
    if name in PAPER:
        tables.rows.append(_paper_row(name))


def _trained_line(source: str) -> list[str]:
    """A line on how a controller file's controller was trained (none for a built-in)."""
    if Path(source).suffix != ".json" or not Path(source).is_file():
        return []
    try:
        tr = json.loads(Path(source).read_text()).get("training", {})
    except (OSError, ValueError):
        return []
    return [f"* trained on {', '.join(tr.get('scenarios', []))} with "
            f"{tr.get('physics', '?')} physics, seed {tr.get('seed', '?')}, "
            f"{tr.get('generations_run', '?')} generations"]


def write_report(controller: Controller, source: str, worlds: Sequence[World],
                 paths: Sequence[Path], out: Path, videos: bool = False,
                 paper_scenarios: bool = True,
                 on_scenario: Callable[[int, int], None] | None = None) -> Path:
    """Run the controller and the APF baseline on every world; write everything into ``out``
    (which must exist): summary.md, metrics.json, terrain and episode figures, histories and
    (with ``videos``) the controller's videos.

    Args:
        controller: The controller to report on.
        source: Where it came from (for the summary).
        worlds: The scenarios' worlds.
        paths: Their scenario files (the videos are made from them).
        out: Output folder.
        videos: Also film the controller's episodes.
        paper_scenarios: Whether these are the paper's five (for the title).
        on_scenario: Progress callback (scenarios done, scenarios).

    Returns:
        The path of summary.md.
    """
    tables = _Tables()
    folders = output_names([w.scenario.name for w in worlds])
    runs = with_baseline(controller)
    for i, (path, world, folder) in enumerate(zip(paths, worlds, folders, strict=True)):
        _scenario_rows(tables, world, path, folder, runs, out, videos)
        if on_scenario is not None:
            on_scenario(i + 1, len(worlds))
    (out / "metrics.json").write_text(json.dumps(json_safe(tables.metrics), indent=2) + "\n")
    versions = _repo.package_versions()
    lines = [
        "# testbed report: "
        + ("the paper's scenarios" if paper_scenarios else "the given scenarios")
        + " in MuJoCo",
        "",
        f"* controller: `{source}`",
        *_trained_line(source),
        "* episodes: MuJoCo, seedless (deterministic); the APF baseline is hand-tuned",
        "* versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()),
        *_NOTES,
        "",
        _HEADER,
        "| " + " | ".join("---" for _ in _HEADER.split("|")[1:-1]) + " |",
        *tables.rows,
        "",
        *([f"Episodes that did not succeed ({TIMEOUT_KINDS}):", "", *tables.notes, ""]
          if tables.notes else []),
        "Figures: `terrain_*.png` (elevation in 3-D and the traversability map), and per "
        "scenario and controller `trajectory.png`, `positions.png`, `obstacle_distance.png`, "
        "`attitude.png`, `history.npz` (and `video.mp4` with `--videos`).",
    ]
    summary = out / "summary.md"
    summary.write_text("\n".join(lines) + "\n")
    return summary
