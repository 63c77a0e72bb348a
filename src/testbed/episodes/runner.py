"""Episodes: run B controllers on B worlds in lockstep and record their time histories."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from testbed.control.base import Controller, cap_speed
from testbed.control.sensing import Observation, Sensor
from testbed.episodes.faults import Fault, FaultInjector
from testbed.episodes.result import REASONS, EpisodeResult, StallRule
from testbed.sim.physics import make_backend
from testbed.sim.physics.base import TeamState
from testbed.sim.world import World
from testbed.terrain.clearance import ClearanceField

# (time [s], state) -> (B, N, 2) targets; the default is each robot's own fixed target.
TargetSource = Callable[[float, TeamState], np.ndarray]

RUNAWAY_SPEED_FACTOR = 10.0  # a robot faster than this times its speed cap is a physics failure
SWEEP_STEP_M = 0.02  # a move that may come within the threshold is checked this finely [m]


class _Histories:
    """The time histories of B episodes of N robots, and how and when each ended."""

    def __init__(self, cap_t: int, b_n: int, n_r: int) -> None:
        self.pos = np.zeros((cap_t, b_n, n_r, 3))
        self.cmd = np.zeros((cap_t, b_n, n_r, 2))
        self.box = np.zeros((cap_t, b_n, 3))
        self.quat = np.zeros((cap_t, b_n, 4))
        self.dobs = np.zeros((cap_t, b_n, n_r))
        self.dtgt = np.zeros((cap_t, b_n, n_r))
        self.energy = np.zeros((cap_t, b_n))
        self.internal = np.full((cap_t, b_n), np.nan)
        self.end_step = np.full(b_n, -1)
        self.reasons = [""] * b_n
        self.active = np.ones(b_n, dtype=bool)

    def end(self, hit: np.ndarray, reason: str, k: int) -> None:
        """End the running episodes where ``hit`` holds, at step k (the first reason wins)."""
        ended = hit & self.active
        if ended.any():  # the usual case is none: skip the per-episode loop
            for b in np.flatnonzero(ended):
                self.reasons[b], self.end_step[b], self.active[b] = reason, k, False

    def results(self, worlds: Sequence[World], physics: str, dt: float) -> list[EpisodeResult]:
        """One result per world, each history cut at its episode's end."""
        out = []
        for b, w in enumerate(worlds):
            e = int(self.end_step[b]) + 1
            out.append(EpisodeResult(
                scenario=w.scenario.name, physics=physics, reason=self.reasons[b],
                time_s=(e - 1) * dt, t=np.arange(e) * dt, robot_pos=self.pos[:e, b].copy(),
                commands=self.cmd[:e, b].copy(), box_pos=self.box[:e, b].copy(),
                box_quat=self.quat[:e, b].copy(), obstacle_distance=self.dobs[:e, b].copy(),
                target_distance=self.dtgt[:e, b].copy(), energy_j=self.energy[:e, b].copy(),
                internal_force_n=self.internal[:e, b].copy(),
            ))
        return out


class _Limits:
    """Per-episode limits and constants of a batch, as (B, ...) arrays."""

    def __init__(self, worlds: Sequence[World], dt: float) -> None:
        self.max_time = np.array([w.scenario.limits.max_time_s for w in worlds])
        self.tol = np.array([w.scenario.limits.target_tolerance_m for w in worlds])
        self.thr = np.array([w.scenario.limits.collision_threshold_m for w in worlds])
        self.vmax = np.array([w.scenario.robot.max_speed_mps for w in worlds])
        self.goals = np.stack([w.scenario.team.target for w in worlds])
        self.goal_centre = self.goals.mean(axis=1)  # (B, 2)
        self.extent = np.array([w.elevation.extent for w in worlds])  # (B, 2) [m]
        self.max_steps = int(math.ceil(float(self.max_time.max()) / dt - 1e-9))


def _broken(state: TeamState, h: _Histories, lim: _Limits, k: int, dt: float) -> np.ndarray:
    """A state no healthy simulation reaches: a physics failure, a robot far faster than any
    command, or a jump no such speed covers in one control period."""
    speed = np.hypot(state.robot_vel[..., 0], state.robot_vel[..., 1])
    fast = RUNAWAY_SPEED_FACTOR * lim.vmax[:, None]
    broken = state.failed | (speed > fast).any(axis=1)
    if k > 0:
        jump = state.robot_pos[..., :2] - h.pos[k - 1, ..., :2]
        broken |= (np.hypot(jump[..., 0], jump[..., 1]) > fast * dt).any(axis=1)
    return broken


def _collided(dist: np.ndarray, lim: _Limits, live: np.ndarray, b_n: int) -> np.ndarray:
    """Within the threshold of the obstacle region (`swept_distance` of the running rows)."""
    collided = np.zeros(b_n, dtype=bool)
    collided[live] = (dist <= lim.thr[live, None]).any(axis=1)
    return collided


def swept_distance(field: ClearanceField, before: np.ndarray, after: np.ndarray,
                   d_before: np.ndarray, d_after: np.ndarray, rows: np.ndarray,
                   thr: np.ndarray, step_m: float = SWEEP_STEP_M) -> np.ndarray:
    """(L, N) the least distance to the obstacle region along each robot's straight move from
    ``before`` to ``after`` (L, N, 2), where it may come within the threshold, else the
    distance at ``after``.

    The distance field is 1-Lipschitz, so a move of length s between points at distances a
    and b comes no nearer than (a + b - s) / 2: where that is above the threshold the move is
    clear and is not looked at. The others are sampled every ``step_m`` (at most), ends
    included, and their least sampled distance is taken, so a move that cuts the corner of an
    obstacle between two control steps is caught.

    Args:
        field: The clearance field of the batch.
        before, after: (L, N, 2) positions at the last and this control step in [m].
        d_before, d_after: (L, N) their distances to the obstacle region in [m].
        rows: (L,) each row's map in the field.
        thr: (L,) each row's collision threshold in [m].
        step_m: The sampling step in [m].
    """
    out = d_after.copy()
    seg = np.hypot(*(after - before).transpose(2, 0, 1))
    near = (d_before + d_after - seg) / 2.0 <= thr[:, None]
    if not near.any():
        return out
    e, r = np.nonzero(near)
    n = int(np.ceil(seg[e, r].max() / step_m)) + 1
    t = np.linspace(0.0, 1.0, max(n, 2))[None, :, None]
    pts = before[e, r][:, None, :] + t * (after[e, r] - before[e, r])[:, None, :]
    _, d = field.query(pts, rows[e])
    out[e, r] = np.minimum(d_after[e, r], d.min(axis=1))
    return out


def _stalled(h: _Histories, stall: StallRule, steps: int, k: int, goal_centre: np.ndarray
             ) -> np.ndarray:
    centre, before = h.box[k, :, :2], h.box[k - steps, :, :2]
    stuck = np.linalg.norm(centre - before, axis=-1) < stall.distance_m
    if stall.progress_m is not None:
        was = np.linalg.norm(before - goal_centre, axis=-1)
        gain = was - np.linalg.norm(centre - goal_centre, axis=-1)
        # close to the target, halving the distance counts as progress
        stuck |= gain < np.minimum(stall.progress_m, 0.5 * was)
    return stuck


def _record(h: _Histories, k: int, state: TeamState, dist: np.ndarray, broken: np.ndarray,
            live: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Write step k's state into the histories (a broken episode keeps its last valid state,
    not MuJoCo's reset) and return each robot's distance to its own final target."""
    h.pos[k], h.box[k], h.quat[k] = state.robot_pos, state.box_pos, state.box_quat
    bad = broken & h.active
    if k > 0 and bad.any():
        for arr in (h.pos, h.box, h.quat):
            arr[k, bad] = arr[k - 1, bad]
    h.dobs[k, live], h.energy[k] = dist, state.energy_j
    if state.internal_n is not None:
        h.internal[k] = state.internal_n
    # success is judged against each robot's own final target, whatever it steers to
    gap = h.pos[k, ..., :2] - goals
    err = np.hypot(gap[..., 0], gap[..., 1])
    h.dtgt[k] = err
    return err


class Lockstep:
    """B episodes in lockstep, one control step at a time: `observe` senses and judges the
    step, `act` applies the commands of the episodes still running. `run_episodes` drives it
    with a controller; an environment (`testbed.envs`) drives it with a learner's actions,
    through the very same steps.

    Termination, checked at every control step in this order: physics failure (a MuJoCo
    warning, a non-finite state, or a robot faster than RUNAWAY_SPEED_FACTOR times its speed
    cap or moving that far in one control period; the history then keeps the last valid
    state), a robot off the map, a robot within the collision threshold of the obstacle region
    (the nearest point of an obstacle cell or of the map's edge, at the control step or
    anywhere on its straight move since the last one: `swept_distance`), every robot within
    tolerance of its target (success), the stall rule, the time limit; then, after the
    controller's call, `halt` (a team that found no way to its targets). The loop has a
    step cap of ``ceil(max_time_s / control_dt_s)``.

    Args: as `run_episodes`'s (without the controller).
    """

    def __init__(self, worlds: Sequence[World], physics: str = "mujoco", *,
                 targets: TargetSource | None = None, stall: StallRule | None = None,
                 exact_energy: bool = False, energy: bool = True, fault: Fault | None = None,
                 fault_seed: int = 0) -> None:
        self.worlds = list(worlds)
        self.backend = make_backend(physics, self.worlds, exact_energy=exact_energy,
                                    energy=energy)
        b_n, n_r, dt = self.backend.n_episodes, self.backend.n_robots, self.backend.control_dt
        self.dt = dt
        self.lim = _Limits(self.worlds, dt)
        self.h = _Histories(self.lim.max_steps + 1, b_n, n_r)
        self.targets, self.stall = targets, stall
        self.stall_steps = int(round(stall.window_s / dt)) if stall else 0
        self.sensor = Sensor(self.worlds)
        self.inject = None if fault is None else FaultInjector(
            fault, fault_seed, [w.scenario.name for w in self.worlds], n_r, self.lim.max_time,
            dt)
        self.state = self.backend.reset()
        self.live = np.arange(b_n)  # the episodes running at the start of this step
        self.last_d = np.zeros((b_n, n_r))  # each robot's distance to the region last step
        self.k = 0  # the control step to observe next
        self.rows = np.arange(0)  # the episodes the last observation asked commands of
        self.sensed: Observation | None = None

    def observe(self) -> Observation | None:
        """Sense control step k, end the episodes that end there, and return the observation
        of those still running (``rows``, in order; what the controller sees, after any
        injected sensing fault), or None once every episode has ended."""
        h, lim, state, k = self.h, self.lim, self.state, self.k
        if k > lim.max_steps:
            return None
        b_n, live = self.backend.n_episodes, self.live
        t = k * self.dt
        tgt = lim.goals if self.targets is None else self.targets(t, state)
        # only the running episodes are observed (the rows of the others are never read)
        obs: Observation = self.sensor.observe(state, tgt, None if live.size == b_n else live, t)
        self.sensed = obs  # this step's sensing of the episodes running into it
        broken = _broken(state, h, lim, k, self.dt)
        dist = obs.true_distance  # the collision rule's (whatever the sensing range sees)
        if k > 0:
            dist = swept_distance(self.sensor.clearance, h.pos[k - 1, live, :, :2],
                                  state.robot_pos[live, :, :2], self.last_d[live], dist, live,
                                  lim.thr[live])
        self.last_d[live] = obs.true_distance
        err = _record(h, k, state, dist, broken, live, lim.goals)
        xy = state.robot_pos[..., :2]
        on_map = ((xy >= 0.0) & (xy <= lim.extent[:, None, :])).all(axis=(1, 2))
        h.end(broken, "physics", k)
        h.end(~on_map, "out_of_map", k)
        h.end(_collided(dist, lim, live, b_n), "collision", k)
        h.end((err <= lim.tol[:, None]).all(axis=1), "success", k)
        if self.stall_steps and k >= self.stall_steps:
            h.end(_stalled(h, self.stall, self.stall_steps, k, lim.goal_centre), "stalled", k)  # type: ignore[arg-type]
        h.end(t >= lim.max_time - 1e-9, "timeout", k)
        if not h.active.any():
            return None
        self.rows = rows = np.flatnonzero(h.active)
        # only the episodes still running are controlled (and pay for it)
        seen = obs if rows.size == live.size else obs.subset(np.searchsorted(live, rows))
        return seen if self.inject is None else self.inject.sense(seen)

    def halt(self, episodes: Sequence[int]) -> None:
        """End these running episodes at this control step as "halted": their teams stopped
        themselves, finding no way to their targets (the step's commands are not applied)."""
        hit = np.zeros(self.backend.n_episodes, dtype=bool)
        hit[np.asarray(list(episodes), dtype=np.intp)] = True
        self.h.end(hit, "halted", self.k)

    def act(self, raw: np.ndarray) -> None:
        """Apply (len(rows), N, 2) commands [m/s] to the running episodes (NaN or infinite
        components count as 0; each robot's is capped at its maximum speed) and step the
        physics one control period."""
        h, k, rows = self.h, self.k, self.rows
        cmd = np.zeros((self.backend.n_episodes, self.backend.n_robots, 2))
        raw = np.where(np.isfinite(raw), raw, 0.0)  # a NaN or infinite command is no command
        cmd[rows] = cap_speed(raw, self.lim.vmax[rows, None])
        if self.inject is not None:
            cmd[rows] = self.inject.act(cmd[rows], rows, k)
        cmd[~h.active] = 0.0  # an episode halted at this step (`halt`) moves no more
        h.cmd[k] = cmd
        self.state = self.backend.step(cmd, h.active)
        self.live = rows
        self.k = k + 1

    def results(self) -> list[EpisodeResult]:
        """Release the simulation and return one result per world, in order."""
        self.backend.release()
        return self.h.results(self.worlds, self.backend.name, self.dt)


def run_episodes(worlds: Sequence[World], controller: Controller, physics: str = "mujoco",
                 *, targets: TargetSource | None = None, stall: StallRule | None = None,
                 exact_energy: bool = False, energy: bool = True,
                 on_step: Callable[[int, int], None] | None = None,
                 fault: Fault | None = None, fault_seed: int = 0) -> list[EpisodeResult]:
    """Run one episode per world in lockstep with one controller call per control step.

    The controller sees the robots of all running episodes at once (``obs.episode`` says
    which), but computes each robot's command from its own observation row, so the teams
    stay decentralized. The episodes end as `Lockstep` says.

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
        fault: Optional injected fault (`testbed.episodes.faults`): between the sensing and
            the controller, and between the controller and the actuators.
        fault_seed: The seed of the fault's draws (with each scenario's name).

    Returns:
        One result per world, in order.
    """
    bind = getattr(controller, "bind", None)
    if bind is not None:  # a controller that needs its maps first (a guided GFS plans them)
        controller = bind(worlds)
    run = Lockstep(worlds, physics, targets=targets, stall=stall, exact_energy=exact_energy,
                   energy=energy, fault=fault, fault_seed=fault_seed)
    halted = getattr(controller, "halted", None)  # a team that may find it has no way
    while (obs := run.observe()) is not None:
        commands = controller(obs)
        if halted is not None:
            run.halt(halted())
        run.act(commands)
        if on_step is not None:
            on_step(run.k, run.lim.max_steps)
    results = run.results()
    record = getattr(controller, "link_record", None)  # a team that shares what it senses
    if record is not None:
        results = [dataclasses.replace(r, link=record(b)) for b, r in enumerate(results)]
    return results


def run_episode(world: World, controller: Controller, physics: str = "mujoco",
                **kwargs) -> EpisodeResult:
    """Run a single episode (see `run_episodes`)."""
    return run_episodes([world], controller, physics, **kwargs)[0]


__all__ = ["REASONS", "EpisodeResult", "Lockstep", "StallRule", "TargetSource", "run_episode",
           "run_episodes"]
