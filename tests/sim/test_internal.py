"""Internal force: the least-squares split against a null-space reference, and in MuJoCo the
two analytic cases (a pull apart gives its tension, a rigid motion gives none)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import null_space

from testbed.episodes.runner import run_episode
from testbed.scenario.load import load_scenario
from testbed.sim.internal import grasp_matrix, internal_force, internal_part
from testbed.sim.world import build_world

from _support import FixedCommands

SQUARE = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]])


def test_the_split_is_the_projection_on_the_grasp_matrix_null_space() -> None:
    rng = np.random.default_rng(0)
    for n in (3, 4, 8):
        pts = rng.normal(size=(n, 2)) * 2
        f = rng.normal(size=(n, 2)) * 50
        ns = null_space(grasp_matrix(pts))  # an orthonormal basis: the reference projector
        want = (ns @ ns.T @ f.ravel()).reshape(n, 2)
        assert np.allclose(internal_part(f, pts), want, atol=1e-9)
        part = internal_part(f, pts)
        assert np.allclose(part.sum(axis=0), 0, atol=1e-9)  # no net force
        moment = (pts[:, 0] * part[:, 1] - pts[:, 1] * part[:, 0]).sum()
        assert moment == pytest.approx(0, abs=1e-8)  # no net moment
        shifted = internal_part(f, pts + np.array([3.0, -7.0]))  # any reference point
        assert np.allclose(shifted, part, atol=1e-8)


def test_the_grasp_matrix_gives_the_net_force_and_moment() -> None:
    pts = np.array([[1.0, 2.0], [-3.0, 0.5]])
    f = np.array([[4.0, -1.0], [0.5, 2.0]])
    moment = (pts[:, 0] * f[:, 1] - pts[:, 1] * f[:, 0]).sum()
    np.testing.assert_allclose(grasp_matrix(pts) @ f.ravel(), [4.5, 1.0, moment])


def test_a_pull_along_x_reads_its_tension() -> None:
    pts = np.array([[-1.0, 0.0], [1.0, 0.0]])
    assert internal_force(np.array([[-80.0, 0.0], [80.0, 0.0]]), pts) == pytest.approx(80.0)


def test_a_pull_apart_is_its_tension_and_a_rigid_motion_is_none() -> None:
    e = np.array([1.0, -1.0]) / np.sqrt(2)
    pull = np.zeros((4, 2))
    pull[0], pull[2] = -120.0 * e, 120.0 * e  # robots 0 and 2 pull apart along the diagonal
    assert internal_force(pull, SQUARE) == pytest.approx(120.0)
    push = -pull  # squeeze: the same size
    assert internal_force(push, SQUARE) == pytest.approx(120.0)
    uniform = np.tile([30.0, -10.0], (4, 1))  # a translation's forces
    assert internal_force(uniform, SQUARE) == pytest.approx(0.0, abs=1e-9)
    spin = 40.0 * np.column_stack([-SQUARE[:, 1], SQUARE[:, 0]])  # a rotation's forces
    assert internal_force(spin, SQUARE) == pytest.approx(0.0, abs=1e-9)
    batch = internal_force(np.stack([pull, uniform]), np.stack([SQUARE, SQUARE]))
    assert batch == pytest.approx([120.0, 0.0])


def _episode(flat_doc, commands: np.ndarray, seconds: float = 3.0):  # noqa: ANN001, ANN202
    flat_doc["limits"]["max_time_s"] = seconds
    world = build_world(load_scenario(_write(flat_doc)))
    return world, run_episode(world, FixedCommands(commands), "mujoco", exact_energy=True)


def _write(doc):  # noqa: ANN001, ANN202
    import tempfile
    from pathlib import Path

    from testbed.scenario.dump import to_toml

    path = Path(tempfile.mkdtemp()) / "s.toml"
    path.write_text(to_toml(doc))
    return path


def test_in_mujoco_two_robots_pulling_apart_give_their_actuator_force(flat_doc) -> None:
    """Robots 0 and 2 (opposite corners) commanded apart at 0.5 m/s: the box stays, and each
    velocity actuator pushes with kv x 0.5 m/s = 250 N, all of it internal."""
    out = np.array([-1.0, 1.0]) / np.sqrt(2) * 0.5  # robot 0 is the top-left corner
    cmd = np.zeros((4, 2))
    cmd[0], cmd[2] = out, -out
    world, r = _episode(flat_doc, cmd)
    kv = world.scenario.robot.kv
    assert r.reason == "timeout"
    assert np.ptp(r.box_pos[:, :2], axis=0).max() < 0.01  # no net force: it stays
    assert r.internal_force_n[-10:] == pytest.approx(kv * 0.5, rel=0.01)


def test_in_mujoco_a_team_moving_as_one_body_has_almost_none(flat_doc) -> None:
    world, r = _episode(flat_doc, np.tile([0.6, 0.4], (4, 1)))
    assert np.linalg.norm(r.box_pos[-1, :2] - r.box_pos[0, :2]) > 1.0  # it moved
    f = r.internal_force_n
    assert np.isfinite(f).all() and f.max() < 0.01 * world.scenario.robot.kv * 0.5


def test_the_metrics_give_the_internal_force_and_the_energy_per_metre(flat_doc) -> None:
    from testbed.episodes.metrics import episode_metrics

    out = np.array([-1.0, 1.0]) / np.sqrt(2) * 0.5
    cmd = np.zeros((4, 2))
    cmd[0], cmd[2] = out, -out
    world, pull = _episode(flat_doc, cmd)
    m = episode_metrics(pull, world)
    kv = world.scenario.robot.kv
    assert m.internal_force_max_n == pytest.approx(kv * 0.5, rel=0.01)
    assert m.internal_force_mean_n <= m.internal_force_p95_n <= m.internal_force_max_n
    assert m.energy_per_m_j is None and m.object_travel_m < 0.01  # the box stayed
    world, move = _episode(flat_doc, np.tile([0.6, 0.4], (4, 1)))
    m = episode_metrics(move, world)
    step = np.diff(move.box_pos[:, :2], axis=0)
    assert m.object_travel_m == pytest.approx(np.hypot(*step.T).sum())
    assert m.energy_per_m_j == pytest.approx(m.energy_j / m.object_travel_m)
    assert m.internal_force_p95_n < 2.5
