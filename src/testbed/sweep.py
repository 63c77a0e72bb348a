"""CLI: ``python -m testbed.sweep``: success rates of a controller and the APF on generated maps."""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

from testbed.cli import ArgParser, int_at_least, path_arg, prepare_out_dir, run_cli
from testbed.controllers import load_controller, with_baseline
from testbed.episode import run_episodes
from testbed.errors import TestbedError
from testbed.evaluate import _json_safe
from testbed.generate import GeneratorSpec, add_generator_options, generate, generator_spec
from testbed.metrics import TIMEOUT_KINDS, episode_metrics
from testbed.physics import BACKENDS

_BATCH = 32  # episodes stepped in lockstep


def success_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success rate (scipy.stats.binomtest)."""
    if n == 0:
        return (0.0, 1.0)
    ci = binomtest(successes, n).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def _summary(label: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(rows)
    ok = [r for r in rows if r["success"]]
    low, high = success_interval(len(ok), n)
    ratios = [r["path_ratio"] for r in ok]
    excess = [r["path_ratio"] / r["shortest_ratio"] for r in ok
              if math.isfinite(r["shortest_ratio"])]
    reasons = Counter(r["reason"] for r in rows)
    kinds = Counter(r["timeout_kind"] for r in rows if r["timeout_kind"])
    return {
        "controller": label, "episodes": n, "successes": len(ok),
        "success_rate": len(ok) / n if n else math.nan, "success_ci95": [low, high],
        "reasons": dict(sorted(reasons.items())),
        "timeout_kinds": dict(sorted(kinds.items())),
        "median_path_ratio": float(np.median(ratios)) if ratios else math.nan,
        "median_path_over_shortest": float(np.median(excess)) if excess else math.nan,
    }


def _ends(reason: str, count: int, kinds: dict[str, int]) -> str:
    """"timeout 7 (6 trapped, 1 slow)"; other reasons as "collision 3"."""
    if reason != "timeout" or not kinds:
        return f"{reason} {count}"
    return f"{reason} {count} (" + ", ".join(f"{v} {k}" for k, v in kinds.items()) + ")"


def sweep(controller_arg: str | None, n_maps: int, seed: int, physics: str, out: Path,
          spec: GeneratorSpec | None = None) -> dict[str, Any]:
    """Generate ``n_maps`` scenarios from seeds ``seed .. seed + n_maps - 1`` and run both
    controllers on each; write ``sweep.json`` and ``summary.md``; return the summary."""
    if n_maps < 1:
        raise TestbedError(f"--maps must be at least 1, got {n_maps}")
    controller, source = load_controller(controller_arg)
    prepare_out_dir(out)  # before the episodes, so a bad --out costs nothing
    maps = [generate(seed + i, spec) for i in range(n_maps)]
    runs = with_baseline(controller)
    rows: dict[str, list[dict[str, Any]]] = {label: [] for label, _ in runs}
    for label, ctrl in runs:
        for b0 in range(0, n_maps, _BATCH):
            batch = maps[b0:b0 + _BATCH]
            results = run_episodes([g.world for g in batch], ctrl, physics)
            for g, res in zip(batch, results, strict=True):
                m = episode_metrics(res, g.world)
                rows[label].append({
                    "seed": g.seed, "terrain_seed": g.world.scenario.terrain.fbm.seed,
                    "success": m["success"], "reason": m["reason"],
                    "timeout_kind": m["timeout_kind"], "end_motion": m["end_motion"],
                    "time_s": m["time_s"],
                    "path_ratio": m["path_ratio"], "shortest_ratio": g.check.shortest_ratio,
                    "min_obstacle_distance_m": m["min_obstacle_distance_m"],
                    "max_abs_roll_deg": m["max_abs_roll_deg"],
                    "max_abs_pitch_deg": m["max_abs_pitch_deg"],
                })
    summary = {"controller_file": source, "physics": physics, "seeds": [seed, seed + n_maps - 1],
               "generator": (spec or GeneratorSpec()).__dict__,
               "results": [_summary(source if label == "trained" else "apf", rows[label])
                           for label, _ in runs]}
    (out / "sweep.json").write_text(json.dumps(_json_safe({**summary, "episodes": rows}),
                                               indent=2) + "\n")
    lines = [
        f"# Sweep: {n_maps} generated maps (seeds {seed}..{seed + n_maps - 1}), {physics}",
        "",
        "| controller | success | rate [95% CI] | ends | median path / straight | "
        "median path / shortest |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for s in summary["results"]:
        low, high = s["success_ci95"]
        ends = ", ".join(_ends(k, v, s["timeout_kinds"]) for k, v in s["reasons"].items())
        lines.append(f"| {s['controller']} | {s['successes']}/{s['episodes']} | "
                     f"{s['success_rate']:.2f} [{low:.2f}, {high:.2f}] | {ends} | "
                     f"{s['median_path_ratio']:.3f} | {s['median_path_over_shortest']:.3f} |")
    lines += ["", "Path ratios are over successful episodes; 'shortest' is the map's shortest "
              "collision-free paths (testbed.reachability); " + TIMEOUT_KINDS + "."]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    return summary


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    p = ArgParser(prog="python -m testbed.sweep", description=__doc__)
    p.add_argument("--controller", default=None,
                   help="controller JSON file or 'apf' (default: the trained one in models/)")
    p.add_argument("--maps", type=int_at_least(1), default=50, help="number of generated maps")
    p.add_argument("--seed", type=int_at_least(0), default=1000, help="seed of the first map")
    p.add_argument("--physics", choices=BACKENDS, default="mujoco")
    p.add_argument("--out", type=path_arg, required=True)
    add_generator_options(p)
    args = p.parse_args(argv)
    spec = generator_spec(p, args)

    def body() -> int:
        sweep(args.controller, args.maps, args.seed, args.physics, args.out, spec)
        print((args.out / "summary.md").read_text())
        print(f"wrote {args.out / 'summary.md'}")
        return 0

    return run_cli(body)


if __name__ == "__main__":
    raise SystemExit(main())
