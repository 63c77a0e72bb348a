"""A fine raster of exact clearances: bounds at any point, exact values where they cannot tell."""

from __future__ import annotations

import math

import numpy as np

from testbed.errors import RunError
from testbed.terrain.clearance import ClearanceField
from testbed.terrain.traversability import TraversabilityMap

MAX_POINTS = 1e8  # the largest raster planned on (a 1.25 km square at 0.125 m)


class ClearanceRaster:
    """A lower bound of the clearance at any point, from exact values on a fine raster: a
    distance field is 1-Lipschitz, so D(c) - r <= D(p) <= D(c) + r for the raster point c
    nearest to p, at most r (half a raster diagonal) away. Where that leaves a point's
    clearance against a threshold undecided, `resolve` asks the exact field instead."""

    def __init__(self, tmap: TraversabilityMap, spacing_m: float) -> None:
        ny, nx = tmap.traversable.shape
        points = (nx * tmap.dx / spacing_m + 2) * (ny * tmap.dy / spacing_m + 2)
        if points > MAX_POINTS:
            raise RunError(
                f"the planner's clearance raster over this {nx * tmap.dx / 1e3:.3g} km x "
                f"{ny * tmap.dy / 1e3:.3g} km map would hold {points:.2g} points (at most "
                f"{MAX_POINTS:.0e}, {spacing_m:g} m apart): plan on a smaller map or window, "
                "or use a controller that does not plan (gfs-reactive, apf)")
        self.h = spacing_m
        self.slack = 2.0 * spacing_m * math.sqrt(0.5)  # the width of the undecided band [m]
        self.x0, self.y0 = -tmap.dx / 2, -tmap.dy / 2
        self.exact = ClearanceField([tmap])
        xs = np.arange(self.x0, (nx - 0.5) * tmap.dx + 1e-9, spacing_m)
        ys = np.arange(self.y0, (ny - 0.5) * tmap.dy + 1e-9, spacing_m)
        grid = np.stack(np.meshgrid(xs, ys), axis=-1)  # (ny', nx', 2)
        _, d = self.exact.query(grid.reshape(1, -1, 2))
        # the bound, with an off-raster border of -inf around it
        safe = np.full((len(ys) + 2, len(xs) + 2), -np.inf)
        safe[1:-1, 1:-1] = d.reshape(grid.shape[:2]) - spacing_m * math.sqrt(0.5)
        self.safe = safe

    def lower(self, p: np.ndarray) -> np.ndarray:
        """(...,) lower bounds of the clearance at (..., 2) points (-inf off the map)."""
        ny, nx = self.safe.shape
        c = np.clip(np.rint((p[..., 0] - self.x0) / self.h).astype(np.intp) + 1, 0, nx - 1)
        r = np.clip(np.rint((p[..., 1] - self.y0) / self.h).astype(np.intp) + 1, 0, ny - 1)
        return self.safe[r, c]

    def resolve(self, low: np.ndarray, points, clearance: float) -> np.ndarray:  # noqa: ANN001
        """(M,) the nearest robot's clearance at M poses, from (N, M) robots' raster bounds
        ``low``: a bound where it decides the pose against ``clearance``, else exact.

        A pose is undecided where no robot's upper bound (``low`` plus the band) is at or
        below the clearance but some robot's lower bound is; its robots whose bound is at or
        below the clearance are measured exactly at their true positions, given by
        ``points(poses, robots)`` -> (K, 2) for K index pairs. The result is a lower bound of
        the true clearance everywhere, exact at those robots, and above the clearance
        exactly where the pose keeps it (on exact values where the raster cannot tell).
        """
        out = low.min(axis=0)
        undecided = (out <= clearance) & (low > clearance - self.slack).all(axis=0)
        if not undecided.any():
            return out
        poses = np.flatnonzero(undecided)
        sub = low[:, poses]
        robot, col = np.nonzero(sub <= clearance)
        _, d = self.exact.query(points(poses[col], robot).reshape(1, -1, 2))
        sub = sub.copy()
        sub[robot, col] = d[0]
        out[poses] = sub.min(axis=0)
        return out
