"""The benchmark's tables: each controller's figures, the common-map ratios, summary.md, plots."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def wilson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a rate (scipy.stats.binomtest)."""
    from scipy.stats import binomtest

    if n == 0:
        return (0.0, 1.0)
    ci = binomtest(successes, n).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def _median(values: list[Any]) -> float:  # noqa: ANN401
    arr = np.array([v for v in values if v is not None], dtype=float)
    arr = arr[np.isfinite(arr)]
    return float(np.median(arr)) if arr.size else math.nan


TIGHT_SLACK_M = 0.02  # a map is tight where no way keeps this over the threshold (a rung)


def tight_maps(maps: list[dict[str, Any]]) -> set[str] | None:
    """The maps with a plan whose truth has no way keeping TIGHT_SLACK_M over the collision
    threshold (their ``way_slack_m``, `testbed.results.yardstick.way_slack`: every way
    grazes an obstacle), or None where a map row with a plan lacks that field (a run from
    before it, or on the known world)."""
    planned = [m for m in maps if m["plan_found"]]
    if any(m.get("way_slack_m") is None for m in planned):
        return None
    return {m["map"] for m in planned if m["way_slack_m"] < TIGHT_SLACK_M}


def controller_stats(rows: list[dict[str, Any]], names: Sequence[str],
                     maps: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """`stats` of each named controller's rows, split by the map rows ``maps``: the maps with
    a plan, and of those the tight ones (`tight_maps`)."""
    planned = {m["map"] for m in maps if m["plan_found"]}
    tight = tight_maps(maps)
    return {name: stats([r for r in rows if r["controller"] == name], planned, tight)
            for name in names}


def _won(rows: list[dict[str, Any]]) -> dict[str, int]:
    """How many rows, and how many of them succeeded."""
    return {"n": len(rows), "successes": sum(bool(r["success"]) for r in rows)}


def stats(rows: list[dict[str, Any]], planned: set[str] | None = None,
          tight: set[str] | None = None) -> dict[str, Any]:
    """A controller's figures over its rows. Success is the task done within every limit
    (reached, no collision, tilt below the limit); ratios and energies are over successes.
    With ``planned`` (the maps on which the yardstick planner has a plan), "planned" is the
    success over the rows on those maps, with its interval, and "unplanned" how the rows on
    the others ended: halted (the team stopped, finding no way) or not. With ``tight`` as
    well (the maps whose every way keeps little over the threshold, `tight_maps`), "tight" and
    "roomy" count the successes over the rows on the planned maps in it and not in it."""
    n = len(rows)

    def rate(key: str) -> float:
        return sum(bool(r[key]) for r in rows) / n if n else math.nan

    won = [r for r in rows if r["success"]]
    ratios = np.array([r["ratio_to_planner"] for r in won
                       if r["ratio_to_planner"] is not None], dtype=float)
    successes = len(won)
    split = {}
    if planned is not None:
        on = [r for r in rows if r["map"] in planned]
        off = [r for r in rows if r["map"] not in planned]
        won_on = _won(on)
        split = {"planned": {**won_on, "success_ci95": list(wilson(won_on["successes"],
                                                                   won_on["n"]))},
                 "unplanned": {"n": len(off),
                               "halted": sum(r["reason"] == "halted" for r in off)}}
        if tight is not None:
            split["tight"] = _won([r for r in on if r["map"] in tight])
            split["roomy"] = _won([r for r in on if r["map"] not in tight])
    return {**split,
        "n": n, "successes": successes, "success_rate": rate("success"),
        "success_ci95": list(wilson(successes, n)),
        "reached": sum(bool(r.get("reached", r["success"])) for r in rows),
        "collision_rate": rate("collided"),
        "timeout_rate": sum(r["reason"] == "timeout" for r in rows) / n if n else math.nan,
        "tilt_violation_rate": rate("tilt_violation"),
        "ratio_to_planner_median": float(np.median(ratios)) if ratios.size else math.nan,
        "ratio_to_planner_p90": float(np.percentile(ratios, 90)) if ratios.size else math.nan,
        "energy_j_median": _median([r["energy_j"] for r in won]),
        "energy_per_m_j_median": _median([r.get("energy_per_m_j") for r in won]),
        "internal_force_p95_n_median": _median([r.get("internal_force_p95_n") for r in won]),
        "wall_s": float(sum(r["wall_s"] for r in rows)),
        "ends": dict(sorted(_count(r["reason"] + (f", {r['timeout_kind']}" if r["timeout_kind"]
                                                   else "") for r in rows).items())),
    }


def common_ratios(rows: list[dict[str, Any]], names: Sequence[str]) -> dict[str, Any]:
    """Path ratios on the maps where every controller succeeded, so that the controllers'
    medians are taken over the same maps: {"maps": count, name: median} (NaN medians where
    there is none)."""
    won: dict[str, dict[str, float]] = {n: {} for n in names}
    for r in rows:
        if r["controller"] in won and r["success"]:
            won[r["controller"]][r["map"]] = r["ratio_to_planner"]
    shared = set.intersection(*(set(w) for w in won.values())) if won else set()
    return {"maps": len(shared),
            **{n: _median([won[n][m] for m in sorted(shared)]) for n in names}}


def _count(values: Any) -> dict[str, int]:  # noqa: ANN401
    out: dict[str, int] = {}
    for v in values:
        out[v] = out.get(v, 0) + 1
    return out


def world_record(settings: dict[str, Any]) -> dict[str, Any]:
    """benchmark.json's "world", from settings.json's document: its kind ("known", or
    "orbital" with its rock abundance k, the smallest rock on the prior map in [m] and the
    sensing range in [m])."""
    from testbed.scenario.generate import ORBITAL_DETECT_M

    kind = settings.get("world", "known")
    if kind != "orbital":
        return {"kind": kind}
    return {"kind": kind, "rock_abundance": settings["rock_abundance"],
            "detect_m": ORBITAL_DETECT_M, "sensing_range_m": settings["sensing_range_m"]}


def _world_words(world: dict[str, Any] | None) -> str:
    """The title's words on an orbital world ("" on the known one)."""
    if not world or world["kind"] != "orbital":
        return ""
    return (f", orbital world: rocks k = {world['rock_abundance']:g}, those under "
            f"{world['detect_m']:g} m unmapped, sensing {world['sensing_range_m']:g} m")


def energy_label(doc: dict[str, Any]) -> str:
    """The energy columns' name: "energy" where the run integrated the actuators' work every
    physics step, else "energy, sampled" (or ", mixed"): a run from before that, whose power
    was sampled once per control step (`testbed.results.benchmark.energy_method`)."""
    method = doc.get("energy_method", "sampled")
    return "energy" if method == "integrated" else f"energy, {method}"


def summary(doc: dict[str, Any]) -> str:
    """summary.md: the title line, a table row per controller, and what the columns mean."""
    fault = (f", fault {doc['fault']}" if doc.get("fault") else "") + (
        f", team of {Path(doc['settings']['team']).name}" if doc["settings"].get("team") else "")
    fault += _world_words(doc.get("world"))
    lines = [f"# Benchmark: {doc['maps']} maps ({doc['settings']['physics']}{fault}), planner "
             f"plans found on {doc['plans_found']}", "",
             "| controller | success [95% CI] | on maps with a plan [95% CI] | halted, maps "
             "without | with a plan: tight, roomy | reached | collision | timeout | "
             "tilt over limit | path / planner's (median, p90) | path / planner's, common maps "
             f"(median) | {energy_label(doc)} [kJ] (median) | {energy_label(doc)} per m [J/m] "
             "(median) | internal force p95 [N] (median) | ends |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | "
             "--- | --- |"]
    common = doc["common"]
    for name, s in doc["controllers"].items():
        low, high = s["success_ci95"]
        energy = s["energy_j_median"] / 1000
        per_m = s.get("energy_per_m_j_median", math.nan)
        squeeze = s.get("internal_force_p95_n_median", math.nan)
        ends = ", ".join(f"{k} {v}" for k, v in s["ends"].items())
        on, off = s.get("planned"), s.get("unplanned")
        split = "- | -" if on is None or off is None else (
            f"{on['successes']}/{on['n']} [{on['success_ci95'][0]:.2f}, "
            f"{on['success_ci95'][1]:.2f}] | {off['halted']}/{off['n']}")
        room = "-" if "tight" not in s else ", ".join(
            f"{s[k]['successes']}/{s[k]['n']}" for k in ("tight", "roomy"))
        lines.append(f"| {name} | {s['successes']}/{s['n']}, {s['success_rate']:.2f} "
                     f"[{low:.2f}, {high:.2f}] | {split} | {room} | {s['reached']} | "
                     f"{s['collision_rate']:.2f} | "
                     f"{s['timeout_rate']:.2f} | {s['tilt_violation_rate']:.2f} | "
                     f"{s['ratio_to_planner_median']:.3f}, {s['ratio_to_planner_p90']:.3f} | "
                     f"{common[name]:.3f} | {energy:.1f} | {per_m:.0f} | {squeeze:.0f} | "
                     f"{ends} |")
    prov = doc["provenance"]
    lines += ["", "Success is the task done within every limit: every robot within tolerance "
              "of its target, no collision (no robot within the threshold of an obstacle or "
              "the map's edge, at any control step or between them), and the box's roll and "
              "pitch below the limit throughout; 'reached' counts the episodes that got to "
              "the targets whatever the tilt. Ratios, energies and internal forces are medians "
              "over successful episodes (an episode's internal force: the 95th percentile over "
              "its control steps of the part of the robots' drive forces that squeezes or "
              "stretches the box, testbed.sim.internal). Path ratios: the controller's "
              "total robot path over the plan's (the centralized lattice planner, every "
              "robot more than the collision threshold from obstacles and the map's edge). "
              "'With a plan': the maps on which that planner has a plan (on the lattice, "
              "or on one of half its spacing and twice its headings); on the others the "
              "planner finds no way, and 'halted' counts the episodes that stopped "
              "themselves, finding none either. 'Tight' are the maps with a plan on which "
              f"the planner finds no way keeping {TIGHT_SLACK_M:g} m over the collision "
              "threshold (every way grazes an obstacle), 'roomy' the other maps with a "
              "plan. 'Common maps' takes the medians over the "
              f"{common['maps']} maps where every controller succeeded. The planner row is "
              "the robots tracking their paths of that plan." + _prior_words(doc), "",
              f"Commit {prov['commit']}, {prov['cpu']}, " + ", ".join(
                  f"{k} {v}" for k, v in prov["versions"].items()) + "."]
    return "\n".join(lines) + "\n"


def _prior_words(doc: dict[str, Any]) -> str:
    """The footnote's words on the planner-prior row, where there is one."""
    if "planner-prior" not in doc["controllers"]:
        return ""
    return (" That plan is made on the ground truth, rocks and all (an oracle); the "
            "planner-prior row is the robots tracking their paths of the plan made on the "
            "prior map the team knows, blind to the unmapped rocks.")


def plots(rows: list[dict[str, Any]], names: Sequence[str], out: Path) -> None:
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
    causes = ["success", "collision", "out_of_map", "timeout", "physics", "halted"]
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
