"""MuJoCo backend: one MjData per episode, stepped in lockstep, state read off the bodies."""

from __future__ import annotations

import time
from collections.abc import Sequence

import mujoco
import numpy as np

from testbed.physics.base import TeamState, team_size
from testbed.rotations import quat_to_matrix
from testbed.world import World

STEP_TIMER = {"seconds": 0.0, "calls": 0}  # wall time spent inside mj_step, for benchmarks


class MujocoBackend:
    """B MuJoCo simulations of the transport world, one control period per `step`.

    Robot positions and velocities, the box pose and its attitude all come from the simulated
    free body: robot contact points are the box's pose applied to the robots' fixed body-frame
    offsets (they are welded to the box), and their velocities are ``v + w x r``.

    Energy is the positive work of the velocity actuators, sum over actuators of
    ``max(0, force * velocity)``: integrated every physics step with ``exact_energy``, or
    sampled once per control step otherwise (cheaper; used in training).
    """

    name = "mujoco"

    def __init__(self, worlds: Sequence[World], exact_energy: bool = False) -> None:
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
        self.models = [w.model for w in worlds]
        self.datas = [mujoco.MjData(m) for m in self.models]
        self._qpos_adr = [w.ids.box_qpos for w in worlds]
        self._qvel_adr = [w.ids.box_qvel for w in worlds]
        for w in worlds:
            expected = np.arange(2 * self.n_robots).reshape(self.n_robots, 2)
            if not np.array_equal(w.ids.actuators, expected):
                raise RuntimeError("actuators are not ordered robot by robot, x then y")
        offsets = np.zeros((self.n_episodes, self.n_robots, 3))
        for b, w in enumerate(worlds):
            offsets[b, :, :2] = w.layout.offsets
            offsets[b, :, 2] = -w.leg_m
        self._offsets = offsets
        self._qpos = np.zeros((self.n_episodes, 7))
        self._qvel = np.zeros((self.n_episodes, 6))
        self._failed = np.zeros(self.n_episodes, dtype=bool)
        self._energy = np.zeros(self.n_episodes)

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
        self._energy[:] = 0.0
        self._read(np.ones(self.n_episodes, dtype=bool))
        return self._state()

    def step(self, commands: np.ndarray, active: np.ndarray) -> TeamState:
        """Advance the active episodes by one control period under (B, N, 2) commands."""
        n_act = 2 * self.n_robots
        dt = self.control_dt
        sub_dt = dt / self.substeps
        for b in np.flatnonzero(active):
            m, d = self.models[b], self.datas[b]
            d.ctrl[:n_act] = commands[b].ravel()
            if self.exact_energy:
                work = 0.0
                for _ in range(self.substeps):
                    mujoco.mj_step(m, d)
                    p = d.actuator_force * d.actuator_velocity
                    work += float(p[p > 0].sum()) * sub_dt
                self._energy[b] += work
            else:
                t0 = time.perf_counter()
                mujoco.mj_step(m, d, self.substeps)
                STEP_TIMER["seconds"] += time.perf_counter() - t0
                STEP_TIMER["calls"] += 1
                p = d.actuator_force * d.actuator_velocity
                self._energy[b] += float(p[p > 0].sum()) * dt
            if d.warning.number.any():
                self._failed[b] = True
        self._read(active)
        return self._state()

    def _read(self, active: np.ndarray) -> None:
        for b in np.flatnonzero(active):
            d = self.datas[b]
            qa, va = self._qpos_adr[b], self._qvel_adr[b]
            self._qpos[b] = d.qpos[qa:qa + 7]
            self._qvel[b] = d.qvel[va:va + 6]
        bad = ~(np.isfinite(self._qpos).all(axis=1) & np.isfinite(self._qvel).all(axis=1))
        self._failed |= bad

    def _state(self) -> TeamState:
        pos = self._qpos[:, :3]
        quat = self._qpos[:, 3:7]
        rot = quat_to_matrix(quat)  # (B, 3, 3)
        r_world = np.einsum("bij,bnj->bni", rot, self._offsets)
        omega = np.einsum("bij,bj->bi", rot, self._qvel[:, 3:6])  # body -> world frame
        vel = self._qvel[:, None, :3] + np.cross(omega[:, None, :], r_world)
        return TeamState(
            robot_pos=pos[:, None, :] + r_world,
            robot_vel=vel[..., :2].copy(),
            box_pos=pos.copy(),
            box_quat=quat.copy(),
            failed=self._failed.copy(),
            energy_j=self._energy.copy(),
        )
