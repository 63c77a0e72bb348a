"""Episode metrics: how a team moved before its episode ended, on analytic histories."""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.episode import EpisodeResult
from testbed.metrics import (
    END_WINDOW_S,
    TRAPPED_PROGRESS_M,
    end_label,
    end_motion,
    episode_metrics,
    timeout_kind,
)

from conftest import SCENARIO_DIR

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
    assert e["window_s"] == pytest.approx(END_WINDOW_S)
    assert e["progress_m"] == pytest.approx(30.0, abs=1e-9)
    assert e["centre_travel_m"] == pytest.approx(30.0, abs=1e-9)
    assert e["box_turn_deg"] == pytest.approx(0.0, abs=1e-9)
    assert timeout_kind("timeout", e) == "slow"


def test_a_team_spinning_in_place_is_trapped() -> None:
    """Centre fixed, box turning at 20 deg/s (past +-180 deg): 600 deg in the last 30 s."""
    t = np.arange(601) * 0.1
    yaw = np.radians(20.0) * t
    res = _history(np.tile([40.0, 3.0], (t.size, 1)), yaw, 0.1, "timeout")
    e = end_motion(res, TARGETS)
    assert e["progress_m"] == pytest.approx(0.0, abs=1e-9)
    assert e["centre_travel_m"] == pytest.approx(0.0, abs=1e-9)
    assert e["box_turn_deg"] == pytest.approx(600.0, rel=1e-9)
    assert timeout_kind("timeout", e) == "trapped"
    assert end_label({"reason": "timeout", "timeout_kind": "trapped"}) == "timeout, trapped"


def test_backing_away_is_negative_progress_and_the_threshold_is_strict() -> None:
    t = np.arange(301) * 0.1  # 30 s: the whole episode is the window
    away = _history(np.stack([-t, 0 * t], axis=1), 0 * t, 0.1, "timeout")
    assert end_motion(away, TARGETS)["progress_m"] == pytest.approx(-30.0, abs=1e-9)
    just = _history(np.stack([t * TRAPPED_PROGRESS_M / 30.0, 0 * t], axis=1), 0 * t, 0.1,
                    "timeout")
    e = end_motion(just, TARGETS)
    assert e["progress_m"] == pytest.approx(TRAPPED_PROGRESS_M, abs=1e-9)
    assert timeout_kind("timeout", {**e, "progress_m": TRAPPED_PROGRESS_M}) == "slow"
    below = math.nextafter(TRAPPED_PROGRESS_M, 0.0)
    assert timeout_kind("timeout", {**e, "progress_m": below}) == "trapped"


def test_short_episodes_use_all_of_it_and_other_ends_have_no_kind() -> None:
    t = np.arange(51) * 0.1  # 5 s
    res = _history(np.stack([t, 0 * t], axis=1), 0 * t, 0.1, "collision")
    e = end_motion(res, TARGETS)
    assert e["window_s"] == pytest.approx(5.0) and e["progress_m"] == pytest.approx(5.0)
    assert timeout_kind("collision", e) is None
    one = _history(np.zeros((1, 2)), np.zeros(1), 0.1, "collision")
    assert end_motion(one, TARGETS)["window_s"] == 0.0


def test_the_shipped_controller_is_trapped_on_test_2() -> None:
    """The known test-2 failure (tests/test_regression.py) is a trap, not a slow drive."""
    from testbed.controllers import load_controller
    from testbed.episode import run_episode
    from testbed.scenario import load_scenario
    from testbed.world import build_world

    world = build_world(load_scenario(SCENARIO_DIR / "test-2.toml"))
    m = episode_metrics(run_episode(world, load_controller(None)[0], "mujoco"), world)
    assert m["reason"] == "timeout" and m["timeout_kind"] == "trapped"
    assert m["end_motion"]["centre_travel_m"] > m["end_motion"]["progress_m"]
