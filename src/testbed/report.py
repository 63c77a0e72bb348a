"""CLI: ``python -m testbed.report``: the paper's five scenarios in MuJoCo, figures, summary."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from testbed._format import against
from testbed.cli import ArgParser, path_arg, prepare_out_dir, run_cli
from testbed.controllers import load_controller, with_baseline
from testbed.episode import run_episode
from testbed.evaluate import _json_safe, default_scenarios
from testbed.figures import episode_figures, terrain_figure
from testbed.metrics import TIMEOUT_KINDS, end_label, end_note, episode_metrics
from testbed.paper import PAPER, paper_ratio
from testbed.reachability import check_scenario_map, grid_fine_enough, world_clearance_ratios
from testbed.scenario import load_scenario, output_names
from testbed.train import package_versions
from testbed.world import World, build_world


def meets_paper(m: dict[str, Any], max_tilt_deg: float) -> bool | None:
    """Whether an episode meets everything the paper reports for its scenario (None: no row).

    Success (every robot within tolerance), no collision, |roll| and |pitch| below the limit,
    and a path no longer, relative to the straight-line sum, than the paper's.
    """
    if m["scenario"] not in PAPER:
        return None
    return bool(m["success"] and not m["collided"] and m["max_abs_roll_deg"] < max_tilt_deg
                and m["max_abs_pitch_deg"] < max_tilt_deg
                and m["path_ratio"] <= paper_ratio(m["scenario"]))


def _row(scenario: str, label: str, m: dict[str, Any], meets: bool | None, world: World
         ) -> str:
    """A table row; a value shown beside a limit has enough digits for its verdict."""
    energy = "-" if m["energy_j"] is None else f"{m['energy_j'] / 1000:.1f}"
    verdict = "-" if meets is None else ("yes" if meets else "no")
    lim = world.scenario.limits
    tilt = world.scenario.traversability.max_slope_deg
    ratio = (against(m["path_ratio"], paper_ratio(m["scenario"]), 3) if m["scenario"] in PAPER
             else f"{m['path_ratio']:.3f}")
    return (f"| {scenario} | {label} | {'yes' if m['success'] else 'no'} ({end_label(m)}) | "
            f"{'yes' if m['collided'] else 'no'} | {m['path_length_total_m']:.2f} | "
            f"{ratio} | {against(m['min_obstacle_distance_m'], lim.collision_threshold_m)} | "
            f"{against(m['max_abs_roll_deg'], tilt)} | {against(m['max_abs_pitch_deg'], tilt)} | "
            f"{energy} | {against(max(m['final_error_m']), lim.target_tolerance_m, 3)} | "
            f"{m['time_s']:.1f} | {verdict} |")


def _paper_row(name: str) -> str:
    path, straight = PAPER[name]
    return (f"| {name} | paper (Choi & Kim) | yes | no | {path:.2f} | {path / straight:.3f} | "
            "> 1 | < 3 | < 3 | - | < 0.2 | - | - |")


def _reference_row(name: str, label: str, ratio: float, straight: float, min_do: str) -> str:
    """A row for a shortest-path reference (no episode behind it)."""
    if not math.isfinite(ratio):  # NaN: not computed; inf: no collision-free path
        path = "not computed (map too large, or cells too coarse)" if math.isnan(ratio) else "none"
        return f"| {name} | {label} | - | - | {path} | " + "- | " * 7 + "- |"
    return (f"| {name} | {label} | - | no | {ratio * straight:.2f} | {ratio:.3f} | {min_do} | "
            "- | - | - | 0 | - | - |")


def team_ratio(world: World) -> float:
    """The rigid-team path estimate at the collision threshold (see
    :func:`testbed.reachability.team_clearance_ratios`); NaN where the map is too large to
    search on a grid of half its cell size (at least 0.25 m), or its cells are too coarse for
    the paths."""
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


def write_report(controller_arg: str | None, out: Path,
                 scenario_paths: list[Path] | None = None, videos: bool = False) -> Path:
    """Run the trained controller and the APF baseline on every scenario; write everything.

    Returns:
        The path of summary.md.
    """
    controller, source = load_controller(controller_arg)
    paths = scenario_paths or default_scenarios()
    worlds = [build_world(load_scenario(p)) for p in paths]  # every input before any episode
    prepare_out_dir(out)
    rows, all_metrics, seen_terrain, notes = [], {}, {}, []
    folders = output_names([w.scenario.name for w in worlds])
    runs = with_baseline(controller)
    for path, world, folder in zip(paths, worlds, folders, strict=True):
        name = world.scenario.name
        key = repr(world.scenario.terrain)
        if key not in seen_terrain:
            seen_terrain[key] = terrain_figure(world, out / f"terrain_{folder}.png")
        for label, ctrl in runs:
            result = run_episode(world, ctrl, "mujoco", exact_energy=True)
            m = episode_metrics(result, world)
            m["meets_paper"] = meets_paper(m, world.scenario.traversability.max_slope_deg)
            where = out / folder / label
            episode_figures(result, world, where)
            np.savez_compressed(where / "history.npz", **result.to_npz_dict())
            if videos and label == runs[0][0]:
                _render(path, where / "history.npz", where / "video.mp4")
            all_metrics[f"{folder}/{label}"] = m
            shown = label if label == "apf" else "trained GFS"
            if not m["success"]:
                notes.append(f"* {folder}, {shown}: {end_note(m)}")
            rows.append(_row(folder, shown, m, m["meets_paper"], world))
        optimum = check_scenario_map(world).shortest_ratio
        all_metrics[f"{folder}/shortest_ratio"] = optimum
        straight = m["straight_line_total_m"]
        rows.append(_reference_row(folder, "shortest collision-free paths", optimum, straight,
                                   ">= 1"))
        team = team_ratio(world)
        all_metrics[f"{folder}/team_ratio"] = team
        thr = world.scenario.limits.collision_threshold_m
        rows.append(_reference_row(folder, f"rigid team, {thr:g} m clearance (estimate)", team,
                                   straight, f"> {thr:g}"))
        if name in PAPER:
            rows.append(_paper_row(name))
    (out / "metrics.json").write_text(json.dumps(_json_safe(all_metrics), indent=2) + "\n")
    versions = package_versions()
    header = ("| scenario | controller | success | collision | path [m] | path / straight | "
              "min d_o [m] | max abs roll [deg] | max abs pitch [deg] | energy [kJ] | "
              "max final error [m] | time [s] | meets the paper |")
    lines = [
        "# testbed report: "
        + ("the paper's scenarios" if scenario_paths is None else "the given scenarios")
        + " in MuJoCo",
        "",
        f"* controller: `{source}`",
    ]
    if Path(source).suffix == ".json" and Path(source).is_file():
        try:
            doc = json.loads(Path(source).read_text())
            tr = doc.get("training", {})
            lines.append(f"* trained on {', '.join(tr.get('scenarios', []))} with "
                         f"{tr.get('physics', '?')} physics, seed {tr.get('seed', '?')}, "
                         f"{tr.get('generations_run', '?')} generations")
        except (OSError, ValueError):
            pass
    lines += [
        "* episodes: MuJoCo, seedless (deterministic); the APF baseline is hand-tuned",
        "* versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()),
        "* paper rows: the paper reports success without collision, roll and pitch within "
        "3 deg and every robot in tolerance for all five; its path lengths are Section 4's",
        "* meets the paper: success, no collision, roll and pitch under the limit, and path / "
        "straight no more than the paper's",
        "* shortest collision-free paths: each robot's shortest path keeping the collision "
        "threshold (a 32-direction grid geodesic, high by at most 1.3%), summed; no "
        "controller can do better by more than that error",
        "* rigid team: the robots bolted to the object, every one more than the collision "
        "threshold from obstacles; N times the shortest path of their mean through the points "
        "where some yaw is clear (testbed.reachability.team_clearance_ratios), an estimate "
        "that sees gaps too narrow for the object",
        "",
        header,
        "| " + " | ".join("---" for _ in header.split("|")[1:-1]) + " |",
        *rows,
        "",
        *([f"Episodes that did not succeed ({TIMEOUT_KINDS}):", "", *notes, ""] if notes else []),
        "Figures: `terrain_*.png` (elevation in 3-D and the traversability map), and per "
        "scenario and controller `trajectory.png`, `positions.png`, `obstacle_distance.png`, "
        "`attitude.png`, `history.npz` (and `video.mp4` with `--videos`).",
    ]
    summary = out / "summary.md"
    summary.write_text("\n".join(lines) + "\n")
    return summary


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = ArgParser(prog="python -m testbed.report", description=__doc__)
    p.add_argument("--controller", default=None,
                   help="controller JSON file or 'apf' (default: the trained one in models/)")
    p.add_argument("--scenario", type=path_arg, action="append",
                   help="scenario files (default: the paper's five)")
    p.add_argument("--videos", action="store_true",
                   help="also film the trained controller's episodes (chase camera, mp4)")
    p.add_argument("--out", type=path_arg, required=True)
    args = p.parse_args(argv)

    def body() -> int:
        summary = write_report(args.controller, args.out, args.scenario, args.videos)
        print(summary.read_text())
        print(f"wrote {summary}")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
