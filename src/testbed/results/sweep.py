"""The sweep: success rates of a controller and the APF on generated maps, with intervals."""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from testbed._io import json_safe
from testbed.control.base import Controller
from testbed.control.files import with_baseline
from testbed.episodes.metrics import TIMEOUT_KINDS, episode_metrics
from testbed.episodes.runner import run_episodes
from testbed.errors import TestbedError
from testbed.scenario.generate import generate
from testbed.scenario.spec import GeneratorSpec

_BATCH = 32  # episodes stepped in lockstep


def success_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success rate (scipy.stats.binomtest)."""
    from scipy.stats import binomtest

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


def sweep(controller: Controller, source: str, n_maps: int, seed: int, physics: str,
          out: Path, spec: GeneratorSpec | None = None,
          on_batch: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Generate ``n_maps`` scenarios from seeds ``seed .. seed + n_maps - 1`` and run both
    controllers on each; write ``sweep.json`` and ``summary.md`` into ``out`` (which must
    exist); return the summary. ``on_batch(done, total)`` reports episodes done."""
    if n_maps < 1:
        raise TestbedError(f"--maps must be at least 1, got {n_maps}")
    maps = [generate(seed + i, spec) for i in range(n_maps)]
    runs = with_baseline(controller)
    rows: dict[str, list[dict[str, Any]]] = {label: [] for label, _ in runs}
    done, total = 0, n_maps * len(runs)
    for label, ctrl in runs:
        for b0 in range(0, n_maps, _BATCH):
            batch = maps[b0:b0 + _BATCH]
            results = run_episodes([g.world for g in batch], ctrl, physics)
            for g, res in zip(batch, results, strict=True):
                m = episode_metrics(res, g.world)
                rows[label].append({
                    "seed": g.seed, "terrain_seed": g.world.scenario.terrain.fbm.seed,
                    "success": m.success, "reason": m.reason,
                    "timeout_kind": m.timeout_kind, "end_motion": m.end_motion.to_dict(),
                    "time_s": m.time_s,
                    "path_ratio": m.path_ratio, "shortest_ratio": g.check.shortest_ratio,
                    "min_obstacle_distance_m": m.min_obstacle_distance_m,
                    "max_abs_roll_deg": m.max_abs_roll_deg,
                    "max_abs_pitch_deg": m.max_abs_pitch_deg,
                })
            if on_batch is not None:
                done += len(batch)
                on_batch(done, total)
    summary = {"controller_file": source, "physics": physics, "seeds": [seed, seed + n_maps - 1],
               "generator": (spec or GeneratorSpec()).__dict__,
               "results": [_summary(source if label == "trained" else "apf", rows[label])
                           for label, _ in runs]}
    (out / "sweep.json").write_text(json.dumps(json_safe({**summary, "episodes": rows}),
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
