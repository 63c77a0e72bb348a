"""Shared avoidance: the robots' FIS2 pushes broadcast, each robot driving their rigid part."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import null_space

from control.test_rigid import SQUARE, _gfs, _obs, _rigid_fit, _turning_paths
from testbed.control.knowledge import Link
from testbed.control.rigid import RigidGFS
from testbed.control.sensing import Observation
from testbed.control.sharing import PushBroadcast
from testbed.planning.guide import Guidance
from testbed.sim.internal import grasp_matrix, internal_force, rigid_part


def test_the_rigid_part_is_the_projection_on_the_grasp_matrix_row_space() -> None:
    """Against scipy's orthonormal basis of the grasp matrix's null space (an independent
    reference): the rigid part is f less its projection there, for metre-wide and
    centimetre-wide teams."""
    rng = np.random.default_rng(5)
    for spread in (3.0, 0.05):
        pts = rng.normal(size=(5, 2)) * spread
        f = rng.normal(size=(5, 2))
        ns = null_space(grasp_matrix(pts))
        want = f - (ns @ ns.T @ f.ravel()).reshape(5, 2)
        np.testing.assert_allclose(rigid_part(f, pts), want, atol=1e-9)


def test_a_rigid_motion_is_its_own_rigid_part_and_a_squeeze_has_none() -> None:
    v, w = np.array([0.3, -0.2]), 0.4
    rigid = v + w * np.stack([-SQUARE[:, 1], SQUARE[:, 0]], axis=-1)
    np.testing.assert_allclose(rigid_part(rigid, SQUARE), rigid, atol=1e-12)
    squeeze = -SQUARE * 0.5  # every robot pushes towards the centre
    np.testing.assert_allclose(rigid_part(squeeze, SQUARE), 0.0, atol=1e-12)
    one = np.zeros((4, 2))
    one[0] = [0.0, -1.0]  # one robot pushes alone: the team moves a quarter of it, and turns
    part = rigid_part(one, SQUARE)
    np.testing.assert_allclose(part.mean(axis=0), [0.0, -0.25], atol=1e-12)
    assert internal_force(part, SQUARE) < 1e-12 < internal_force(one, SQUARE)


def test_a_push_arrives_after_the_delay_and_a_lost_one_later_at_every_robot() -> None:
    pushes = np.arange(8.0).reshape(1, 4, 2)
    cast = PushBroadcast([Link(delay_steps=2)], ["a"], 4)
    e = np.zeros(1, dtype=int)
    assert not cast.step(e, np.array([0]), pushes).any()
    assert not cast.step(e, np.array([1]), 2 * pushes).any()
    np.testing.assert_array_equal(cast.step(e, np.array([2]), 3 * pushes), pushes)
    np.testing.assert_array_equal(cast.step(e, np.array([3]), 3 * pushes), 2 * pushes)
    assert cast.record(0)["messages"] == 8 and cast.record(0)["resends"] == 0
    lossy = [PushBroadcast([Link(loss=0.5, seed=1)], ["a"], 4) for _ in range(2)]
    steps = 200
    got = [np.array([c.step(e, np.array([k]), (k + 1) * pushes)[0] for k in range(steps)])
           for c in lossy]
    np.testing.assert_array_equal(got[0], got[1])  # seeded
    # a push sent at step j is (j + 1) x the robot's own: which step's each robot holds
    held = np.where(pushes[0, :, 1] > 0, got[0][..., 1] / pushes[0, :, 1], 0.0) - 1
    held[got[0][..., 1] == 0] = -1  # none delivered yet
    k = np.arange(steps)[:, None]
    assert (held <= k - 1).all()  # never before the delay
    assert (np.diff(held, axis=0) >= 0).all()  # never an older push after a newer one
    assert (held < k - 1).any()  # some came late
    rec = lossy[0].record(0)
    # each sending is lost with chance 0.5: about one resend a message
    assert rec["carries"] == "FIS2 pushes" and rec["loss"] == 0.5
    assert rec["messages"] <= 4 * steps and 0.7 < rec["resends"] / (4 * steps) < 1.4


def _two_steps(ctrl: RigidGFS, obs: Observation, other: Observation) -> tuple:
    first = ctrl(obs)
    second = ctrl(Observation(**{**other.__dict__, "time_s": np.full(1, 0.1)}))
    return first, second


def test_with_shared_pushes_the_commands_stay_one_rigid_motion_near_an_obstacle() -> None:
    _, paths = _turning_paths()
    obs = _obs(np.array([4.0, 0.0, 0.0]))
    near = Observation(**{**obs.__dict__, "obstacle_distance": np.array([[0.9, 50, 50, 50]]),
                          "obstacle_angle": np.full((1, 4), np.pi / 2)})
    cast = PushBroadcast([Link()], ["a"], 4)
    ctrl = RigidGFS(_gfs(), [paths], [SQUARE], broadcast=cast)
    for cmd in _two_steps(ctrl, near, near):
        assert _rigid_fit(near.position[0], cmd[0])[2] < 1e-9
    own = RigidGFS(_gfs(), [paths], [SQUARE])(near)[0]  # each robot its own push: a squeeze
    assert internal_force(own, near.position[0]) > 0.05


def test_another_robots_sensing_reaches_a_robots_command_only_by_its_message() -> None:
    """Robot 1 senses an obstacle at step 0: robot 0's command at step 0 is as without it,
    at step 1 (the message delivered) it is not."""
    _, paths = _turning_paths()
    obs = _obs(np.array([4.0, 0.0, 0.0]))
    near = Observation(**{**obs.__dict__, "obstacle_distance": np.array([[50, 0.9, 50, 50]]),
                          "obstacle_angle": np.full((1, 4), np.pi / 2)})

    def run(first: Observation) -> tuple:
        return _two_steps(RigidGFS(_gfs(), [paths], [SQUARE],
                                   broadcast=PushBroadcast([Link()], ["a"], 4)), first, obs)

    (a0, a1), (b0, b1) = run(obs), run(near)
    np.testing.assert_array_equal(a0[0, 0], b0[0, 0])
    assert not np.allclose(a1[0, 0], b1[0, 0])


def test_guidance_refuses_shared_avoidance_without_rigid_steering() -> None:
    with pytest.raises(ValueError, match="'share_avoidance' needs 'rigid'"):
        Guidance(share_avoidance=True)
    assert Guidance(rigid=True, share_avoidance=True).share_avoidance
