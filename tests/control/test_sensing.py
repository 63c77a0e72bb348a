"""Each robot's inputs (paper Eqs. 6-7) on hand-made states with known answers."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from testbed.control.sensing import HEADING_MIN_SPEED, Observation, Sensor, relative_angle
from testbed.sim.physics.base import TeamState
from testbed.terrain.traversability import TraversabilityMap

CELL_M = 0.5


def _world(obstacle_cells: list[tuple[int, int]], shape: tuple[int, int] = (41, 41)
           ) -> SimpleNamespace:
    """The part of a World a Sensor reads: its traversability map."""
    trav = np.ones(shape, dtype=bool)
    for r, c in obstacle_cells:
        trav[r, c] = False
    return SimpleNamespace(tmap=TraversabilityMap(np.zeros(shape), trav, CELL_M, CELL_M, 3.0, 2))


def _state(pos: np.ndarray, vel: np.ndarray) -> TeamState:
    b, n = pos.shape[:2]
    xyz = np.concatenate([pos, np.zeros((b, n, 1))], axis=-1)
    return TeamState(robot_pos=xyz, robot_vel=vel, box_pos=xyz.mean(axis=1),
                     box_quat=np.tile([1.0, 0, 0, 0], (b, 1)), failed=np.zeros(b, bool),
                     energy_j=np.zeros(b))


@pytest.mark.parametrize(("heading", "vec", "angle"), [
    (0.0, (1.0, 0.0), 0.0),
    (0.0, (0.0, 2.0), math.pi / 2),  # to the left: counter-clockwise, positive
    (0.0, (0.0, -2.0), -math.pi / 2),
    (math.pi / 2, (1.0, 0.0), -math.pi / 2),
    (math.pi / 2, (-1.0, 0.0), math.pi / 2),
    (0.0, (-1.0, 0.0), math.pi),  # straight behind: +pi, the interval is (-pi, pi]
    (math.pi, (1.0, 0.0), math.pi),
    (3.0, (math.cos(-3.0), math.sin(-3.0)), 2 * math.pi - 6.0),  # across the +-pi cut
    (-2.5, (math.cos(2.5), math.sin(2.5)), 5.0 - 2 * math.pi),
    (1.0, (0.0, 0.0), 0.0),  # no vector: no angle
])
def test_relative_angle(heading: float, vec: tuple[float, float], angle: float) -> None:
    got = relative_angle(np.array(heading), np.array(vec))
    assert float(got) == pytest.approx(angle, abs=1e-12)
    assert -math.pi < float(got) <= math.pi


def test_inputs_of_a_known_state() -> None:
    """One robot at (5, 5) driving east at 1 m/s, target at (8, 9), one obstacle cell centred
    at (5, 7): d_t 5 m, alpha_t atan2(4, 3) to the left, d_o 1.75 m straight to the left (to
    the cell's near side, half a 0.5 m cell short of its centre; the map's edge is 5 m away)."""
    sensor = Sensor([_world([(14, 10)])])  # row 14 -> y = 7, column 10 -> x = 5
    pos = np.array([[[5.0, 5.0]]])
    obs = sensor.observe(_state(pos, np.array([[[1.0, 0.0]]])), np.array([[[8.0, 9.0]]]))
    assert obs.heading[0, 0] == 0.0
    assert obs.target_distance[0, 0] == pytest.approx(5.0, abs=1e-12)
    assert obs.target_angle[0, 0] == pytest.approx(math.atan2(4.0, 3.0), abs=1e-12)
    np.testing.assert_array_equal(obs.obstacle[0, 0], [5.0, 6.75])
    assert obs.obstacle_distance[0, 0] == pytest.approx(1.75, abs=1e-12)
    assert obs.cell_distance[0, 0] == pytest.approx(1.75, abs=1e-12)
    assert obs.obstacle_angle[0, 0] == pytest.approx(math.pi / 2, abs=1e-12)
    np.testing.assert_array_equal(obs.position, pos)
    np.testing.assert_array_equal(obs.episode, [0])
    assert obs.time_s.tolist() == [0.0]  # the clock starts at 0
    later = sensor.observe(_state(pos, np.array([[[1.0, 0.0]]])), np.array([[[8.0, 9.0]]]),
                           time_s=2.5)
    assert later.time_s.dtype == float and later.time_s.tolist() == [2.5]


def test_heading_starts_at_the_target_follows_the_velocity_and_is_held_at_rest() -> None:
    sensor = Sensor([_world([(0, 0)])])
    pos = np.array([[[5.0, 5.0], [10.0, 10.0]]])
    targets = np.array([[[5.0, 9.0], [6.0, 10.0]]])  # north of robot 1, west of robot 2
    still = np.zeros((1, 2, 2))
    obs = sensor.observe(_state(pos, still), targets)
    np.testing.assert_allclose(obs.heading[0], [math.pi / 2, math.pi], atol=1e-12)
    np.testing.assert_allclose(obs.target_angle[0], [0.0, 0.0], atol=1e-12)
    # robot 1 drives south-east; robot 2 creeps just under the threshold: it keeps its heading
    creep = 0.99 * HEADING_MIN_SPEED
    vel = np.array([[[1.0, -1.0], [0.0, creep]]])
    obs = sensor.observe(_state(pos, vel), targets)
    np.testing.assert_allclose(obs.heading[0], [-math.pi / 4, math.pi], atol=1e-12)
    # exactly at the threshold still holds the heading (only faster turns it)
    obs = sensor.observe(_state(pos, np.array([[[0.0, 0.0], [0.0, HEADING_MIN_SPEED]]])),
                         targets)
    assert obs.heading[0, 1] == pytest.approx(math.pi, abs=1e-12)
    # robot 2 faster than the threshold: its heading turns to its velocity (north)
    vel = np.array([[[0.0, 0.0], [0.0, 1.01 * HEADING_MIN_SPEED]]])
    obs = sensor.observe(_state(pos, vel), targets)
    np.testing.assert_allclose(obs.heading[0], [-math.pi / 4, math.pi / 2], atol=1e-12)
    assert obs.target_angle[0, 1] == pytest.approx(math.pi / 2, abs=1e-12)  # west is left


def test_observing_some_rows_updates_only_their_headings() -> None:
    worlds = [_world([(12, 10)]), _world([(10, 14)])]  # cells centred at (5, 6) and (7, 5)
    sensor = Sensor(worlds)
    pos = np.array([[[5.0, 5.0]], [[5.0, 5.0]]])
    targets = np.array([[[9.0, 5.0]], [[9.0, 5.0]]])
    sensor.observe(_state(pos, np.zeros((2, 1, 2))), targets)
    vel = np.array([[[0.0, 1.0]], [[0.0, 1.0]]])
    obs = sensor.observe(_state(pos, vel), targets, rows=np.array([1]))
    assert obs.heading.shape == (1, 1) and obs.episode.tolist() == [1]
    assert obs.heading[0, 0] == pytest.approx(math.pi / 2)
    assert sensor.heading[0, 0] == 0.0  # episode 0 was not observed: its heading is kept
    # each row looks up its own map: the cell at (7, 5) for episode 1, (5, 6) for episode 0
    np.testing.assert_array_equal(obs.obstacle[0, 0], [6.75, 5.0])
    full = sensor.observe(_state(pos, vel), targets)
    np.testing.assert_array_equal(full.obstacle[:, 0], [[5.0, 5.75], [6.75, 5.0]])
    np.testing.assert_allclose(full.obstacle_distance[:, 0], [0.75, 1.75], rtol=0, atol=1e-12)


def test_the_map_edge_is_sensed_like_an_obstacle() -> None:
    """No obstacle cell: the robot at (5, 3) driving east senses the map's lower edge (y = 0)
    3 m away, to its right; the collision rule's distance stays infinite."""
    sensor = Sensor([_world([])])
    obs = sensor.observe(_state(np.array([[[5.0, 3.0]]]), np.array([[[1.0, 0.0]]])),
                         np.array([[[9.0, 5.0]]]))
    np.testing.assert_array_equal(obs.obstacle[0, 0], [5.0, 0.0])
    assert obs.obstacle_distance[0, 0] == 3.0 and np.isinf(obs.cell_distance[0, 0])
    assert obs.obstacle_angle[0, 0] == pytest.approx(-math.pi / 2, abs=1e-12)


def test_sensed_distances_against_an_exact_reference() -> None:
    """Random obstacle cells, robots anywhere on the map: d_o is the distance to the nearest
    point of any cell's rectangle or of the map's edge, and the collision rule's distance the
    same without the edge (a plain loop over every cell)."""
    rng = np.random.default_rng(7)
    cells = [tuple(rc) for rc in rng.integers(0, 41, size=(60, 2))]
    sensor = Sensor([_world(cells)])
    pos = rng.uniform(0.0, 20.0, size=(1, 50, 2))
    obs = sensor.observe(_state(pos, np.zeros((1, 50, 2))), np.full((1, 50, 2), 10.0))
    for i, (x, y) in enumerate(pos[0]):
        to_cells = min(math.hypot(max(abs(x - c * CELL_M) - CELL_M / 2, 0.0),
                                  max(abs(y - r * CELL_M) - CELL_M / 2, 0.0)) for r, c in cells)
        to_edge = min(x, 20.0 - x, y, 20.0 - y)
        assert obs.cell_distance[0, i] == pytest.approx(to_cells, abs=1e-12)
        assert obs.obstacle_distance[0, i] == pytest.approx(min(to_cells, to_edge), abs=1e-12)
        gap = obs.obstacle[0, i] - pos[0, i]
        assert math.hypot(*gap) == pytest.approx(obs.obstacle_distance[0, i], abs=1e-12)


def test_subset_keeps_every_field() -> None:
    sensor = Sensor([_world([(0, 0)]), _world([(0, 0)])])
    obs = sensor.observe(_state(np.array([[[5.0, 5.0]], [[6.0, 6.0]]]), np.zeros((2, 1, 2))),
                         np.array([[[9.0, 5.0]], [[9.0, 9.0]]]))
    sub = obs.subset(np.array([1]))
    assert obs.target_error is None and sub.target_error is None  # no fault
    for name, value in obs.__dict__.items():
        if value is not None:
            np.testing.assert_array_equal(getattr(sub, name), value[1:2])
    errors = np.arange(4.0).reshape(2, 1, 2)
    faulty = Observation(**{**obs.__dict__, "target_error": errors}).subset(np.array([1]))
    np.testing.assert_array_equal(faulty.target_error, errors[1:2])
