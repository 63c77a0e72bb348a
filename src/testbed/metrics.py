"""Episode metrics: named numbers a user reads, computed from an episode's histories."""

from __future__ import annotations

from typing import Any

import numpy as np

from testbed.episode import EpisodeResult
from testbed.world import World


def path_lengths(robot_pos: np.ndarray) -> np.ndarray:
    """(N,) planar path length of each robot in [m] from (T, N, >=2) positions."""
    if robot_pos.shape[0] < 2:
        return np.zeros(robot_pos.shape[1])
    steps = np.diff(robot_pos[..., :2], axis=0)
    return np.hypot(steps[..., 0], steps[..., 1]).sum(axis=0)


def episode_metrics(result: EpisodeResult, world: World) -> dict[str, Any]:
    """The metrics of one episode, as JSON-ready Python values.

    Keys: success, collided, reason, time_s, path_length_m (per robot), path_length_total_m,
    straight_line_total_m (sum of each robot's start-to-target distance, from the scenario's
    listed positions), path_ratio, final_error_m (per robot), min_obstacle_distance_m,
    max_abs_roll_deg, max_abs_pitch_deg (from the simulated box), energy_j (positive actuator
    work; None for the kinematic backend), final_speed_mps (the team's fastest robot at the
    end), scenario, physics.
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
    }
