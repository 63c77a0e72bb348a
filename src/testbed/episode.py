"""Episodes: run B controllers on B worlds in lockstep and record their time histories."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from testbed.controller import Controller, cap_speed
from testbed.physics import make_backend
from testbed.physics.base import TeamState
from testbed.rotations import quat_to_rpy
from testbed.sensing import Observation, Sensor
from testbed.world import World

REASONS = ("success", "collision", "out_of_map", "timeout", "physics", "stalled")

# (time [s], state) -> (B, N, 2) targets; the default is each robot's own fixed target.
TargetSource = Callable[[float, TeamState], np.ndarray]


@dataclass(frozen=True)
class StallRule:
    """End an episode early ("stalled") when, over the last `window_s`, the team's centre
    moved less than `distance_m`, or (with `progress_m`) came less than `progress_m` closer
    to the centre of the team's targets (or, closer than 2 `progress_m`, did not halve that
    distance).

    Meant for training, where stuck or wandering teams would otherwise run to the time limit.
    """

    window_s: float = 20.0
    distance_m: float = 0.05
    progress_m: float | None = None


@dataclass(frozen=True)
class EpisodeResult:
    """One episode's outcome and time histories (T samples, the last at the end).

    Attributes:
        scenario: Scenario name.
        physics: Backend name.
        reason: One of REASONS.
        time_s: Episode time at the end in [s].
        t: (T,) sample times in [s].
        robot_pos: (T, N, 3) robot positions in [m].
        commands: (T, N, 2) commands applied after each sample in [m/s] (0 at the end).
        box_pos: (T, 3) box centre in [m].
        box_quat: (T, 4) box orientation (w, x, y, z).
        obstacle_distance: (T, N) each robot's nearest-obstacle distance in [m].
        target_distance: (T, N) each robot's distance to its target in [m].
        energy_j: (T,) cumulative positive actuator work in [J] (NaN if not modelled).
    """

    scenario: str
    physics: str
    reason: str
    time_s: float
    t: np.ndarray = field(repr=False)
    robot_pos: np.ndarray = field(repr=False)
    commands: np.ndarray = field(repr=False)
    box_pos: np.ndarray = field(repr=False)
    box_quat: np.ndarray = field(repr=False)
    obstacle_distance: np.ndarray = field(repr=False)
    target_distance: np.ndarray = field(repr=False)
    energy_j: np.ndarray = field(repr=False)

    @property
    def success(self) -> bool:
        """Every robot reached its target together."""
        return self.reason == "success"

    @property
    def collided(self) -> bool:
        """A robot came within the collision threshold of an obstacle or left the map."""
        return self.reason in ("collision", "out_of_map")

    @property
    def rpy(self) -> np.ndarray:
        """(T, 3) box roll, pitch, yaw (3-2-1 Euler) in [rad], from the simulated body."""
        return quat_to_rpy(self.box_quat)

    def to_npz_dict(self) -> dict[str, np.ndarray]:
        """The histories as arrays for ``numpy.savez``."""
        return {
            "t": self.t, "robot_pos": self.robot_pos, "commands": self.commands,
            "box_pos": self.box_pos, "box_quat": self.box_quat, "box_rpy": self.rpy,
            "obstacle_distance": self.obstacle_distance,
            "target_distance": self.target_distance, "energy_j": self.energy_j,
            "reason": np.array(self.reason), "scenario": np.array(self.scenario),
            "physics": np.array(self.physics),
        }


RUNAWAY_SPEED_FACTOR = 10.0  # a robot faster than this times its speed cap is a physics failure


def _static_targets(worlds: Sequence[World]) -> np.ndarray:
    return np.stack([w.scenario.team.target for w in worlds])


def run_episodes(worlds: Sequence[World], controller: Controller, physics: str = "mujoco",
                 *, targets: TargetSource | None = None, stall: StallRule | None = None,
                 exact_energy: bool = False, energy: bool = True,
                 on_step: Callable[[int, int], None] | None = None) -> list[EpisodeResult]:
    """Run one episode per world in lockstep with one controller call per control step.

    The controller sees the robots of all running episodes at once (``obs.episode`` says
    which), but computes each robot's command from its own observation row, so the teams
    stay decentralized.

    Termination, checked at every control step in this order: physics failure (a MuJoCo
    warning, a non-finite state, or a robot faster than RUNAWAY_SPEED_FACTOR times its speed
    cap or moving that far in one control period; the history then keeps the last valid
    state), a robot off
    the map, a robot within the collision threshold of an obstacle cell's centre or on such
    a cell, every robot within
    tolerance of its target (success), the stall rule, the time limit. The loop has a step
    cap of ``ceil(max_time_s / control_dt_s)``.

    Args:
        worlds: One world per episode (the same World may appear several times).
        controller: The controller, batched over episodes and robots.
        physics: "mujoco" or "kinematic".
        targets: Optional moving target source (e.g. planner waypoints); default: each
            robot's own fixed target.
        stall: Optional stall rule.
        exact_energy: Integrate actuator work every physics step (MuJoCo).
        energy: False skips the actuator work (MuJoCo; ``energy_j`` is then NaN).
        on_step: Progress callback (step, max_steps).

    Returns:
        One result per world, in order.
    """
    backend = make_backend(physics, worlds, exact_energy=exact_energy, energy=energy)
    b_n, n_r = backend.n_episodes, backend.n_robots
    dt = backend.control_dt
    max_time = np.array([w.scenario.limits.max_time_s for w in worlds])
    tol = np.array([w.scenario.limits.target_tolerance_m for w in worlds])
    thr = np.array([w.scenario.limits.collision_threshold_m for w in worlds])
    vmax = np.array([w.scenario.robot.max_speed_mps for w in worlds])
    goals = _static_targets(worlds)
    goal_centre = goals.mean(axis=1)  # (B, 2)
    extent = np.array([w.elevation.extent for w in worlds])  # (B, 2) [m]
    half_cell = np.array([(w.tmap.dx / 2, w.tmap.dy / 2) for w in worlds])  # (B, 2) [m]
    # a robot on an obstacle cell is within its half diagonal of the cell's centre, so the
    # cell test can add collisions only where that is more than the threshold
    cell_test = bool((np.hypot(half_cell[:, 0], half_cell[:, 1]) > thr).any())
    max_steps = int(math.ceil(float(max_time.max()) / dt - 1e-9))
    cap_t = max_steps + 1

    hist_pos = np.zeros((cap_t, b_n, n_r, 3))
    hist_cmd = np.zeros((cap_t, b_n, n_r, 2))
    hist_box = np.zeros((cap_t, b_n, 3))
    hist_quat = np.zeros((cap_t, b_n, 4))
    hist_dobs = np.zeros((cap_t, b_n, n_r))
    hist_dtgt = np.zeros((cap_t, b_n, n_r))
    hist_energy = np.zeros((cap_t, b_n))
    end_step = np.full(b_n, -1)
    reasons = [""] * b_n
    active = np.ones(b_n, dtype=bool)
    stall_steps = int(round(stall.window_s / dt)) if stall else 0

    def end(hit: np.ndarray, reason: str, k: int) -> None:
        """End the running episodes where ``hit`` holds, at step k (the first reason wins)."""
        ended = hit & active
        if ended.any():  # the usual case is none: skip the per-episode loop
            for b in np.flatnonzero(ended):
                reasons[b], end_step[b], active[b] = reason, k, False

    sensor = Sensor(worlds)
    state = backend.reset()
    live = np.arange(b_n)  # the episodes running at the start of this step
    for k in range(cap_t):
        t = k * dt
        tgt = goals if targets is None else targets(t, state)
        # only the running episodes are observed (the rows of the others are never read)
        obs: Observation = sensor.observe(state, tgt, None if live.size == b_n else live)
        # a state no healthy simulation reaches: a robot far faster than any command
        speed = np.hypot(state.robot_vel[..., 0], state.robot_vel[..., 1])
        fast = RUNAWAY_SPEED_FACTOR * vmax[:, None]
        broken = state.failed | (speed > fast).any(axis=1)
        if k > 0:  # or a jump no such speed covers in one control period
            jump = state.robot_pos[..., :2] - hist_pos[k - 1, ..., :2]
            broken |= (np.hypot(jump[..., 0], jump[..., 1]) > fast * dt).any(axis=1)
        hist_pos[k], hist_box[k], hist_quat[k] = state.robot_pos, state.box_pos, state.box_quat
        bad = broken & active
        if k > 0 and bad.any():  # keep the last valid state, not MuJoCo's reset
            for h in (hist_pos, hist_box, hist_quat):
                h[k, bad] = h[k - 1, bad]
        hist_dobs[k, live], hist_energy[k] = obs.obstacle_distance, state.energy_j
        collided = np.zeros(b_n, dtype=bool)
        # within the threshold of an obstacle cell's centre, or on the cell itself (which
        # matters only for cells wider than the threshold): the nearest centre of a point in
        # a cell is that cell's
        near = obs.obstacle_distance <= thr[live, None]
        if cell_test:
            off = np.abs(obs.obstacle - obs.position)  # NaN where the map has no obstacle
            near |= ((off[..., 0] <= half_cell[live, 0, None])
                     & (off[..., 1] <= half_cell[live, 1, None]))
        collided[live] = near.any(axis=1)
        # success is judged against each robot's own final target, whatever it steers to
        gap = hist_pos[k, ..., :2] - goals
        err = np.hypot(gap[..., 0], gap[..., 1])
        hist_dtgt[k] = err
        xy = state.robot_pos[..., :2]
        on_map = ((xy >= 0.0) & (xy <= extent[:, None, :])).all(axis=(1, 2))
        checks = (
            ("physics", broken),
            ("out_of_map", ~on_map),
            ("collision", collided),
            ("success", (err <= tol[:, None]).all(axis=1)),
        )
        for reason, hit in checks:
            end(hit, reason, k)
        if stall_steps and k >= stall_steps:
            centre, before = hist_box[k, :, :2], hist_box[k - stall_steps, :, :2]
            stuck = np.linalg.norm(centre - before, axis=-1) < stall.distance_m  # type: ignore[union-attr]
            if stall.progress_m is not None:  # type: ignore[union-attr]
                was = np.linalg.norm(before - goal_centre, axis=-1)
                gain = was - np.linalg.norm(centre - goal_centre, axis=-1)
                # close to the target, halving the distance counts as progress
                stuck |= gain < np.minimum(stall.progress_m, 0.5 * was)  # type: ignore[union-attr]
            end(stuck, "stalled", k)
        end(t >= max_time - 1e-9, "timeout", k)
        if not active.any():
            break
        rows = np.flatnonzero(active)
        cmd = np.zeros((b_n, n_r, 2))
        # only the episodes still running are controlled (and pay for it)
        raw = controller(obs if rows.size == live.size
                         else obs.subset(np.searchsorted(live, rows)))
        raw = np.where(np.isfinite(raw), raw, 0.0)  # a NaN or infinite command is no command
        cmd[rows] = cap_speed(raw, vmax[rows, None])
        hist_cmd[k] = cmd
        state = backend.step(cmd, active)
        live = rows
        if on_step is not None:
            on_step(k + 1, max_steps)

    backend.release()
    results = []
    for b, w in enumerate(worlds):
        e = int(end_step[b]) + 1
        results.append(EpisodeResult(
            scenario=w.scenario.name, physics=backend.name, reason=reasons[b],
            time_s=(e - 1) * dt, t=np.arange(e) * dt, robot_pos=hist_pos[:e, b].copy(),
            commands=hist_cmd[:e, b].copy(), box_pos=hist_box[:e, b].copy(),
            box_quat=hist_quat[:e, b].copy(), obstacle_distance=hist_dobs[:e, b].copy(),
            target_distance=hist_dtgt[:e, b].copy(), energy_j=hist_energy[:e, b].copy(),
        ))
    return results


def run_episode(world: World, controller: Controller, physics: str = "mujoco",
                **kwargs) -> EpisodeResult:
    """Run a single episode (see `run_episodes`)."""
    return run_episodes([world], controller, physics, **kwargs)[0]


__all__ = ["REASONS", "EpisodeResult", "StallRule", "TargetSource", "cap_speed", "run_episode",
           "run_episodes"]
