"""Nearest-obstacle look-ups on a traversability map, for one map or a batch of them."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import ndimage

from testbed.terrain.traversability import TraversabilityMap


class NearestObstacle:
    """O(1) nearest-obstacle queries after one Euclidean distance transform.

    For a query point, the nearest obstacle cells of the (up to) four grid nodes around it are
    looked up in the transform's index map, and the closest of those cell centres is returned
    with its exact distance. The result is the true nearest obstacle cell centre except within
    about one cell diagonal of a tie. Positions off the map are clamped onto it for the look-up;
    the returned distance is always measured from the true position.
    """

    def __init__(self, tmap: TraversabilityMap) -> None:
        obstacles = tmap.obstacles
        self.dx, self.dy = tmap.dx, tmap.dy
        self.shape = obstacles.shape
        self.has_obstacles = bool(obstacles.any())
        if self.has_obstacles:
            _, (rows, cols) = ndimage.distance_transform_edt(
                ~obstacles, sampling=(self.dy, self.dx), return_indices=True)
            self.ox = (cols * self.dx).astype(float).ravel()
            self.oy = (rows * self.dy).astype(float).ravel()
        else:
            self.ox = self.oy = np.zeros(0)

    def query(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest obstacle of points (..., 2) in [m].

        Returns:
            (position (..., 2) in [m], distance (...) in [m]); inf distance and NaN position
            where the map has no obstacle.
        """
        pos, dist = NearestObstacleBatch([self]).query(xy.reshape(1, -1, 2))
        return pos.reshape(xy.shape), dist.reshape(xy.shape[:-1])


class _MapRows(NamedTuple):
    """Per-map constants of the rows of one query, each (B, 1)."""

    nx: np.ndarray  # grid columns
    last_col: np.ndarray  # nx - 1 (integer; also clips the fractional column index)
    last_row: np.ndarray  # ny - 1
    dx: np.ndarray
    dy: np.ndarray
    base: np.ndarray  # offset of the map's cells in the concatenated index arrays
    empty: np.ndarray  # (B,) bool: the map has no obstacle
    any_empty: bool


class NearestObstacleBatch:
    """Nearest-obstacle queries for B maps at once (one per episode), fully vectorized."""

    def __init__(self, maps: list[NearestObstacle]) -> None:
        unique: dict[int, int] = {}
        parts_x, parts_y, base = [], [], 0
        offsets = []
        for m in maps:
            if id(m) not in unique:
                unique[id(m)] = base
                parts_x.append(m.ox)
                parts_y.append(m.oy)
                base += m.ox.size
            offsets.append(unique[id(m)])
        self._ox = np.concatenate(parts_x) if base else np.zeros(1)
        self._oy = np.concatenate(parts_y) if base else np.zeros(1)
        self._base = np.array(offsets)[:, None]
        self._nx = np.array([m.shape[1] for m in maps])[:, None]
        self._ny = np.array([m.shape[0] for m in maps])[:, None]
        self._dx = np.array([m.dx for m in maps])[:, None]
        self._dy = np.array([m.dy for m in maps])[:, None]
        self._none = ~np.array([m.has_obstacles for m in maps])
        self._picked: tuple[bytes | None, _MapRows] | None = None

    def _pick(self, maps: np.ndarray | None) -> _MapRows:
        """Per-map constants of the queried rows (cached: the rows change only when an episode
        ends)."""
        key = None if maps is None else maps.tobytes()
        if self._picked is None or self._picked[0] != key:
            pick = slice(None) if maps is None else maps
            nx, ny, none = self._nx[pick], self._ny[pick], self._none[pick]
            self._picked = (key, _MapRows(nx, nx - 1, ny - 1, self._dx[pick], self._dy[pick],
                                          self._base[pick], none, bool(none.any())))
        return self._picked[1]

    def query(self, xy: np.ndarray, maps: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
        """Nearest obstacles of (B, N, 2) points in [m]: ((B, N, 2) positions, (B, N)).

        Args:
            xy: The points; row b is looked up in map b, or in map ``maps[b]`` if given.
            maps: Optional (B,) map indices (e.g. the episodes still running).
        """
        m = self._pick(maps)
        # clip (np.fmin/np.fmax: the same values without np.clip's Python wrapper, and a NaN
        # position, from a broken simulation, looks up cell 0 instead of an invalid index)
        fx = np.fmin(np.fmax(xy[..., 0] / m.dx, 0.0), m.last_col)
        fy = np.fmin(np.fmax(xy[..., 1] / m.dy, 0.0), m.last_row)
        c0 = fx.astype(np.intp)
        r0 = fy.astype(np.intp)
        c1 = np.minimum(c0 + 1, m.last_col)
        r1 = np.minimum(r0 + 1, m.last_row)
        row0, row1 = m.base + r0 * m.nx, m.base + r1 * m.nx
        flat = np.empty((*c0.shape, 4), dtype=np.intp)
        flat[..., 0], flat[..., 1] = row0 + c0, row0 + c1
        flat[..., 2], flat[..., 3] = row1 + c0, row1 + c1
        if m.any_empty:
            flat[m.empty] = 0
        ex = self._ox[flat] - xy[..., 0:1]
        ey = self._oy[flat] - xy[..., 1:2]
        d2 = ex * ex + ey * ey
        best = d2.argmin(axis=-1)
        nearest = flat.reshape(-1, 4)[np.arange(best.size), best.ravel()].reshape(best.shape)
        bx, by = self._ox[nearest], self._oy[nearest]
        dist = np.sqrt(d2.min(axis=-1))
        pos = np.empty((*bx.shape, 2))
        pos[..., 0], pos[..., 1] = bx, by
        if m.any_empty:
            pos[m.empty] = np.nan
            dist[m.empty] = np.inf
        return pos, dist
