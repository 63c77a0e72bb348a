"""Nearest-obstacle look-ups against brute force, on one map and on a batch of maps."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from testbed.terrain.elevation import ElevationMap
from testbed.terrain.nearest import NearestObstacle, NearestObstacleBatch
from testbed.terrain.traversability import analyze


def test_nearest_obstacle_matches_brute_force() -> None:
    rng = np.random.default_rng(0)
    z = np.zeros((60, 80))
    t = analyze(ElevationMap(z, 0.5, 0.5), 2, 3.0)
    trav = t.traversable.copy()
    trav[rng.random(trav.shape) < 0.02] = False
    t = dataclasses.replace(t, traversable=trav)
    nearest = NearestObstacle(t)
    rows, cols = np.nonzero(~trav)
    cells = np.stack([cols * 0.5, rows * 0.5], axis=1)
    pts = rng.uniform([0, 0], [39.5, 29.5], size=(500, 2))
    pos, dist = nearest.query(pts)
    brute = np.linalg.norm(pts[:, None, :] - cells[None, :, :], axis=2)
    np.testing.assert_allclose(dist, np.linalg.norm(pos - pts, axis=1))
    # exact except within a cell diagonal of a tie; never better than the true minimum
    assert np.all(dist >= brute.min(axis=1) - 1e-12)
    assert np.all(dist - brute.min(axis=1) <= 0.5 * math.sqrt(2))
    assert np.mean(np.isclose(dist, brute.min(axis=1))) > 0.97


def test_nearest_obstacle_empty_map() -> None:
    t = analyze(ElevationMap(np.zeros((10, 10)), 1.0, 1.0), 2, 3.0)
    pos, dist = NearestObstacle(t).query(np.array([[1.0, 2.0]]))
    assert np.isinf(dist).all() and np.isnan(pos).all()


def test_nearest_obstacle_batch_rows_match_their_own_maps() -> None:
    """Rows of a batch over different maps (one empty), queried as subsets in changing order,
    give exactly what each map gives alone."""
    rng = np.random.default_rng(1)
    maps = []
    for share, shape in ((0.03, (40, 50)), (0.0, (30, 30)), (0.05, (50, 40))):
        t = analyze(ElevationMap(np.zeros(shape), 0.5, 0.5), 2, 3.0)
        trav = t.traversable & ~(rng.random(shape) < share)
        maps.append(NearestObstacle(dataclasses.replace(t, traversable=trav)))
    batch = NearestObstacleBatch(maps)
    pts = rng.uniform(-1.0, 26.0, size=(3, 4, 2))  # some off the maps
    for rows in (None, np.array([2, 0]), np.array([1]), np.array([2, 0]), None):
        picked = np.arange(3) if rows is None else rows
        pos, dist = batch.query(pts[picked], rows)
        for k, m in enumerate(picked):
            alone_pos, alone_dist = maps[m].query(pts[m])
            np.testing.assert_array_equal(pos[k], alone_pos)
            np.testing.assert_array_equal(dist[k], alone_dist)
