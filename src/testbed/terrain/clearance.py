"""Exact distances to the nearest point of the non-traversable region and of the map's edge.

The obstacle region is the union of the non-traversable cells, each a dx-by-dy rectangle
about its centre; the map is the union of all cells, so the outside of the map counts as an
obstacle too (a team sensing it stays on the map). The nearest point of that region to a
point on the map lies on a *boundary* cell (an obstacle cell with a traversable 4-neighbour)
or on the map's edge, so only those are indexed, in one ``scipy.spatial.cKDTree`` of their
centres for a batch of maps (each map shifted far from the others along x).

A query looks at the ``k`` nearest centres, measures the exact point-to-rectangle distance of
each, and is exact when the k-th centre is farther than the best distance plus a cell's half
diagonal (no other cell can be nearer); the few points where it is not are completed with a
ball query. A point off the map is 0 from the region.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from testbed.terrain.traversability import TraversabilityMap

_K = 8  # centres looked at per query before the exactness check
_SPACING = 1e7  # maps of a batch are this far apart along x in the shared tree [m]


def boundary_cells(obstacles: np.ndarray) -> np.ndarray:
    """(M, 2) (row, column) of the obstacle cells that touch a traversable cell (4-neighbours);
    the nearest point of the obstacle region to any traversable point lies on one of them."""
    inner = ndimage.binary_erosion(obstacles, structure=np.array([[0, 1, 0], [1, 1, 1],
                                                                  [0, 1, 0]]),
                                   border_value=1)
    return np.argwhere(obstacles & ~inner)


def _box_distance(px: np.ndarray, py: np.ndarray, cx: np.ndarray, cy: np.ndarray, hx: float,
                  hy: float) -> np.ndarray:
    """Distance from points to axis-aligned rectangles of half sizes (hx, hy) (0 inside)."""
    ex = np.maximum(np.abs(px - cx) - hx, 0.0)
    ey = np.maximum(np.abs(py - cy) - hy, 0.0)
    return np.hypot(ex, ey)


class ClearanceField:
    """Nearest points of the obstacle region and the map's edge, for one map or a batch.

    Args:
        maps: The traversability maps (the same object may appear several times; it is
            indexed once).
    """

    def __init__(self, maps: Sequence[TraversabilityMap]) -> None:
        unique: dict[int, int] = {}
        centres, owners = [], []
        self._maps = list(maps)
        self._extent, self._half = [], []
        for m in maps:
            ny, nx = m.traversable.shape
            self._extent.append((-m.dx / 2, (nx - 0.5) * m.dx, -m.dy / 2, (ny - 0.5) * m.dy))
            self._half.append((m.dx / 2, m.dy / 2))
            if id(m) in unique:
                continue
            unique[id(m)] = len(unique)
            cells = boundary_cells(~m.traversable)
            xy = np.stack([cells[:, 1] * m.dx, cells[:, 0] * m.dy], axis=1).astype(float)
            centres.append(xy)
            owners.append(np.full(len(xy), unique[id(m)]))
        self._slot = np.array([unique[id(m)] for m in maps])  # map b -> its slot in the tree
        self._extent_arr = np.array(self._extent)  # (B, 4) x0, x1, y0, y1 of the map's edge
        self._half_arr = np.array(self._half)  # (B, 2)
        pts = np.concatenate(centres) if centres else np.zeros((0, 2))
        owner = np.concatenate(owners) if owners else np.zeros(0, dtype=int)
        self._cells = pts
        self._owner = owner
        shifted = pts + np.stack([owner * _SPACING, np.zeros_like(pts[:, 0])], axis=1)
        self._tree = cKDTree(shifted) if len(pts) else None
        self._max_half = float(np.hypot(*self._half_arr.max(axis=0))) if maps else 0.0

    def query(self, xy: np.ndarray, maps: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
        """Nearest points of the region to (B, N, 2) points, and their distances (B, N).

        Row b is looked up in map b, or in map ``maps[b]`` if given. The nearest point is on
        an obstacle cell's rectangle or on the map's edge, whichever is nearer (the edge wins
        a tie); a point off the map is its own nearest point, at distance 0.
        """
        rows = np.arange(xy.shape[0]) if maps is None else np.asarray(maps)
        pos, dist = self._edge(xy, rows)
        if self._tree is not None:
            opos, odist = self._obstacles(xy, rows)
            nearer = odist < dist
            pos = np.where(nearer[..., None], opos, pos)
            dist = np.where(nearer, odist, dist)
            inside = self._on_obstacle(xy, rows)  # deep inside an obstacle: no boundary near
            pos = np.where(inside[..., None], xy, pos)
            dist = np.where(inside, 0.0, dist)
        return pos, dist

    def _on_obstacle(self, xy: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(B, N) whether each point lies on a non-traversable cell of its map."""
        out = np.zeros(xy.shape[:2], dtype=bool)
        for b, m in enumerate(rows):
            tmap = self._maps[m]
            ny, nx = tmap.traversable.shape
            c = np.rint(xy[b, :, 0] / tmap.dx)
            r = np.rint(xy[b, :, 1] / tmap.dy)
            on = (c >= 0) & (c < nx) & (r >= 0) & (r < ny)
            ci = np.where(on, c, 0).astype(np.intp)
            ri = np.where(on, r, 0).astype(np.intp)
            out[b] = on & ~tmap.traversable[ri, ci]
        return out

    def _edge(self, xy: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The nearest point of the outside of the map, and its distance."""
        x0, x1, y0, y1 = (self._extent_arr[rows, k][:, None] for k in range(4))
        x, y = xy[..., 0], xy[..., 1]
        gaps = np.stack([x - x0, x1 - x, y - y0, y1 - y], axis=-1)  # (B, N, 4)
        side = gaps.argmin(axis=-1)
        dist = np.maximum(gaps.min(axis=-1), 0.0)
        pos = np.array(xy, dtype=float, copy=True)
        pos[..., 0] = np.where(side == 0, x0, np.where(side == 1, x1, x))
        pos[..., 1] = np.where(side == 2, y0, np.where(side == 3, y1, y))
        off = dist <= 0.0  # off the map (or on its edge): the point itself
        pos[off] = xy[off]
        return pos, dist

    def _obstacles(self, xy: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The nearest point of an obstacle cell, and its distance (exact; inf if none)."""
        b, n, _ = xy.shape
        slot = np.repeat(self._slot[rows], n)
        half = np.repeat(self._half_arr[rows], n, axis=0)
        flat = xy.reshape(-1, 2)
        shifted = flat + np.stack([slot * _SPACING, np.zeros(len(flat))], axis=1)
        k = min(_K, len(self._cells))
        centre_d, idx = self._tree.query(shifted, k=k)
        centre_d, idx = centre_d.reshape(len(flat), k), idx.reshape(len(flat), k)
        best_d, best_i = self._closest(flat, idx, half)
        # exact unless a cell beyond the k-th centre could be nearer than the best found
        unsure = (centre_d[:, -1] <= best_d + np.hypot(half[:, 0], half[:, 1])) & (
            k < len(self._cells))
        for p in np.flatnonzero(unsure):
            near = self._tree.query_ball_point(shifted[p], best_d[p] + np.hypot(*half[p]))
            d, i = self._closest(flat[p:p + 1], np.array([near]), half[p:p + 1])
            best_d[p], best_i[p] = d[0], i[0]
        wrong_map = self._owner[best_i] != slot  # no cell on this map: nothing is near
        best_d = np.where(wrong_map, np.inf, best_d)
        cx, cy = self._cells[best_i, 0], self._cells[best_i, 1]
        pos = np.stack([np.clip(flat[:, 0], cx - half[:, 0], cx + half[:, 0]),
                        np.clip(flat[:, 1], cy - half[:, 1], cy + half[:, 1])], axis=1)
        pos[wrong_map] = np.nan
        return pos.reshape(b, n, 2), best_d.reshape(b, n)

    def _closest(self, flat: np.ndarray, idx: np.ndarray, half: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """For each point, the nearest of its candidate cells: (distance, cell index)."""
        cx, cy = self._cells[idx, 0], self._cells[idx, 1]
        d = _box_distance(flat[:, :1], flat[:, 1:2], cx, cy, half[:, :1], half[:, 1:2])
        j = d.argmin(axis=1)
        return d[np.arange(len(flat)), j], idx[np.arange(len(flat)), j]
