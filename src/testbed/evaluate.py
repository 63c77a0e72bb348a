"""CLI: ``python -m testbed.evaluate``: run a controller on scenarios, write metrics, histories."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from testbed._format import against
from testbed.cli import ArgParser, path_arg, prepare_out_dir, run_cli
from testbed.controllers import load_controller
from testbed.episode import run_episodes
from testbed.metrics import end_label, episode_metrics
from testbed.physics import BACKENDS
from testbed.scenario import load_scenario, output_names
from testbed.world import build_world

DEFAULT_SCENARIOS = ("train-1", "train-2", "test-1", "test-2", "test-3")


def scenarios_dir() -> Path:
    """The repository's scenarios/ folder."""
    return Path(__file__).resolve().parents[2] / "scenarios"


def scenario_argument(item: str) -> Path:
    """A scenario given on a command line: a file path, or the name of a file in scenarios/
    (``train-1``)."""
    p = Path(item)
    return scenarios_dir() / f"{item}.toml" if not p.suffix else p


def default_scenarios() -> list[Path]:
    """The paper's five scenarios."""
    return [scenarios_dir() / f"{name}.toml" for name in DEFAULT_SCENARIOS]


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_json_safe(v) for v in obj]
    return obj


def evaluate(scenario_paths: list[Path], controller_arg: str | None, physics: str, out: Path,
             figures: bool = True) -> list[dict[str, Any]]:
    """Run the controller once on every scenario (in lockstep) and write the results.

    One scenario writes ``out/metrics.json`` and ``out/history.npz``; several write those
    into ``out/<scenario name>/`` and a ``out/summary.json``.

    Returns:
        The metrics of each scenario, in order.
    """
    controller, source = load_controller(controller_arg)
    worlds = [build_world(load_scenario(p)) for p in scenario_paths]
    prepare_out_dir(out)  # before the episodes, so a bad --out costs nothing
    results = []
    for world in worlds:  # episodes of different worlds may differ in team size or timing
        results.extend(run_episodes([world], controller, physics, exact_energy=True))
    names = output_names([w.scenario.name for w in worlds])
    all_metrics = []
    for name, world, result in zip(names, worlds, results, strict=True):
        where = out if len(worlds) == 1 else out / name
        where.mkdir(parents=True, exist_ok=True)
        metrics = episode_metrics(result, world)
        metrics["controller"] = source
        (where / "metrics.json").write_text(json.dumps(_json_safe(metrics), indent=2) + "\n")
        np.savez_compressed(where / "history.npz", **result.to_npz_dict())
        if figures:
            from testbed.figures import episode_figures

            episode_figures(result, world, where)
        all_metrics.append(metrics)
    if len(worlds) > 1:
        (out / "summary.json").write_text(json.dumps(_json_safe(all_metrics), indent=2) + "\n")
    return all_metrics


def format_row(m: dict[str, Any], collision_threshold_m: float, max_tilt_deg: float) -> str:
    """One line of results (a value beside a limit with enough digits for its verdict)."""
    return (f"{m['scenario']:<12} {end_label(m):<17} time {m['time_s']:6.1f} s  "
            f"path {m['path_length_total_m']:7.2f} m (x{m['path_ratio']:.3f})  "
            f"min d_o {against(m['min_obstacle_distance_m'], collision_threshold_m):>5} m  "
            f"roll {against(m['max_abs_roll_deg'], max_tilt_deg)} "
            f"pitch {against(m['max_abs_pitch_deg'], max_tilt_deg)} deg")


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    parser = ArgParser(prog="python -m testbed.evaluate", description=__doc__)
    parser.add_argument("--scenario", type=path_arg, action="append",
                        help="scenario TOML file (repeatable; default: the paper's five)")
    parser.add_argument("--controller", default=None,
                        help="controller JSON file or 'apf' (default: the trained controller "
                             "in models/)")
    parser.add_argument("--physics", choices=BACKENDS, default="mujoco")
    parser.add_argument("--out", type=path_arg, required=True, help="output directory")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    args = parser.parse_args(argv)

    def body() -> int:
        paths = args.scenario or default_scenarios()
        metrics = evaluate(paths, args.controller, args.physics, args.out,
                           figures=not args.no_figures)
        for path, m in zip(paths, metrics, strict=True):
            sc = load_scenario(path)
            print(format_row(m, sc.limits.collision_threshold_m,
                             sc.traversability.max_slope_deg))
        print(f"wrote {args.out}")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    sys.exit(main())
