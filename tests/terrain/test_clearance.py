"""Exact nearest points of the obstacle region and the map's edge, against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from testbed.terrain.clearance import ClearanceField, boundary_cells
from testbed.terrain.traversability import TraversabilityMap

from _support import plain_clearance


def _tmap(trav: np.ndarray, dx: float = 0.5, dy: float = 0.5) -> TraversabilityMap:
    return TraversabilityMap(np.zeros(trav.shape), trav, dx, dy, 3.0, 2)


@pytest.mark.parametrize(("dx", "dy", "share"), [(0.5, 0.5, 0.1), (1.0, 0.4, 0.25),
                                                 (133.0, 463.0, 0.15)])
def test_distances_are_exact(dx: float, dy: float, share: float) -> None:
    """Random maps, random points on them (and some off them): the distance to the nearest
    point of any obstacle cell or of the map's edge, to rounding; the nearest point is at
    that distance and on an obstacle cell or the edge."""
    rng = np.random.default_rng(int(dx * 10))
    trav = rng.random((40, 50)) > share
    tmap = _tmap(trav, dx, dy)
    ny, nx = trav.shape
    pts = rng.uniform([-dx, -dy], [(nx + 0.5) * dx, (ny + 0.5) * dy], size=(400, 2))
    pos, dist, cells = ClearanceField([tmap]).sense(pts[None])
    np.testing.assert_allclose(dist[0], plain_clearance(tmap, pts), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.hypot(*(pos[0] - pts).T), dist[0], rtol=0, atol=1e-9)
    on_map = (pts >= 0).all(axis=1) & (pts <= [(nx - 1) * dx, (ny - 1) * dy]).all(axis=1)
    np.testing.assert_allclose(cells[0, on_map], plain_clearance(tmap, pts[on_map], edge=False),
                               rtol=0, atol=1e-9)
    _, again = ClearanceField([tmap]).query(pts[None])
    np.testing.assert_array_equal(again, dist)


def test_a_cell_wider_than_the_threshold_is_seen_at_its_side_not_its_centre() -> None:
    """The MOLA case: 133 m x 463 m cells. A point 10 m beside an obstacle cell's side is
    10 m from it (its centre is 76.5 m away)."""
    trav = np.ones((5, 5), dtype=bool)
    trav[2, 2] = False
    tmap = _tmap(trav, 133.0, 463.0)
    pos, dist = ClearanceField([tmap]).query(np.array([[[2 * 133.0 + 66.5 + 10.0, 2 * 463.0]]]))
    assert dist[0, 0] == pytest.approx(10.0)
    np.testing.assert_allclose(pos[0, 0], [2 * 133.0 + 66.5, 2 * 463.0])


def test_the_map_edge_is_an_obstacle_and_off_the_map_is_zero() -> None:
    tmap = _tmap(np.ones((21, 21), dtype=bool), 1.0, 1.0)  # no obstacle cell at all
    pos, dist = ClearanceField([tmap]).query(np.array([[[3.0, 10.0], [10.0, 19.0], [-3.0, 5.0]]]))
    np.testing.assert_allclose(dist[0], [3.0, 1.0, 0.0])  # the edge: the outer cell centres
    np.testing.assert_allclose(pos[0], [[0.0, 10.0], [10.0, 20.0], [-3.0, 5.0]])
    _, _, cells = ClearanceField([tmap]).sense(np.array([[[3.0, 10.0]]]))
    assert np.isinf(cells[0, 0])  # no obstacle cell: the cells alone are infinitely far


def test_a_batch_looks_up_each_row_in_its_own_map() -> None:
    a = np.ones((20, 20), dtype=bool)
    a[10, 10] = False
    b = np.ones((20, 20), dtype=bool)
    b[2, 2] = False
    maps = [_tmap(a, 1.0, 1.0), _tmap(b, 1.0, 1.0)]
    field = ClearanceField(maps)
    pts = np.array([[[10.0, 8.0]], [[10.0, 8.0]]])
    _, dist = field.query(pts)
    assert dist[0, 0] == pytest.approx(1.5)  # its own cell at (10, 10)
    assert dist[1, 0] == pytest.approx(min(np.hypot(7.5, 5.5), 8.0))  # (2, 2), or the edge
    _, swapped = field.query(pts, maps=np.array([1, 0]))
    np.testing.assert_allclose(swapped[:, 0], dist[::-1, 0])
    # another map's cell at the same coordinates is not this map's: map 2's only cell is at
    # (5, 8), map 1's (2, 2) cell is nearer to the query than map 2's own is
    c = np.ones((20, 20), dtype=bool)
    c[8, 5] = False
    _, _, cells = ClearanceField([maps[1], _tmap(c, 1.0, 1.0)]).sense(
        np.array([[[3.0, 3.0]], [[3.0, 3.0]]]))
    np.testing.assert_allclose(cells[:, 0], [np.hypot(0.5, 0.5), np.hypot(1.5, 4.5)])


def test_boundary_cells_are_the_ones_touching_free_ground() -> None:
    obstacles = np.zeros((7, 7), dtype=bool)
    obstacles[1:6, 1:6] = True
    cells = {tuple(rc) for rc in boundary_cells(obstacles)}
    assert (3, 3) not in cells and (1, 1) in cells and len(cells) == 16


def test_a_point_deep_inside_an_obstacle_is_at_zero() -> None:
    trav = np.ones((15, 15), dtype=bool)
    trav[2:13, 2:13] = False
    pos, dist = ClearanceField([_tmap(trav, 1.0, 1.0)]).query(np.array([[[7.0, 7.2]]]))
    assert dist[0, 0] == 0.0 and pos[0, 0].tolist() == [7.0, 7.2]


@pytest.mark.parametrize("side", ["west", "south"])
def test_a_point_on_an_obstacle_in_the_first_column_or_row_is_on_it(side: str) -> None:
    """A band of obstacle along the map's west (south) edge: the first column (row) of cells
    is deep inside the band, and a point on it is on an obstacle, at cell distance 0."""
    trav = np.ones((20, 20), dtype=bool)
    if side == "west":
        trav[:, :6] = False
        pt = [0.1, 5.0]
    else:
        trav[:6, :] = False
        pt = [5.0, 0.1]
    _, dist, cells = ClearanceField([_tmap(trav)]).sense(np.array([[pt]]))
    assert cells[0, 0] == 0.0 and dist[0, 0] == 0.0


def test_the_edge_wins_a_tie() -> None:
    """Equally far from the map's west edge and from an obstacle's side: the nearest point
    reported is on the edge (as documented), so the sensed angle is reproducible."""
    trav = np.ones((20, 20), dtype=bool)
    trav[:, 6:] = False  # cells from x = 3.0 on: their rectangles start at x = 2.75
    pos, dist, cells = ClearanceField([_tmap(trav)]).sense(np.array([[[1.375, 5.0]]]))
    assert dist[0, 0] == cells[0, 0] == 1.375
    assert pos[0, 0].tolist() == [0.0, 5.0]


def test_a_batch_of_no_maps_answers_an_empty_query() -> None:
    """An empty batch (every episode of a batch done) is a valid field with nothing in it."""
    pos, dist, cells = ClearanceField([]).sense(np.zeros((0, 4, 2)))
    assert pos.shape == (0, 4, 2) and dist.shape == cells.shape == (0, 4)


def test_a_point_east_of_the_map_is_not_on_the_next_rows_first_cell() -> None:
    """Off the map to the east by a cell, a point's row-major index would wrap onto the next
    row's first cell; it is on no cell, so its cell distance is the far obstacle's."""
    trav = np.ones((10, 10), dtype=bool)
    trav[:, 0] = False  # obstacles along the west edge only
    pt = np.array([[[10 * 0.5, 2.0]]])  # x = 5.0 m: column 10 of a map of columns 0..9
    _, _, cells = ClearanceField([_tmap(trav)]).sense(pt)
    assert cells[0, 0] == pytest.approx(5.0 - 0.25)
