"""Evaluation outputs: one episode per world, with metrics.json, history.npz and figures."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from testbed._format import against
from testbed._io import json_safe
from testbed.control.base import Controller
from testbed.episodes.faults import Fault, fault_record
from testbed.episodes.metrics import EpisodeMetrics, episode_metrics
from testbed.episodes.runner import run_episodes
from testbed.scenario.load import output_names
from testbed.sim.world import World


def evaluate(worlds: Sequence[World], controller: Controller, source: str, physics: str,
             out: Path, figures: bool = True,
             on_episode: Callable[[EpisodeMetrics], None] | None = None,
             fault: Fault | None = None, fault_seed: int = 0) -> list[EpisodeMetrics]:
    """Run the controller once on every world and write the results.

    One world writes ``out/metrics.json`` and ``out/history.npz``; several write those into
    ``out/<scenario name>/`` and a ``out/summary.json``. Energy is integrated every physics
    step (exact). ``out`` must exist (`testbed._io.prepare_out_dir`).

    Args:
        worlds: The worlds, one episode each.
        controller: The controller.
        source: Where the controller came from (recorded in metrics.json).
        physics: "mujoco" or "kinematic".
        out: Output folder.
        figures: Also write the paper's figures.
        on_episode: Called with each episode's metrics as it is done (progress).
        fault: An injected fault (`testbed.episodes.faults`), recorded in metrics.json with
            its draws.
        fault_seed: The seed of the fault's draws.

    Returns:
        The metrics of each world, in order.
    """
    names = output_names([w.scenario.name for w in worlds])
    everything, docs = [], []
    for name, world in zip(names, worlds, strict=True):
        # one at a time: worlds may differ in team size or timing
        result = run_episodes([world], controller, physics, exact_energy=True, fault=fault,
                              fault_seed=fault_seed)[0]
        where = out if len(worlds) == 1 else out / name
        where.mkdir(parents=True, exist_ok=True)
        metrics = episode_metrics(result, world)
        doc = {**metrics.to_dict(), "controller": source}
        if fault is not None:
            doc["fault"] = fault_record(fault, fault_seed, world)
        (where / "metrics.json").write_text(json.dumps(json_safe(doc), indent=2) + "\n")
        np.savez_compressed(where / "history.npz", **result.to_npz_dict())
        if figures:
            from testbed.results.figures import episode_figures

            episode_figures(result, world, where)
        everything.append(metrics)
        docs.append(doc)
        if on_episode is not None:
            on_episode(metrics)
    if len(worlds) > 1:
        (out / "summary.json").write_text(json.dumps(json_safe(docs), indent=2) + "\n")
    return everything


def format_row(m: EpisodeMetrics, world: World) -> str:
    """One line of results (a value beside a limit with enough digits for its verdict)."""
    lim = world.scenario.limits
    return (f"{m.scenario:<12} {m.end_label:<17} time {m.time_s:6.1f} s  "
            f"path {m.path_length_total_m:7.2f} m (x{m.path_ratio:.3f})  "
            f"min d_o {against(m.min_obstacle_distance_m, lim.collision_threshold_m):>5} m  "
            f"roll {against(m.max_abs_roll_deg, lim.max_tilt_deg)} "
            f"pitch {against(m.max_abs_pitch_deg, lim.max_tilt_deg)} deg"
            + ("" if m.energy_j is None else f"  energy {m.energy_j / 1e3:.2f} kJ"
               + ("" if m.energy_per_m_j is None else f" ({m.energy_per_m_j:.0f} J/m)"))
            + ("" if m.internal_force_p95_n is None else
               f"  F_int p95 {m.internal_force_p95_n:.0f} N"))
