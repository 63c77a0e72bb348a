"""Episode metrics: how a team moved before its episode ended, on analytic histories."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from testbed.episodes.metrics import (
    END_WINDOW_S,
    TRAPPED_PROGRESS_M,
    end_motion,
    episode_metrics,
    timeout_kind,
)
from testbed.episodes.result import EpisodeResult

from _support import SCENARIO_DIR

SQUARE = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])  # 2 m team, centred


def _history(centre: np.ndarray, yaw: np.ndarray, dt: float, reason: str) -> EpisodeResult:
    """An episode whose team's centre follows (T, 2) ``centre`` with box yaw (T,) [rad]."""
    t = np.arange(centre.shape[0]) * dt
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (T, 2, 2)
    pos = np.zeros((t.size, 4, 3))
    pos[..., :2] = centre[:, None, :] + np.einsum("tij,nj->tni", rot, SQUARE)
    quat = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=-1)
    box = np.concatenate([centre, np.zeros((t.size, 1))], axis=1)
    return EpisodeResult("synthetic", "kinematic", reason, float(t[-1]), t, pos,
                         np.zeros((t.size, 4, 2)), box, quat, np.full((t.size, 4), 5.0),
                         np.zeros((t.size, 4)), np.zeros(t.size))


TARGETS = SQUARE + [100.0, 0.0]  # the targets' centre is (100, 0)


def test_a_team_driving_at_its_target_is_slow_not_trapped() -> None:
    """Straight at the target at 1 m/s for 60 s: the last 30 s bring it exactly 30 m closer."""
    t = np.arange(601) * 0.1
    res = _history(np.stack([t, 0 * t], axis=1), 0 * t, 0.1, "timeout")
    e = end_motion(res, TARGETS)
    assert e.window_s == pytest.approx(END_WINDOW_S)
    assert e.progress_m == pytest.approx(30.0, abs=1e-9)
    assert e.centre_travel_m == pytest.approx(30.0, abs=1e-9)
    assert e.box_turn_deg == pytest.approx(0.0, abs=1e-9)
    assert timeout_kind("timeout", e) == "slow"


def test_a_team_spinning_in_place_is_trapped() -> None:
    """Centre fixed, box turning at 20 deg/s (past +-180 deg): 600 deg in the last 30 s."""
    t = np.arange(601) * 0.1
    yaw = np.radians(20.0) * t
    res = _history(np.tile([40.0, 3.0], (t.size, 1)), yaw, 0.1, "timeout")
    e = end_motion(res, TARGETS)
    assert e.progress_m == pytest.approx(0.0, abs=1e-9)
    assert e.centre_travel_m == pytest.approx(0.0, abs=1e-9)
    assert e.box_turn_deg == pytest.approx(600.0, rel=1e-9)
    assert timeout_kind("timeout", e) == "trapped"
    assert episode_metrics(res, _Team(SQUARE, TARGETS)).end_label == "timeout, trapped"


def test_backing_away_is_negative_progress_and_the_threshold_is_strict() -> None:
    t = np.arange(301) * 0.1  # 30 s: the whole episode is the window
    away = _history(np.stack([-t, 0 * t], axis=1), 0 * t, 0.1, "timeout")
    assert end_motion(away, TARGETS).progress_m == pytest.approx(-30.0, abs=1e-9)
    just = _history(np.stack([t * TRAPPED_PROGRESS_M / 30.0, 0 * t], axis=1), 0 * t, 0.1,
                    "timeout")
    e = end_motion(just, TARGETS)
    assert e.progress_m == pytest.approx(TRAPPED_PROGRESS_M, abs=1e-9)
    assert timeout_kind("timeout", dataclasses.replace(e, progress_m=TRAPPED_PROGRESS_M)) == "slow"
    below = math.nextafter(TRAPPED_PROGRESS_M, 0.0)
    assert timeout_kind("timeout", dataclasses.replace(e, progress_m=below)) == "trapped"


def test_short_episodes_use_all_of_it_and_other_ends_have_no_kind() -> None:
    t = np.arange(51) * 0.1  # 5 s
    res = _history(np.stack([t, 0 * t], axis=1), 0 * t, 0.1, "collision")
    e = end_motion(res, TARGETS)
    assert e.window_s == pytest.approx(5.0) and e.progress_m == pytest.approx(5.0)
    assert timeout_kind("collision", e) is None
    one = _history(np.zeros((1, 2)), np.zeros(1), 0.1, "collision")
    assert end_motion(one, TARGETS).window_s == 0.0


def test_the_apf_is_trapped_on_train_2() -> None:
    """A real trap: the APF baseline wedges on train-2 and moves where it is, so its timeout
    is a trap, not a slow drive (its centre moves more than it gains)."""
    from testbed.control.apf import APFController
    from testbed.episodes.runner import run_episode
    from testbed.scenario.load import load_scenario
    from testbed.sim.world import build_world

    world = build_world(load_scenario(SCENARIO_DIR / "train-2.toml"))
    m = episode_metrics(run_episode(world, APFController(), "mujoco"), world)
    assert m.reason == "timeout" and m.timeout_kind == "trapped"
    assert m.end_motion.centre_travel_m > m.end_motion.progress_m


# --- analytic cases: a tilt of known roll and pitch, paths of known length --------------------


def _qmul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product of (w, x, y, z) quaternions, written out (no library)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array([pw * qw - px * qx - py * qy - pz * qz,
                     pw * qx + px * qw + py * qz - pz * qy,
                     pw * qy - px * qz + py * qw + pz * qx,
                     pw * qz + px * qy - py * qx + pz * qw])


def _tilted(yaw: float, axis_deg: float, tilt: float) -> tuple[np.ndarray, np.ndarray]:
    """A box turned by ``yaw`` about z, then tilted by ``tilt`` about the horizontal body axis
    at ``axis_deg`` from its x axis; returns its quaternion and the exact (roll, pitch, yaw).

    The rotation is R = Rz(yaw) M with M = cos t I + sin t [u]x + (1 - cos t) u u^T about
    u = (cos a, sin a, 0). Rz leaves the bottom row alone, so M's gives the 3-2-1 angles:
    sin(pitch) = -M20 = u_y sin t, tan(roll) = M21 / M22 = u_x sin t / cos t; and
    yaw = yaw + atan2(M10, M00) with M00 = cos t + (1 - cos t) u_x^2, M10 = (1 - cos t) u_x u_y.
    """
    a = math.radians(axis_deg)
    ux, uy = math.cos(a), math.sin(a)
    q_tilt = np.array([math.cos(tilt / 2), ux * math.sin(tilt / 2), uy * math.sin(tilt / 2), 0])
    q_yaw = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    c, s = math.cos(tilt), math.sin(tilt)
    roll = math.atan2(ux * s, c)
    pitch = math.asin(uy * s)
    extra = math.atan2((1 - c) * ux * uy, c + (1 - c) * ux * ux)
    return _qmul(q_yaw, q_tilt), np.array([roll, pitch, yaw + extra])


@pytest.mark.parametrize(("yaw_deg", "axis_deg", "tilt_deg"),
                         [(0.0, 0.0, 3.0), (0.0, 90.0, 3.0), (37.0, 45.0, 4.0),
                          (-120.0, 30.0, 2.5), (75.0, -60.0, 10.0)])
def test_roll_pitch_yaw_of_a_known_tilt(yaw_deg: float, axis_deg: float, tilt_deg: float
                                        ) -> None:
    """ZYX (3-2-1) angles of a tilt about a horizontal axis, at non-zero yaw: roll about the
    body's x axis, pitch about its y axis, exact to rounding (an XYZ order, a swap or a
    factor would be off by far more)."""
    from testbed.sim.rotations import quat_to_rpy

    quat, rpy = _tilted(math.radians(yaw_deg), axis_deg, math.radians(tilt_deg))
    got = quat_to_rpy(quat)
    assert abs(got[0] - rpy[0]) < 1e-12 and abs(got[1] - rpy[1]) < 1e-12
    assert abs(math.remainder(got[2] - rpy[2], 2 * math.pi)) < 1e-12


class _Team:
    """The part of a World that `episode_metrics` reads."""

    def __init__(self, initial: np.ndarray, target: np.ndarray, max_tilt_deg: float = 3.0
                 ) -> None:
        team = type("TeamSpec", (), {"initial": initial, "target": target})
        limits = type("LimitsSpec", (), {"max_tilt_deg": max_tilt_deg})
        self.scenario = type("Scenario", (), {"team": team, "limits": limits})


def _episode(robot_pos: np.ndarray, box_quat: np.ndarray, obstacle: np.ndarray,
             energy: np.ndarray | None = None, dt: float = 0.1) -> EpisodeResult:
    t = np.arange(robot_pos.shape[0]) * dt
    n = robot_pos.shape[1]
    return EpisodeResult("analytic", "mujoco", "success", float(t[-1]), t, robot_pos,
                         np.zeros((t.size, n, 2)), robot_pos.mean(axis=1), box_quat, obstacle,
                         np.zeros((t.size, n)),
                         np.zeros(t.size) if energy is None else energy)


def test_metrics_of_a_known_episode() -> None:
    """Three samples of four robots: planar path lengths (the robots also climb), the
    largest roll and pitch of the simulated box (in the middle sample, at yaw 40 deg), the
    smallest obstacle distance of any robot at any sample, the final errors and speed."""
    start = SQUARE + [10.0, 0.0]
    pos = np.zeros((3, 4, 3))
    pos[0, :, :2] = start
    pos[1, :, :2] = start + [3.0, 0.0]  # 3 m east ...
    pos[2, :, :2] = start + [3.0, 4.0]  # ... then 4 m north
    pos[1, :, 2], pos[2, :, 2] = 4.0, 9.0  # and they climb: a 3-D length would differ
    q_mid, rpy_mid = _tilted(math.radians(40.0), 30.0, math.radians(2.5))
    level = np.array([1.0, 0.0, 0.0, 0.0])
    small = _tilted(0.0, -20.0, math.radians(0.5))[0]
    quat = np.stack([level, q_mid, small])
    obstacle = np.array([[5.0, 6.0, 7.0, 8.0], [4.0, 2.5, 9.0, 3.0], [6.0, 6.0, 6.0, 6.0]])
    target = start + [3.0, 4.2]
    energy = np.array([0.0, 40.0, 100.0])
    m = episode_metrics(_episode(pos, quat, obstacle, energy), _Team(start, target))
    assert m.path_length_m == pytest.approx([7.0] * 4, abs=1e-12)  # planar: 3 + 4
    assert m.path_length_total_m == pytest.approx(28.0, abs=1e-12)
    assert m.straight_line_total_m == pytest.approx(4 * math.hypot(3.0, 4.2), abs=1e-12)
    assert m.path_ratio == pytest.approx(28.0 / (4 * math.hypot(3.0, 4.2)), rel=1e-12)
    assert m.max_abs_roll_deg == pytest.approx(abs(math.degrees(rpy_mid[0])), abs=1e-10)
    assert m.max_abs_pitch_deg == pytest.approx(abs(math.degrees(rpy_mid[1])), abs=1e-10)
    assert m.max_abs_roll_deg > 1.5 * m.max_abs_pitch_deg  # they cannot be swapped
    assert m.min_obstacle_distance_m == 2.5  # robot 2 in the middle sample
    assert m.final_error_m == pytest.approx([0.2] * 4, abs=1e-12)
    np.testing.assert_allclose(m.final_position_m, start + [3.0, 4.0], rtol=0, atol=1e-12)
    assert m.final_speed_mps == pytest.approx(40.0, abs=1e-9)  # 4 m in 0.1 s
    assert m.energy_j == 100.0
    assert m.time_s == pytest.approx(0.2)
    assert m.success and m.reached and m.within_tilt_limit and not m.collided


@pytest.mark.parametrize("tilt_deg", [2.5, 3.5])
@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_a_team_that_reached_its_targets_over_the_tilt_limit_did_not_succeed(
        tilt_deg: float, axis: str) -> None:
    """Success is reaching the targets within every limit: a roll or a pitch at or over
    max_tilt_deg in any sample makes the episode reached but not a success."""
    start = SQUARE + [10.0, 0.0]
    pos = np.zeros((3, 4, 3))
    pos[:, :, :2] = start
    half = math.radians(tilt_deg) / 2  # a pure roll (about x) or pitch (about y)
    tilted = [math.cos(half), math.sin(half), 0.0, 0.0] if axis == "roll" else \
        [math.cos(half), 0.0, math.sin(half), 0.0]
    quat = np.array([[1.0, 0, 0, 0], tilted, [1.0, 0, 0, 0]])
    m = episode_metrics(_episode(pos, quat, np.full((3, 4), 5.0)), _Team(start, start))
    assert m.reached
    assert m.within_tilt_limit == (tilt_deg < 3.0) == m.success
    assert ("tilt over the limit" in m.end_label) == (tilt_deg >= 3.0)
    tilt = max(m.max_abs_roll_deg, m.max_abs_pitch_deg)
    exact = episode_metrics(_episode(pos, quat, np.full((3, 4), 5.0)),
                            _Team(start, start, max_tilt_deg=tilt))
    assert not exact.success and not exact.within_tilt_limit  # at the limit is not below it


def test_path_lengths_are_planar_and_per_robot() -> None:
    from testbed.episodes.metrics import path_lengths

    pos = np.zeros((4, 2, 3))
    pos[:, 0, 0] = [0.0, 1.0, 1.0, 4.0]  # robot 1: 1 m, then 3 m along x
    pos[:, 1, 1] = [0.0, -2.0, 0.0, 0.0]  # robot 2: 2 m down and back
    pos[:, :, 2] = np.arange(4)[:, None] * 10.0  # both climb 30 m
    np.testing.assert_allclose(path_lengths(pos), [4.0, 4.0], rtol=0, atol=1e-12)
    assert path_lengths(pos[:1]).tolist() == [0.0, 0.0]  # one sample: no path


def test_episodes_of_two_samples_and_of_one() -> None:
    """Two samples: one step of path, its speed, and the whole episode as the end window.
    One sample: no path, no speed and an end window of zeros (numbers, not None)."""
    start = SQUARE + [10.0, 0.0]
    pos = np.zeros((2, 4, 3))
    pos[0, :, :2], pos[1, :, :2] = start, start + [0.3, 0.4]
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (2, 1))
    m = episode_metrics(_episode(pos, quat, np.full((2, 4), 5.0), dt=0.5),
                        _Team(start, start + [1.0, 0.0]))
    assert m.path_length_m == pytest.approx([0.5] * 4, abs=1e-12)
    assert m.final_speed_mps == pytest.approx(1.0, abs=1e-12)  # 0.5 m in 0.5 s
    assert m.end_motion.window_s == pytest.approx(0.5)
    assert m.end_motion.progress_m == pytest.approx(1.0 - math.hypot(0.7, 0.4), abs=1e-12)
    one = episode_metrics(_episode(pos[:1], quat[:1], np.full((1, 4), 5.0)),
                          _Team(start, start + [1.0, 0.0]))
    assert one.path_length_m == [0.0] * 4 and one.final_speed_mps == 0.0
    assert dataclasses.astuple(one.end_motion) == (0.0, 0.0, 0.0, 0.0)


def test_names_time_ratio_and_keys_of_the_metrics() -> None:
    """The episode's scenario, physics and time (to the microsecond) are passed on; the
    ratio is NaN without a straight line and a plain quotient below 1 m of it; metrics.json
    has exactly the dataclass's fields, end_motion as a dict."""
    start = SQUARE + [10.0, 0.0]
    pos = np.zeros((2, 4, 3))
    pos[0, :, :2] = pos[1, :, :2] = start
    pos[1, :, 0] += 0.25
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (2, 1))
    res = dataclasses.replace(_episode(pos, quat, np.full((2, 4), 5.0)), time_s=1.0 / 3.0)
    m = episode_metrics(res, _Team(start, start + [0.125, 0.0]))
    assert (m.scenario, m.physics, m.time_s) == ("analytic", "mujoco", 0.333333)
    assert m.path_ratio == pytest.approx(2.0, abs=1e-12)  # 1 m of path on 0.5 m of line
    assert math.isnan(episode_metrics(res, _Team(start, start)).path_ratio)
    d = m.to_dict()
    assert set(d) == {f.name for f in dataclasses.fields(m)}
    assert d["end_motion"] == dataclasses.asdict(m.end_motion)


def test_the_end_note_says_how_the_team_moved() -> None:
    t = np.arange(601) * 0.1  # 60 s, spinning at 20 deg/s about (50, 0)
    res = _history(np.tile([50.0, 0.0], (t.size, 1)), np.radians(20.0) * t, 0.1, "timeout")
    m = episode_metrics(res, _Team(SQUARE, TARGETS))
    assert m.end_note() == ("timeout, trapped at 60.0 s: over the last 30 s the robots' centre "
                            "came 0.0 m closer to their targets' centre (it moved 0.0 m) and "
                            "the box turned 600 deg; it ended at (50.0, 0.0) m")
    done = episode_metrics(dataclasses.replace(res, reason="success"), _Team(SQUARE, TARGETS))
    assert done.end_label == "success" and done.end_note().startswith("success at 60.0 s")
