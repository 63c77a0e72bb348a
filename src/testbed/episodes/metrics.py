"""Episode metrics: named numbers a user reads, computed from an episode's histories."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from testbed.episodes.result import EpisodeResult

if TYPE_CHECKING:
    from testbed.sim.world import World

# A timeout is "trapped" when, over the episode's last END_WINDOW_S, the centre of the robots
# came less than TRAPPED_PROGRESS_M closer to the centre of their targets; otherwise "slow"
# (still closing in when time ran out). A team at 1.5 m/s covers 45 m in that window.
END_WINDOW_S = 30.0
TRAPPED_PROGRESS_M = 1.0
TIMEOUT_KINDS = (f"a timeout is 'trapped' when the team came less than {TRAPPED_PROGRESS_M:g} m "
                 f"closer to its targets in the last {END_WINDOW_S:g} s, else 'slow'")

MIN_TRAVEL_M = 0.01  # a box that travelled less has no energy per metre [m]


def path_lengths(robot_pos: np.ndarray) -> np.ndarray:
    """(N,) planar path length of each robot in [m] from (T, N, >=2) positions."""
    if robot_pos.shape[0] < 2:
        return np.zeros(robot_pos.shape[1])
    steps = np.diff(robot_pos[..., :2], axis=0)
    return np.hypot(steps[..., 0], steps[..., 1]).sum(axis=0)


@dataclass(frozen=True)
class EndMotion:
    """How a team moved over the last seconds of an episode (see `end_motion`).

    Attributes:
        window_s: Length of the window used, in [s].
        progress_m: How much closer the centre of the robots came to the centre of their
            targets, in [m] (negative if it got farther).
        centre_travel_m: Path length of that centre, in [m].
        box_turn_deg: The box's accumulated absolute yaw change, from the simulated body.
    """

    window_s: float
    progress_m: float
    centre_travel_m: float
    box_turn_deg: float


def end_motion(result: EpisodeResult, targets: np.ndarray, window_s: float = END_WINDOW_S
               ) -> EndMotion:
    """How the team moved over the last ``window_s`` of an episode (all of it, if shorter).

    Args:
        result: The episode.
        targets: (N, 2) the robots' targets in [m].
        window_s: Length of the window in [s].

    Returns:
        The window's motion (see `EndMotion`).
    """
    t = result.t
    if t.size < 2:
        return EndMotion(0.0, 0.0, 0.0, 0.0)
    k0 = int(np.searchsorted(t, t[-1] - window_s - 1e-9))
    centre = result.robot_pos[k0:, :, :2].mean(axis=1)
    goal = np.asarray(targets, dtype=float).mean(axis=0)
    gap = np.linalg.norm(centre - goal, axis=1)
    steps = np.diff(centre, axis=0)
    yaw = np.unwrap(result.rpy[k0:, 2])
    return EndMotion(
        window_s=float(t[-1] - t[k0]),
        progress_m=float(gap[0] - gap[-1]),
        centre_travel_m=float(np.hypot(steps[:, 0], steps[:, 1]).sum()),
        box_turn_deg=float(np.degrees(np.abs(np.diff(yaw)).sum())),
    )


def timeout_kind(reason: str, motion: EndMotion) -> str | None:
    """"trapped" or "slow" for a timeout (see TRAPPED_PROGRESS_M), None for other ends."""
    if reason != "timeout":
        return None
    return "trapped" if motion.progress_m < TRAPPED_PROGRESS_M else "slow"


@dataclass(frozen=True)
class EpisodeMetrics:
    """The numbers a user reads of one episode (``metrics.json`` is `to_dict`).

    Attributes:
        scenario: Scenario name.
        physics: Backend name.
        success: The task done within every limit: the team ``reached`` its targets, with no
            collision on the way, and the box's roll and pitch stayed below the scenario's
            ``max_tilt_deg`` throughout (``within_tilt_limit``).
        reached: Every robot within tolerance of its target at once (the episode's end,
            whatever the tilt on the way).
        within_tilt_limit: The box's |roll| and |pitch| stayed below ``max_tilt_deg`` at
            every sample.
        collided: A robot came within the collision threshold of an obstacle or the map's
            edge, or left the map.
        reason: How the episode ended (`testbed.episodes.result.REASONS`).
        time_s: Episode time at the end in [s].
        path_length_m: Each robot's planar path length in [m].
        path_length_total_m: Their sum in [m] (paper Eq. 10).
        straight_line_total_m: Sum of each robot's start-to-target distance, from the
            scenario's listed positions, in [m].
        path_ratio: path_length_total_m / straight_line_total_m.
        final_error_m: Each robot's distance to its target at the end in [m].
        final_position_m: Each robot's final (x, y) in [m].
        min_obstacle_distance_m: Smallest nearest-obstacle distance of any robot, in [m].
        max_abs_roll_deg: Largest |roll| of the simulated box in [deg].
        max_abs_pitch_deg: Largest |pitch| of the simulated box in [deg].
        energy_j: Positive actuator work in [J] (None for the kinematic backend).
        final_speed_mps: The fastest robot's speed at the end in [m/s].
        end_motion: How the team moved over the last END_WINDOW_S.
        timeout_kind: "trapped" or "slow" for a timeout, else None.
        link: The modelled link between the robots (its delay, loss and range, the messages
            it carried) and the team's re-plans, where the robots share what they sense;
            None where nothing passes between them.
        internal_force_mean_n: The mean over the control steps of the internal force of the
            robots' drive forces, the part that squeezes or stretches the box instead of
            moving it, in [N] (`testbed.sim.internal`; None where not modelled).
        internal_force_p95_n: Its 95th percentile over the control steps in [N].
        internal_force_max_n: Its largest value in [N].
        object_travel_m: The box centre's planar path length in [m].
        energy_per_m_j: ``energy_j`` per metre of ``object_travel_m`` in [J/m] (None where
            energy is not modelled or the box moved less than ``MIN_TRAVEL_M``).
    """

    scenario: str
    physics: str
    success: bool
    reached: bool
    within_tilt_limit: bool
    collided: bool
    reason: str
    time_s: float
    path_length_m: list[float] = field(repr=False)
    path_length_total_m: float
    straight_line_total_m: float
    path_ratio: float
    final_error_m: list[float] = field(repr=False)
    final_position_m: list[list[float]] = field(repr=False)
    min_obstacle_distance_m: float
    max_abs_roll_deg: float
    max_abs_pitch_deg: float
    energy_j: float | None
    final_speed_mps: float
    end_motion: EndMotion
    timeout_kind: str | None
    link: dict | None = None
    internal_force_mean_n: float | None = None
    internal_force_p95_n: float | None = None
    internal_force_max_n: float | None = None
    object_travel_m: float = 0.0
    energy_per_m_j: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The metrics as JSON-ready Python values (the keys of ``metrics.json``)."""
        return asdict(self)  # end_motion too: asdict recurses into dataclasses

    @property
    def end_label(self) -> str:
        """The end for people: its reason, for a timeout its kind, and a tilt over the limit."""
        label = f"{self.reason}, {self.timeout_kind}" if self.timeout_kind else self.reason
        return label if self.within_tilt_limit else f"{label}, tilt over the limit"

    def end_note(self) -> str:
        """One sentence on how the team moved before the episode ended."""
        e = self.end_motion
        centre = np.mean(self.final_position_m, axis=0)
        return (f"{self.end_label} at {self.time_s:.1f} s: over the last {e.window_s:.0f} s "
                f"the robots' centre came {e.progress_m:.1f} m closer to their targets' "
                f"centre (it moved {e.centre_travel_m:.1f} m) and the box turned "
                f"{e.box_turn_deg:.0f} deg; it ended at ({centre[0]:.1f}, {centre[1]:.1f}) m")


def episode_metrics(result: EpisodeResult, world: World) -> EpisodeMetrics:
    """The metrics of one episode (see `EpisodeMetrics`)."""
    team = world.scenario.team
    lengths = path_lengths(result.robot_pos)
    straight = float(np.linalg.norm(team.target - team.initial, axis=1).sum())
    final = result.robot_pos[-1, :, :2]
    rpy = np.degrees(result.rpy)
    energy = float(result.energy_j[-1])  # NaN where not modelled; every episode has a sample
    if result.t.size >= 2:
        last_v = np.linalg.norm(result.robot_pos[-1, :, :2] - result.robot_pos[-2, :, :2],
                                axis=1) / (result.t[-1] - result.t[-2])
        final_speed = float(last_v.max())
    else:
        final_speed = 0.0
    total = float(lengths.sum())
    step = np.diff(result.box_pos[:, :2], axis=0)
    travel = float(np.hypot(step[:, 0], step[:, 1]).sum())
    motion = end_motion(result, team.target)
    roll, pitch = float(np.max(np.abs(rpy[:, 0]))), float(np.max(np.abs(rpy[:, 1])))
    limit = world.scenario.limits.max_tilt_deg
    within_tilt = bool(roll < limit and pitch < limit)  # NaN (no attitude) is not within
    return EpisodeMetrics(
        scenario=result.scenario,
        physics=result.physics,
        success=bool(result.success and within_tilt),
        reached=result.success,
        within_tilt_limit=within_tilt,
        collided=result.collided,
        reason=result.reason,
        time_s=round(float(result.time_s), 6),
        path_length_m=[float(v) for v in lengths],
        path_length_total_m=total,
        straight_line_total_m=straight,
        path_ratio=total / straight if straight > 0 else float("nan"),
        final_error_m=[float(v) for v in np.linalg.norm(final - team.target, axis=1)],
        final_position_m=final.tolist(),
        min_obstacle_distance_m=float(np.min(result.obstacle_distance)),
        max_abs_roll_deg=roll,
        max_abs_pitch_deg=pitch,
        energy_j=energy if np.isfinite(energy) else None,
        final_speed_mps=final_speed,
        end_motion=motion,
        timeout_kind=timeout_kind(result.reason, motion),
        link=getattr(result, "link", None),
        **_internal(result), object_travel_m=travel,
        energy_per_m_j=energy / travel if np.isfinite(energy) and travel >= MIN_TRAVEL_M
        else None,
    )


def _internal(result: EpisodeResult) -> dict[str, float | None]:
    """The internal force's mean, 95th percentile and maximum over the control steps (None
    where it is not modelled)."""
    f = getattr(result, "internal_force_n", None)
    f = np.empty(0) if f is None else f[np.isfinite(f)]
    if f.size == 0:
        return {"internal_force_mean_n": None, "internal_force_p95_n": None,
                "internal_force_max_n": None}
    return {"internal_force_mean_n": float(f.mean()),
            "internal_force_p95_n": float(np.percentile(f, 95)),
            "internal_force_max_n": float(f.max())}
