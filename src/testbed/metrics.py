"""Episode metrics: named numbers a user reads, computed from an episode's histories."""

from __future__ import annotations

from typing import Any

import numpy as np

from testbed.episode import EpisodeResult
from testbed.world import World

# A timeout is "trapped" when, over the episode's last END_WINDOW_S, the centre of the robots
# came less than TRAPPED_PROGRESS_M closer to the centre of their targets; otherwise "slow"
# (still closing in when time ran out). A team at 1.5 m/s covers 45 m in that window.
END_WINDOW_S = 30.0
TRAPPED_PROGRESS_M = 1.0
TIMEOUT_KINDS = (f"a timeout is 'trapped' when the team came less than {TRAPPED_PROGRESS_M:g} m "
                 f"closer to its targets in the last {END_WINDOW_S:g} s, else 'slow'")


def path_lengths(robot_pos: np.ndarray) -> np.ndarray:
    """(N,) planar path length of each robot in [m] from (T, N, >=2) positions."""
    if robot_pos.shape[0] < 2:
        return np.zeros(robot_pos.shape[1])
    steps = np.diff(robot_pos[..., :2], axis=0)
    return np.hypot(steps[..., 0], steps[..., 1]).sum(axis=0)


def end_motion(result: EpisodeResult, targets: np.ndarray, window_s: float = END_WINDOW_S
               ) -> dict[str, float]:
    """How the team moved over the last ``window_s`` of an episode (all of it, if shorter).

    Args:
        result: The episode.
        targets: (N, 2) the robots' targets in [m].
        window_s: Length of the window in [s].

    Returns:
        ``window_s`` (the window used), ``progress_m`` (how much closer the centre of the
        robots came to the centre of their targets; negative if it got farther),
        ``centre_travel_m`` (the path length of that centre) and ``box_turn_deg`` (the box's
        accumulated absolute yaw change, from the simulated body).
    """
    t = result.t
    if t.size < 2:
        return {"window_s": 0.0, "progress_m": 0.0, "centre_travel_m": 0.0, "box_turn_deg": 0.0}
    k0 = int(np.searchsorted(t, t[-1] - window_s - 1e-9))
    centre = result.robot_pos[k0:, :, :2].mean(axis=1)
    goal = np.asarray(targets, dtype=float).mean(axis=0)
    gap = np.linalg.norm(centre - goal, axis=1)
    steps = np.diff(centre, axis=0)
    yaw = np.unwrap(result.rpy[k0:, 2])
    return {
        "window_s": float(t[-1] - t[k0]),
        "progress_m": float(gap[0] - gap[-1]),
        "centre_travel_m": float(np.hypot(steps[:, 0], steps[:, 1]).sum()),
        "box_turn_deg": float(np.degrees(np.abs(np.diff(yaw)).sum())),
    }


def timeout_kind(reason: str, motion: dict[str, float]) -> str | None:
    """"trapped" or "slow" for a timeout (see TRAPPED_PROGRESS_M), None for other ends."""
    if reason != "timeout":
        return None
    return "trapped" if motion["progress_m"] < TRAPPED_PROGRESS_M else "slow"


def end_label(m: dict[str, Any]) -> str:
    """An episode's end for people: its reason, and for a timeout its kind."""
    kind = m.get("timeout_kind")
    return f"{m['reason']}, {kind}" if kind else m["reason"]


def end_note(m: dict[str, Any]) -> str:
    """One sentence on how the team moved before an episode ended (from `end_motion`)."""
    e = m["end_motion"]
    centre = np.mean(m["final_position_m"], axis=0)
    return (f"{end_label(m)} at {m['time_s']:.1f} s: over the last {e['window_s']:.0f} s the "
            f"robots' centre came {e['progress_m']:.1f} m closer to their targets' centre "
            f"(it moved {e['centre_travel_m']:.1f} m) and the box turned "
            f"{e['box_turn_deg']:.0f} deg; it ended at ({centre[0]:.1f}, {centre[1]:.1f}) m")


def episode_metrics(result: EpisodeResult, world: World) -> dict[str, Any]:
    """The metrics of one episode, as JSON-ready Python values.

    Keys: success, collided, reason, time_s, path_length_m (per robot), path_length_total_m,
    straight_line_total_m (sum of each robot's start-to-target distance, from the scenario's
    listed positions), path_ratio, final_error_m (per robot), min_obstacle_distance_m,
    max_abs_roll_deg, max_abs_pitch_deg (from the simulated box), energy_j (positive actuator
    work; None for the kinematic backend), final_speed_mps (the team's fastest robot at the
    end), end_motion (`end_motion` over the last END_WINDOW_S), timeout_kind ("trapped" or
    "slow" for a timeout, else None), scenario, physics.
    """
    team = world.scenario.team
    lengths = path_lengths(result.robot_pos)
    straight = float(np.linalg.norm(team.target - team.initial, axis=1).sum())
    final = result.robot_pos[-1, :, :2]
    rpy = np.degrees(result.rpy)
    energy = float(result.energy_j[-1]) if result.energy_j.size else float("nan")
    if result.t.size >= 2:
        last_v = np.linalg.norm(result.robot_pos[-1, :, :2] - result.robot_pos[-2, :, :2],
                                axis=1) / (result.t[-1] - result.t[-2])
        final_speed = float(last_v.max())
    else:
        final_speed = 0.0
    total = float(lengths.sum())
    motion = end_motion(result, team.target)
    return {
        "scenario": result.scenario,
        "physics": result.physics,
        "success": result.success,
        "collided": result.collided,
        "reason": result.reason,
        "time_s": round(float(result.time_s), 6),
        "path_length_m": [float(v) for v in lengths],
        "path_length_total_m": total,
        "straight_line_total_m": straight,
        "path_ratio": total / straight if straight > 0 else float("nan"),
        "final_error_m": [float(v) for v in np.linalg.norm(final - team.target, axis=1)],
        "final_position_m": final.tolist(),
        "min_obstacle_distance_m": float(np.min(result.obstacle_distance)),
        "max_abs_roll_deg": float(np.max(np.abs(rpy[:, 0]))),
        "max_abs_pitch_deg": float(np.max(np.abs(rpy[:, 1]))),
        "energy_j": energy if np.isfinite(energy) else None,
        "final_speed_mps": final_speed,
        "end_motion": motion,
        "timeout_kind": timeout_kind(result.reason, motion),
    }
