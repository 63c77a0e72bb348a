"""Golden episodes of the shipped controller, with tolerances measured from their own spread.

A transport episode is chaotic: a change of 1e-9 m in the start pose grows to about 1e-4 m
after 10 s and saturates at centimetres (decimetres on test-2) after 40 s, and so do the
last-bit differences between machines (NumPy picks AVX-512 or AVX2 kernels at run time).
A golden therefore records, for each scenario:

* ``early``: every robot's position at ``EARLY_TIMES_S`` and the metrics of the first
  ``PREFIX_S`` seconds (``prefix``), where the spread is still tiny (1e-6 m or less), so any
  real change (a gene, a physics parameter, a sensing rule, a metric) shows;
* ``final``: the end reason, the end time, the final positions (the centre of the robots for
  a timeout: the region where the team is trapped) and the whole episode's metrics.

Each value has a tolerance: ``margin`` times its spread, the largest deviation among
``N_PERTURBED`` episodes whose start pose was moved by ``PERTURBATION_M`` (metres and radians)
in seeded random directions, and at least a floor. `scripts/update_goldens.py` measures the
spread and writes it, the tolerances and the package versions beside the goldens.

Those tolerances hold only with the package versions the goldens were made with (another
MuJoCo moves the early states by far more than their spread). The *behavioural* regression
below holds under any version: for each shipped controller and paper scenario, how the
episode ended, its verdict (`testbed.results.report.meets_paper`) and its path ratio within
``BEHAVIOUR_REL_TOL`` (`behaviour_record`, `compare_behaviour`).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from testbed._repo import version_differences
from testbed.control.base import Controller
from testbed.control.files import GUIDED_FILE, REACTIVE_FILE
from testbed.episodes.metrics import EpisodeMetrics, episode_metrics
from testbed.episodes.result import EpisodeResult
from testbed.episodes.runner import run_episodes
from testbed.results.report import meets_paper
from testbed.sim.layout import Pose2D
from testbed.sim.world import World

EARLY_TIMES_S = (2.0, 5.0)  # robot positions compared here [s]
PREFIX_S = 5.0  # metrics of the episode's first seconds compared [s]
PERTURBATION_M = 1e-9  # start-pose perturbation of the spread runs [m, rad]
N_PERTURBED = 48  # spread runs per scenario
MIN_GROUP = 4  # runs of one end reason needed to measure the spread of their ends
EARLY_MARGIN = 10.0  # tolerance / spread while the spread grows (about 2 s of its growth)
FINAL_MARGIN = 3.0  # tolerance / spread of the saturated end state
METRICS = ("path_length_total_m", "min_obstacle_distance_m", "max_abs_roll_deg",
           "max_abs_pitch_deg", "energy_j")
# the smallest tolerance of each kind of value (a spread can be exactly 0)
_FLOORS = {"position": 1e-9, "time_s": 0.5, "final_position_m": 0.02, "end_centre_m": 0.02,
           "path_length_total_m": 0.05, "min_obstacle_distance_m": 0.01,
           "max_abs_roll_deg": 0.01, "max_abs_pitch_deg": 0.01, "energy_j": 1.0}
_PREFIX_FLOORS = {"path_length_total_m": 1e-9, "min_obstacle_distance_m": 1e-9,
                  "max_abs_roll_deg": 1e-9, "max_abs_pitch_deg": 1e-9, "energy_j": 1e-6}
BEHAVIOUR_REL_TOL = 0.01  # allowed relative change of a path ratio (behavioural regression)
# the shipped controllers the behavioural regression holds: label -> file in models/
BEHAVIOUR_CONTROLLERS = {"reactive": REACTIVE_FILE, "guided": GUIDED_FILE}


def truncated(result: EpisodeResult, until_s: float) -> EpisodeResult:
    """The first ``until_s`` seconds of an episode's histories (all of it, if shorter)."""
    n = int(np.searchsorted(result.t, until_s + 1e-9, side="right"))
    arrays = {f.name: getattr(result, f.name)[:n] for f in dataclasses.fields(result)
              if isinstance(getattr(result, f.name), np.ndarray)}
    return dataclasses.replace(result, time_s=float(result.t[n - 1]), **arrays)


def _metric_values(m: EpisodeMetrics) -> dict[str, float]:
    values = {k: getattr(m, k) for k in METRICS}
    return {k: (math.nan if v is None else float(v)) for k, v in values.items()}


def early_record(result: EpisodeResult, world: World) -> dict[str, Any]:
    """Robot positions at EARLY_TIMES_S and the metrics of the first PREFIX_S seconds."""
    positions = {}
    for t in EARLY_TIMES_S:
        k = int(np.searchsorted(result.t, t - 1e-9))
        positions[f"{t:g}"] = result.robot_pos[k].tolist() if k < result.t.size else None
    return {"robot_pos_m": positions,
            "prefix": _metric_values(episode_metrics(truncated(result, PREFIX_S), world))}


def final_record(result: EpisodeResult, world: World) -> dict[str, Any]:
    """The end of an episode: reason, time, final positions, their centre and the metrics."""
    m = episode_metrics(result, world)
    final = np.asarray(m.final_position_m)
    return {"reason": m.reason, "time_s": m.time_s, "final_position_m": final.tolist(),
            "end_centre_m": final.mean(axis=0).tolist(), "metrics": _metric_values(m),
            "final_error_m": m.final_error_m,
            "target_tolerance_m": world.scenario.limits.target_tolerance_m}


def record(result: EpisodeResult, world: World) -> dict[str, Any]:
    """What a golden holds of one episode (see the module docstring)."""
    return {"early": early_record(result, world), "final": final_record(result, world)}


def perturbed_worlds(world: World, n: int = N_PERTURBED, size: float = PERTURBATION_M,
                     seed: int = 0) -> list[World]:
    """Copies of a world whose start pose (x, y, yaw) moved by ``size`` in seeded random
    directions (the map, the targets and everything else unchanged)."""
    rng = np.random.default_rng([seed, 1009])
    out = []
    s = world.layout.start
    for _ in range(n):
        d = rng.normal(size=3)
        d *= size / np.linalg.norm(d)
        start = Pose2D(s.x + float(d[0]), s.y + float(d[1]), s.yaw + float(d[2]))
        layout = dataclasses.replace(world.layout, start=start)
        out.append(World(world.scenario, world.elevation, world.tmap, layout))
    return out


def _gap(a: Any, b: Any) -> float:
    """Largest absolute difference of two values or arrays (two NaNs agree; None only
    matches None)."""
    if a is None or b is None:
        return 0.0 if a is b else math.inf
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    same = (np.isnan(x) & np.isnan(y)) | (x == y)
    diff = np.where(same, 0.0, np.abs(x - y))
    return float(np.nan_to_num(diff, nan=math.inf).max())


def early_deviations(rec: dict[str, Any], ref: dict[str, Any]) -> dict[str, Any]:
    """How far each value of an early record is from the reference's."""
    return {"robot_pos_m": {t: _gap(rec["robot_pos_m"][t], v)
                            for t, v in ref["robot_pos_m"].items()},
            "prefix": {k: _gap(rec["prefix"][k], ref["prefix"][k]) for k in METRICS}}


def final_deviations(rec: dict[str, Any], ref: dict[str, Any]) -> dict[str, Any]:
    """How far each value of a final record is from the reference's (of the same reason)."""
    return {"time_s": _gap(rec["time_s"], ref["time_s"]),
            "final_position_m": float(np.linalg.norm(
                np.subtract(rec["final_position_m"], ref["final_position_m"]), axis=1).max()),
            "end_centre_m": float(np.linalg.norm(
                np.subtract(rec["end_centre_m"], ref["end_centre_m"]))),
            "metrics": {k: _gap(rec["metrics"][k], ref["metrics"][k]) for k in METRICS}}


def _max_tree(trees: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Element-wise maximum of dicts of the same shape."""
    first = trees[0]
    if isinstance(first, dict):
        return {k: _max_tree([t[k] for t in trees]) for k in first}
    return max(trees)


def early_tolerances(spread: dict[str, Any]) -> dict[str, Any]:
    """EARLY_MARGIN times each early spread, at least its floor."""
    return {"robot_pos_m": {t: max(EARLY_MARGIN * v, _FLOORS["position"])
                            for t, v in spread["robot_pos_m"].items()},
            "prefix": {k: max(EARLY_MARGIN * v, _PREFIX_FLOORS[k])
                       for k, v in spread["prefix"].items()}}


def final_tolerances(spread: dict[str, Any]) -> dict[str, Any]:
    """FINAL_MARGIN times each final spread, at least its floor."""
    scalar = ("time_s", "final_position_m", "end_centre_m")
    return {**{k: max(FINAL_MARGIN * spread[k], _FLOORS[k]) for k in scalar},
            "metrics": {k: max(FINAL_MARGIN * v, _FLOORS[k])
                        for k, v in spread["metrics"].items()}}


def golden(world: World, controller: Controller, n_perturbed: int = N_PERTURBED
           ) -> dict[str, Any]:
    """A scenario's golden (one lockstep batch of its episode and the perturbed ones).

    ``early`` and ``final`` are the episode's records; ``spread`` and ``tolerance`` hold the
    early values' spread over every run and the tolerances made from it. The final values
    are grouped by end reason, since a tiny change can tip a team out of a trap (on test-2 it
    does, rarely): ``outcomes[reason]`` has how many runs ended so, the record of the first
    of them (the episode's own, for its reason) and, for a group of at least MIN_GROUP runs,
    the spread of the group's final values around it and the tolerances; a rarer outcome's
    end is accepted by its reason alone.
    """
    worlds = [world, *perturbed_worlds(world, n_perturbed)]
    results = run_episodes(worlds, controller, "mujoco")
    recs = [record(r, w) for r, w in zip(results, worlds, strict=True)]
    early = [early_deviations(r["early"], recs[0]["early"]) for r in recs]
    spread = _max_tree(early)
    outcomes = {}
    for reason in sorted({r["final"]["reason"] for r in recs}):
        group = [r["final"] for r in recs if r["final"]["reason"] == reason]
        entry: dict[str, Any] = {"count": len(group), "final": group[0], "spread": None,
                                 "tolerance": None}
        if len(group) >= MIN_GROUP:
            entry["spread"] = _max_tree([final_deviations(f, group[0]) for f in group])
            entry["tolerance"] = final_tolerances(entry["spread"])
        outcomes[reason] = entry
    return {**recs[0], "spread": {"early": spread},
            "tolerance": {"early": early_tolerances(spread)}, "outcomes": outcomes}


def early_run(world: World, controller: Controller) -> EpisodeResult:
    """The first PREFIX_S seconds (and EARLY_TIMES_S) of a world's episode: the same numbers
    as the whole episode's, at a fraction of its cost."""
    until = max(PREFIX_S, *EARLY_TIMES_S)
    limits = dataclasses.replace(world.scenario.limits,
                                 max_time_s=min(until, world.scenario.limits.max_time_s))
    short = World(dataclasses.replace(world.scenario, limits=limits), world.elevation,
                  world.tmap, world.layout)
    return run_episodes([short], controller, "mujoco")[0]


def compare_early(rec: dict[str, Any], gold: dict[str, Any], name: str) -> list[str]:
    """Where an episode's early record is outside its golden's tolerances."""
    dev = early_deviations(rec, gold["early"])
    tol = gold["tolerance"]["early"]
    out = [f"{name}: robots at t = {t} s are {dev['robot_pos_m'][t]:.3g} m from the golden "
           f"positions (tolerance {tol['robot_pos_m'][t]:.3g} m)"
           for t in tol["robot_pos_m"] if dev["robot_pos_m"][t] > tol["robot_pos_m"][t]]
    out += [f"{name}: {k} over the first {PREFIX_S:g} s is {rec['prefix'][k]!r}, golden "
            f"{gold['early']['prefix'][k]!r} (tolerance {tol['prefix'][k]:.3g})"
            for k in METRICS if dev["prefix"][k] > tol["prefix"][k]]
    return out


def compare_final(rec: dict[str, Any], gold: dict[str, Any], name: str) -> list[str]:
    """Where an episode's end is outside its golden's tolerances: an end reason that no run
    of the golden had, and, for an outcome with a measured spread, the time, the final
    positions (for a timeout, the robots' centre: the region where the team is trapped) and
    the metrics."""
    outcome = gold["outcomes"].get(rec["reason"])
    if outcome is None:
        seen = ", ".join(f"{k} ({v['count']})" for k, v in gold["outcomes"].items())
        return [f"{name}: ended with {rec['reason']!r}; the golden's runs ended with {seen}"]
    if outcome["tolerance"] is None:  # a rare outcome: its reason is all that is known
        return []
    g, tol = outcome["final"], outcome["tolerance"]
    dev = final_deviations(rec, g)
    out = []
    if dev["time_s"] > tol["time_s"]:
        out.append(f"{name}: ended at {rec['time_s']:.1f} s, golden {g['time_s']:.1f} s "
                   f"(tolerance {tol['time_s']:.2g} s)")
    where = "end_centre_m" if rec["reason"] == "timeout" else "final_position_m"
    if dev[where] > tol[where]:
        what = "the robots' centre ends" if where == "end_centre_m" else "a robot ends"
        out.append(f"{name}: {what} {dev[where]:.4f} m from the golden position (tolerance "
                   f"{tol[where]:.4f} m)")
    out += [f"{name}: {k} is {rec['metrics'][k]!r}, golden {g['metrics'][k]!r} (tolerance "
            f"{tol['metrics'][k]:.3g})" for k in METRICS if dev["metrics"][k] > tol["metrics"][k]]
    return out


def headroom(rec: dict[str, Any], gold: dict[str, Any]) -> dict[str, float]:
    """An episode's largest deviation over tolerance, early and final (1 is the limit; the
    final one is NaN for an outcome without a measured spread, inf for an unseen one)."""
    dev, tol = early_deviations(rec["early"], gold["early"]), gold["tolerance"]["early"]
    early = [dev["robot_pos_m"][t] / v for t, v in tol["robot_pos_m"].items()]
    early += [dev["prefix"][k] / v for k, v in tol["prefix"].items()]
    outcome = gold["outcomes"].get(rec["final"]["reason"])
    if outcome is None or outcome["tolerance"] is None:
        return {"early": max(early), "final": math.inf if outcome is None else math.nan}
    fdev, ftol = final_deviations(rec["final"], outcome["final"]), outcome["tolerance"]
    where = "end_centre_m" if rec["final"]["reason"] == "timeout" else "final_position_m"
    final = [fdev[where] / ftol[where], fdev["time_s"] / ftol["time_s"]]
    final += [fdev["metrics"][k] / v for k, v in ftol["metrics"].items()]
    return {"early": max(early), "final": max(final)}


def with_version_note(problems: list[str], goldens: dict[str, Any]) -> list[str]:
    """The problems, and a last line naming the packages whose installed versions differ from
    the goldens' (the likely cause) and how to get back to them or regenerate."""
    diff = version_differences(goldens.get("versions", {}))
    if not problems or not diff:
        return problems
    return [*problems, "installed versions differ from the goldens': " + "; ".join(diff)
            + ". Install the locked versions (bash scripts/setup.sh), or move the lock and the "
            "goldens to these versions with python scripts/upgrade.py"]


def load_goldens(path: Path) -> dict[str, Any]:
    """The golden file."""
    return json.loads(path.read_text())


def behaviour_record(result: EpisodeResult, world: World) -> dict[str, Any]:
    """What the behavioural regression holds of one episode: its end reason, its verdict
    (`meets_paper`: True, False, or None for a scenario without a paper row) and its path
    ratio (total path over the straight-line sum)."""
    m = episode_metrics(result, world)
    return {"reason": m.reason, "verdict": meets_paper(m, world.scenario.limits.max_tilt_deg),
            "path_ratio": m.path_ratio}


def _ratio_off(got: float, want: float, rel_tol: float) -> bool:
    """Whether a path ratio is more than ``rel_tol`` (relative) from the expected one (two
    NaNs agree)."""
    if math.isnan(got) or math.isnan(want):
        return math.isnan(got) != math.isnan(want)
    return abs(got - want) > rel_tol * abs(want)


def _scenario_changes(label: str, name: str, got: dict[str, Any], want: dict[str, Any],
                      rel_tol: float) -> list[str]:
    where = f"{label} controller on {name}"
    out = []
    if got["reason"] != want["reason"]:
        out.append(f"{where}: ended with {got['reason']!r}, expected {want['reason']!r}")
    if got["verdict"] != want["verdict"]:
        out.append(f"{where}: meets the paper {got['verdict']}, expected {want['verdict']}")
    if _ratio_off(got["path_ratio"], want["path_ratio"], rel_tol):
        off = abs(got["path_ratio"] / want["path_ratio"] - 1)
        out.append(f"{where}: path ratio {got['path_ratio']:.4f}, expected "
                   f"{want['path_ratio']:.4f} ({off:.2%} off, tolerance {rel_tol:.0%})")
    return out


def compare_behaviour(observed: dict[str, dict[str, dict[str, Any]]],
                      expected: dict[str, dict[str, dict[str, Any]]],
                      rel_tol: float = BEHAVIOUR_REL_TOL) -> list[str]:
    """Where observed behaviour differs from the expected: a controller or scenario on one
    side only, another end reason or verdict, or a path ratio more than ``rel_tol`` off.

    Args:
        observed: ``{controller label: {scenario: behaviour_record(...)}}``.
        expected: The same shape, from the expectation file.
        rel_tol: Allowed relative change of a path ratio (``|got - want| <= rel_tol *
            |want|`` passes).
    """
    out = []
    for label in sorted(set(observed) | set(expected)):
        if label not in observed or label not in expected:
            side = "observed" if label in expected else "expected"
            names = sorted(observed.get(label, expected.get(label, {})))
            out.append(f"{label} controller: nothing {side} (the other side has "
                       f"{', '.join(names)})")
            continue
        got, want = observed[label], expected[label]
        for name in sorted(set(got) | set(want)):
            if name not in got:
                out.append(f"{label} controller on {name}: no episode, but one is expected")
            elif name not in want:
                out.append(f"{label} controller on {name}: no expectation recorded")
            else:
                out += _scenario_changes(label, name, got[name], want[name], rel_tol)
    return out
