"""The rigid-team path estimate: analytic cases, and what it says about the paper's maps."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from testbed.results.paper import paper_ratio
from testbed.scenario.load import load_scenario
from testbed.scenario.reachability import (
    _symmetry_order,
    geodesic_lengths,
    team_clearance_ratios,
    world_clearance_ratios,
)
from testbed.sim.layout import box_corners
from testbed.sim.world import build_world
from testbed.terrain.nearest import NearestObstacle
from testbed.terrain.traversability import TraversabilityMap

from _support import SCENARIO_DIR

SQUARE = box_corners((2.0, 2.0))


def _nearest(traversable: np.ndarray, cell_m: float = 0.5) -> NearestObstacle:
    return NearestObstacle(TraversabilityMap(np.zeros(traversable.shape), traversable,
                                             cell_m, cell_m, 3.0, 2))


def _wall_with_gap(gap_m: float) -> np.ndarray:
    """A 50 m map with a one-cell wall at x = 25 m across all of it, open between obstacle
    cell centres gap_m apart around y = 25 m."""
    free = np.ones((101, 101), dtype=bool)
    y = np.arange(101) * 0.5
    free[:, 50] = np.abs(y - 25.0) < gap_m / 2 - 1e-9
    return free


def test_a_translation_on_an_open_map_is_the_straight_line() -> None:
    start = SQUARE + [10.0, 10.0]
    got = team_clearance_ratios(_nearest(np.ones((101, 101), dtype=bool)), (50.0, 50.0),
                                SQUARE, start, start + [30.0, 0.0], [0.5, 5.0])
    np.testing.assert_allclose(got, 1.0, rtol=1e-12)


def test_the_team_passes_a_gap_only_with_room_for_the_object() -> None:
    """A 5 m gap between obstacle centres: a 2 m square gets through it with every robot
    1.4 m from the wall (1.5 m is the limit when it stays square to the wall) but not 1.8 m,
    though each robot alone (the per-robot geodesic) gets through at up to 2.5 m."""
    free = _wall_with_gap(5.0)
    start, goal = SQUARE + [10.0, 25.0], SQUARE + [40.0, 25.0]
    got = team_clearance_ratios(_nearest(free), (50.0, 50.0), SQUARE, start, goal,
                                [1.2, 1.4, 1.8, 2.2])
    np.testing.assert_allclose(got[:2], 1.0, rtol=1e-12)  # straight through the middle
    assert np.isinf(got[2:]).all()
    # each robot alone still gets through at 2.2 m
    clear = ndimage.distance_transform_edt(free, sampling=0.5) > 2.2
    assert np.isfinite(geodesic_lengths(clear, 0.5, 0.5, start, goal)).all()


@pytest.mark.parametrize(("points", "order"), [
    (SQUARE, 4), (box_corners((3.0, 2.0)), 2), (SQUARE[:3], 1), (SQUARE[:2], 2)])
def test_symmetry_order(points: np.ndarray, order: int) -> None:
    assert _symmetry_order(points) == order


def test_test_2_detours_more_the_more_clearance_it_keeps() -> None:
    """On test-2 (a disc across the straight line, no narrow gap) the rigid team's estimate
    grows with the clearance kept and stays under the paper's ratio up to 2 m."""
    world = build_world(load_scenario(SCENARIO_DIR / "test-2.toml"))
    ratios = world_clearance_ratios(world, [1.0, 1.3, 1.6, 2.0])
    assert 1.0 < ratios[0] and np.all(np.diff(ratios) > 0)
    assert ratios[-1] < paper_ratio("test-2")
