"""Exact distances to the nearest point of the non-traversable region and of the map's edge.

The obstacle region is the union of the non-traversable cells, each a dx-by-dy rectangle
about its centre. The map is the rectangle of the heightfield, from the first cell centre to
the last (`ElevationMap.contains`: a robot beyond it is off the map), and its outside counts
as an obstacle to a robot sensing it, so that a team steers away from the edge as from a
wall. The nearest point of the obstacle region to a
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

_K = 4  # centres looked at per query before the exactness check
_K_WIDE = 32  # centres looked at where that check fails (near many cells, e.g. a wall)
_SPACING = 1e7  # maps of a batch are this far apart along x in the shared tree [m]


def boundary_cells(obstacles: np.ndarray) -> np.ndarray:
    """(M, 2) (row, column) of the obstacle cells that touch a traversable cell (4-neighbours);
    the nearest point of the obstacle region to any traversable point lies on one of them."""
    inner = ndimage.binary_erosion(obstacles, structure=np.array([[0, 1, 0], [1, 1, 1],
                                                                  [0, 1, 0]]),
                                   border_value=1)
    return np.argwhere(obstacles & ~inner)


class ClearanceField:
    """Nearest points of the obstacle region and the map's edge, for one map or a batch.

    Args:
        maps: The traversability maps (the same object may appear several times; it is
            indexed once).
    """

    def __init__(self, maps: Sequence[TraversabilityMap]) -> None:
        unique: dict[int, int] = {}
        centres, owners = [], []
        extent, halves, flat, grid = [], [], [], []
        grid_of: dict[int, tuple[float, ...]] = {}
        for m in maps:
            ny, nx = m.traversable.shape
            extent.append((0.0, (nx - 1) * m.dx, 0.0, (ny - 1) * m.dy))
            halves.append((m.dx / 2, m.dy / 2))
            if id(m) not in unique:  # a map repeated in the batch is indexed once
                unique[id(m)] = len(unique)
                grid_of[id(m)] = (sum(f.size for f in flat), nx, ny, m.dx, m.dy)
                flat.append(~m.traversable.ravel())
                cells = boundary_cells(~m.traversable)
                xy = np.stack([cells[:, 1] * m.dx, cells[:, 0] * m.dy], axis=1).astype(float)
                centres.append(xy)
                owners.append(np.full(len(xy), unique[id(m)]))
            grid.append(grid_of[id(m)])
        self._slot = np.array([unique[id(m)] for m in maps])  # map b -> its slot in the tree
        self._extent_arr = np.array(extent).reshape(-1, 4)  # (B, 4) x0, x1, y0, y1 of the edge
        self._half_arr = np.array(halves).reshape(-1, 2)  # (B, 2)
        # (B, 5) offset of the map's cells in the concatenated obstacle mask, nx, ny, dx, dy
        self._grid = np.array(grid, dtype=float).reshape(-1, 5)
        self._blocked = np.concatenate(flat) if flat else np.zeros(0, dtype=bool)
        pts = np.concatenate(centres) if centres else np.zeros((0, 2))
        owner = np.concatenate(owners) if owners else np.zeros(0, dtype=int)
        self._cells = pts
        self._owner = owner
        shifted = pts + np.stack([owner * _SPACING, np.zeros_like(pts[:, 0])], axis=1)
        self._tree = cKDTree(shifted) if len(pts) else None

    def query(self, xy: np.ndarray, maps: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
        """Nearest points of the region (obstacle cells and the outside of the map) to (B, N, 2)
        points, and their distances (B, N).

        Row b is looked up in map b, or in map ``maps[b]`` if given. The nearest point is on
        an obstacle cell's rectangle or on the map's edge, whichever is nearer (the edge wins
        a tie); a point off the map or on an obstacle cell is its own nearest point, at
        distance 0.
        """
        pos, dist, _ = self.sense(xy, maps)
        return pos, dist

    def sense(self, xy: np.ndarray, maps: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`query`'s nearest points and distances, and the distances (B, N) to the obstacle
        cells alone (0 on a cell, inf on a map without obstacles), from one look-up."""
        rows = np.arange(xy.shape[0]) if maps is None else np.asarray(maps)
        pos, dist = self._edge(xy, rows)
        cells = np.full(xy.shape[:2], np.inf)
        if self._tree is not None:
            opos, cells = self._obstacles(xy, rows)
            inside = self._on_obstacle(xy, rows)  # deep inside an obstacle: no boundary near
            opos = np.where(inside[..., None], xy, opos)
            cells = np.where(inside, 0.0, cells)
            nearer = cells < dist
            pos = np.where(nearer[..., None], opos, pos)
            dist = np.where(nearer, cells, dist)
        return pos, dist, cells

    def _on_obstacle(self, xy: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(B, N) whether each point lies on a non-traversable cell of its map."""
        base, nx, ny, dx, dy = (self._grid[rows, k][:, None] for k in range(5))
        c = np.rint(xy[..., 0] / dx)
        r = np.rint(xy[..., 1] / dy)
        on = (c >= 0) & (c < nx) & (r >= 0) & (r < ny)
        flat = np.where(on, base + r * nx + c, 0).astype(np.intp)
        return on & self._blocked[flat]

    def _edge(self, xy: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The nearest point of the outside of the map, and its distance."""
        ext = self._extent_arr[rows][:, None, :]  # (B, 1, 4)
        x, y = xy[..., 0], xy[..., 1]
        gaps = np.stack([x - ext[..., 0], ext[..., 1] - x, y - ext[..., 2], ext[..., 3] - y],
                        axis=-1)  # (B, N, 4)
        side = gaps.argmin(axis=-1)  # 0, 1: the x = x0, x1 sides; 2, 3: y = y0, y1
        dist = gaps.min(axis=-1)
        pos = np.array(xy, dtype=float, copy=True)
        np.copyto(pos[..., 0], np.where(side == 0, ext[..., 0], ext[..., 1]), where=side < 2)
        np.copyto(pos[..., 1], np.where(side == 2, ext[..., 2], ext[..., 3]), where=side >= 2)
        off = dist <= 0.0  # off the map (or on its edge): the point itself
        if off.any():
            pos[off] = xy[off]
            dist = np.maximum(dist, 0.0)
        return pos, dist

    def _obstacles(self, xy: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The nearest point of an obstacle cell, and its distance (exact; inf if none)."""
        b, n, _ = xy.shape
        slot = np.repeat(self._slot[rows], n)
        half = np.repeat(self._half_arr[rows], n, axis=0)  # (P, 2)
        flat = xy.reshape(-1, 2)
        shifted = flat.copy()
        shifted[:, 0] += slot * _SPACING
        best_d, best_i, unsure = self._nearest_of(flat, shifted, half, slot, _K)
        if unsure.any():  # a second, wider look for the few points near many cells
            p = np.flatnonzero(unsure)
            d, i, still = self._nearest_of(flat[p], shifted[p], half[p], slot[p], _K_WIDE)
            best_d[p], best_i[p] = d, i
            for q in p[still]:  # the last resort: every cell that could be nearer
                near = self._tree.query_ball_point(
                    shifted[q], best_d[q] + float(np.hypot(*half[q])))
                d, i = self._closest(flat[q:q + 1], np.array([near]), half[q:q + 1],
                                     slot[q:q + 1])
                best_d[q], best_i[q] = d[0], i[0]
        wrong_map = self._owner[best_i] != slot  # no cell on this map: nothing is near
        centre = self._cells[best_i]
        pos = np.clip(flat, centre - half, centre + half)
        if wrong_map.any():
            best_d = np.where(wrong_map, np.inf, best_d)
            pos[wrong_map] = np.nan
        return pos.reshape(b, n, 2), best_d.reshape(b, n)

    def _nearest_of(self, flat: np.ndarray, shifted: np.ndarray, half: np.ndarray,
                    slot: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The nearest of the k cells with the nearest centres: (distance, cell index, and
        whether a cell beyond the k-th centre could still be nearer than that)."""
        k = min(k, len(self._cells))
        centre_d, idx = self._tree.query(shifted, k=k)
        centre_d, idx = centre_d.reshape(len(flat), k), idx.reshape(len(flat), k)
        best_d, best_i = self._closest(flat, idx, half, slot)
        unsure = centre_d[:, -1] <= best_d + np.hypot(half[:, 0], half[:, 1])
        return best_d, best_i, unsure & (k < len(self._cells))

    def _closest(self, flat: np.ndarray, idx: np.ndarray, half: np.ndarray, slot: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """For each point, the nearest of its candidate cells on its own map (a candidate of
        another map, whose cells share the coordinates, is ignored): (distance, cell index)."""
        cells = self._cells[idx]  # (P, k, 2)
        gap = np.abs(flat[:, None, :] - cells)
        gap -= half[:, None, :]
        np.maximum(gap, 0.0, out=gap)
        d = np.hypot(gap[..., 0], gap[..., 1])
        d[self._owner[idx] != slot[:, None]] = np.inf
        j = d.argmin(axis=1)
        return d.min(axis=1), idx[np.arange(len(idx)), j]
