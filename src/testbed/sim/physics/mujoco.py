"""MuJoCo backend: one MjData per episode, stepped in lockstep, state read off the bodies."""

from __future__ import annotations

import time
import weakref
from collections.abc import Sequence
from typing import NamedTuple

import mujoco
import numpy as np

from testbed.sim.internal import internal_force
from testbed.sim.physics.base import TeamState, team_size
from testbed.sim.rotations import rotate
from testbed.sim.world import World

STEP_TIMER = {"seconds": 0.0, "calls": 0}  # wall time spent inside mj_step, for benchmarks

# MjData of finished batches, per world, for reuse (`reset` puts every field back to the
# keyframe, so a reused MjData behaves exactly like a new one); dropped with the world.
_SPARE: weakref.WeakKeyDictionary[World, list[mujoco.MjData]] = weakref.WeakKeyDictionary()


def _quiet_warning(message: str) -> None:
    """MuJoCo's warnings are counted in ``MjData.warning`` and end the episode as "physics";
    its default handler would also print each one and write MUJOCO_LOG.TXT."""


if mujoco.get_mju_user_warning() is None:  # keep a handler the user installed
    mujoco.set_mju_user_warning(_quiet_warning)


class _View(NamedTuple):
    """One episode's model, data and the buffers the step loop reads and writes (views into
    the MjData, made once, so that the loop pays no attribute look-ups)."""

    model: mujoco.MjModel
    data: mujoco.MjData
    ctrl: np.ndarray  # (2N,) actuator controls, robot by robot, x then y
    force: np.ndarray  # (2N,) actuator forces
    velocity: np.ndarray  # (2N,) actuator velocities
    warnings: np.ndarray  # MuJoCo's warning counters
    box_qpos: np.ndarray  # (7,) the box's free-joint position and quaternion (w, x, y, z)
    box_qvel: np.ndarray  # (6,) its linear and angular velocity


def box_qpos(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The (7,) view of the box's free-joint state in ``data`` (position, quaternion w x y z):
    the one place that knows the box's qpos address."""
    adr = int(model.joint("box_joint").qposadr[0])
    return data.qpos[adr:adr + 7]


def set_box_pose(model: mujoco.MjModel, data: mujoco.MjData, pos: np.ndarray,
                 quat: np.ndarray) -> None:
    """Put the box (and so the welded robots) at a pose, e.g. to replay a history."""
    view = box_qpos(model, data)
    view[:3], view[3:] = pos, quat


def _take_data(world: World) -> mujoco.MjData:
    spare = _SPARE.get(world)
    return spare.pop() if spare else mujoco.MjData(world.model)


class MujocoBackend:
    """B MuJoCo simulations of the transport world, one control period per `step`.

    Robot positions and velocities, the box pose and its attitude all come from the simulated
    free body: robot contact points are the box's pose applied to the robots' fixed body-frame
    offsets (they are welded to the box), and their velocities are ``v + w x r``.

    Energy is the positive work of the velocity actuators, sum over actuators of
    ``max(0, force * velocity)``: integrated every physics step with ``exact_energy``, or
    sampled once per control step otherwise (cheaper), or not at all with ``energy=False``
    (NaN; training skips it when the fitness has no energy term). The internal force
    (`testbed.sim.internal`) of the robots' drive forces is sampled at the end of each
    control period where energy is modelled (NaN otherwise).
    """

    name = "mujoco"

    def __init__(self, worlds: Sequence[World], exact_energy: bool = False,
                 energy: bool = True) -> None:
        self.n_robots = team_size(worlds)
        self.worlds = list(worlds)
        self.n_episodes = len(worlds)
        sims = {w.scenario.simulation for w in worlds}
        if len(sims) != 1:
            raise ValueError("all worlds in a batch need the same [simulation] settings")
        sim = sims.pop()
        self.control_dt = sim.control_dt_s
        self.substeps = sim.substeps
        self.settle_steps = int(round(sim.settle_s / sim.timestep_s))
        self.exact_energy = exact_energy
        self.energy = energy or exact_energy
        self.models = [w.model for w in worlds]
        self.datas = [_take_data(w) for w in worlds]
        n_act = 2 * self.n_robots
        for w in worlds:
            expected = np.arange(n_act).reshape(self.n_robots, 2)
            if not np.array_equal(w.ids.actuators, expected):
                raise RuntimeError("actuators are not ordered robot by robot, x then y")
        # Views into each MjData's buffers (they live as long as the data), made once: the
        # per-step loop then pays no attribute look-ups.
        self._views = [
            _View(m, d, d.ctrl[:n_act], d.actuator_force[:n_act], d.actuator_velocity[:n_act],
                  d.warning.number, d.qpos[w.ids.box_qpos:w.ids.box_qpos + 7],
                  d.qvel[w.ids.box_qvel:w.ids.box_qvel + 6])
            for m, d, w in zip(self.models, self.datas, worlds, strict=True)
        ]
        offsets = np.zeros((self.n_episodes, self.n_robots, 3))
        for b, w in enumerate(worlds):
            offsets[b, :, :2] = w.layout.offsets
            offsets[b, :, 2] = -w.leg_m
        self._offsets = offsets
        self._qpos = np.zeros((self.n_episodes, 7))
        self._qvel = np.zeros((self.n_episodes, 6))
        self._failed = np.zeros(self.n_episodes, dtype=bool)
        self._energy = np.zeros(self.n_episodes)
        self._robot_pos = np.zeros((self.n_episodes, self.n_robots, 3))
        self._robot_vel = np.zeros((self.n_episodes, self.n_robots, 2))
        self._force = np.zeros((self.n_episodes, n_act))
        self._velocity = np.zeros_like(self._force)
        self._warnings = np.zeros((self.n_episodes, len(self.datas[0].warning)), dtype=int)
        self._attach = np.full((self.n_episodes, self.n_robots, 2), np.nan)
        self._internal = np.full(self.n_episodes, np.nan)

    def reset(self) -> TeamState:
        """Spawn each team at its start pose and let it settle under zero commands."""
        for b, (m, d) in enumerate(zip(self.models, self.datas, strict=True)):
            mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
            mujoco.mj_forward(m, d)
            if self.settle_steps:
                t0 = time.perf_counter()
                mujoco.mj_step(m, d, self.settle_steps)
                STEP_TIMER["seconds"] += time.perf_counter() - t0
            d.time = 0.0
            self._failed[b] = bool(d.warning.number.any())
            self._attachment(b)
        self._energy[:] = 0.0 if self.energy else np.nan
        every = list(range(self.n_episodes))
        self._read(every)
        return self._state(every)

    def release(self) -> None:
        """Hand the MjData back for reuse by later batches on the same worlds (end of use)."""
        for w, d in zip(self.worlds, self.datas, strict=True):
            _SPARE.setdefault(w, []).append(d)
        self.datas, self._views = [], []

    def step(self, commands: np.ndarray, active: np.ndarray) -> TeamState:
        """Advance the active episodes by one control period under (B, N, 2) commands."""
        dt = self.control_dt
        flat = commands.reshape(self.n_episodes, -1)
        rows = np.flatnonzero(active).tolist()
        if self.exact_energy:
            self._step_exact(flat, rows)
        else:
            force, velocity, warnings = self._force, self._velocity, self._warnings
            timer = time.perf_counter
            spent = 0.0
            qpos, qvel, energy, views = self._qpos, self._qvel, self.energy, self._views
            for b in rows:
                m, d, ctrl, f, v, w, q, qd = views[b]
                ctrl[:] = flat[b]
                t0 = timer()
                mujoco.mj_step(m, d, self.substeps)
                spent += timer() - t0
                warnings[b], qpos[b], qvel[b] = w, q, qd
                if energy:
                    force[b], velocity[b] = f, v
                    self._attachment(b)
            STEP_TIMER["seconds"] += spent
            STEP_TIMER["calls"] += len(rows)
            if self.energy:
                power = force[rows] * velocity[rows]
                self._energy[rows] += np.where(power > 0.0, power, 0.0).sum(axis=1) * dt
        self._failed[rows] |= self._warnings[rows].any(axis=1)
        self._check_finite()
        return self._state(rows)

    def _step_exact(self, flat: np.ndarray, rows: list[int]) -> None:
        """One control period with the actuator work integrated every physics step."""
        sub_dt = self.control_dt / self.substeps
        for b in rows:
            m, d, ctrl, force, velocity, warnings, _, _ = self._views[b]
            ctrl[:] = flat[b]
            work = 0.0
            for _ in range(self.substeps):
                mujoco.mj_step(m, d)
                p = force * velocity
                work += float(p[p > 0].sum()) * sub_dt
            self._energy[b] += work
            self._warnings[b] = warnings
            self._attachment(b)
        self._read(rows)

    def _attachment(self, b: int) -> None:
        """Episode b's planar drive force of each robot on the team [N] at the end of the
        control period: its velocity actuators' forces (MuJoCo's ``actuator_force``), where
        energy is modelled. The robots are fixed bodies of the box's tree (no joint, no
        equality constraint), so MuJoCo's interaction forces (``cfrc_int``) do not carry the
        actuators' forces; these are the forces the robots put on the one rigid body."""
        if self.energy:
            self._attach[b] = self._views[b].force.reshape(self.n_robots, 2)

    def _read(self, rows: list[int]) -> None:
        qpos, qvel, views = self._qpos, self._qvel, self._views
        for b in rows:
            view = views[b]
            qpos[b] = view.box_qpos
            qvel[b] = view.box_qvel
        self._check_finite()

    def _check_finite(self) -> None:
        qpos, qvel = self._qpos, self._qvel
        self._failed |= ~(np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1))

    def box_pose(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Episode b's box position (3,) and quaternion (4,: w, x, y, z) after the last step."""
        return self._qpos[b, :3].copy(), self._qpos[b, 3:7].copy()

    def robot_positions(self) -> np.ndarray:
        """(B, N, 3) every robot's contact point after the last step, in [m]."""
        return self._robot_pos.copy()

    def _state(self, rows: list[int]) -> TeamState:
        """The state of every episode; the robots of ``rows`` (those just stepped) recomputed."""
        qpos, qvel = self._qpos[rows], self._qvel[rows]
        n = self.n_robots
        # the robots' body-frame offsets and the body angular velocity, to the world frame
        # in one rotation
        vecs = np.concatenate([self._offsets[rows], qvel[:, None, 3:6]], axis=1)
        turned = rotate(qpos[:, None, 3:7], vecs)
        r_world, omega = turned[:, :n], turned[:, n:]
        self._robot_pos[rows] = qpos[:, None, :3] + r_world
        rx, ry, rz = r_world[..., 0], r_world[..., 1], r_world[..., 2]
        wx, wy, wz = omega[..., 0], omega[..., 1], omega[..., 2]
        vel = self._robot_vel  # planar part of v + w x r
        vel[rows, :, 0] = qvel[:, None, 0] + (wy * rz - wz * ry)
        vel[rows, :, 1] = qvel[:, None, 1] + (wz * rx - wx * rz)
        if self.energy:
            self._internal[rows] = internal_force(self._attach[rows], r_world[..., :2])
        return TeamState(
            robot_pos=self._robot_pos.copy(),
            robot_vel=self._robot_vel.copy(),
            box_pos=self._qpos[:, :3].copy(),
            box_quat=self._qpos[:, 3:7].copy(),
            failed=self._failed.copy(),
            energy_j=self._energy.copy(),
            internal_n=self._internal.copy(),
        )
