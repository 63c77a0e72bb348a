"""The surface a robot's foot rests on: MuJoCo's heightfield triangles under a sphere."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from scipy import ndimage

from testbed.terrain.elevation import ElevationMap

# the foot's footprint is sampled on rings at these fractions of its radius, this many points
# a ring (the centre too); on a plane of slope up to 2 the sampled rest height is at most 3 %
# of the radius low
_RINGS = ((0.15, 8), (0.35, 8), (0.6, 12), (0.8, 16), (0.95, 16))
_SKIP_M = 1e-3  # where the footprint cannot lift the foot by more than this [m], it is skipped


def heightfield_height(elevation: ElevationMap, xy: np.ndarray) -> np.ndarray:
    """(...,) the height at points (..., 2) in [m] of the surface MuJoCo builds from the map's
    grid: each cell split into two triangles along its diagonal from (c, r) to (c + 1, r + 1)
    (so a lone high cell is a pyramid, which bilinear interpolation rounds off), clamped to
    the map like `ElevationMap.height_at`; NoData reads NaN."""
    if min(elevation.shape) < 2:  # no cells to split: the bilinear surface is the grid's
        return ElevationMap.height_at(elevation, xy)
    r0, c0, ty, tx = elevation.cell_at(xy)
    z = elevation.elevation
    z00, z11 = z[r0, c0], z[r0 + 1, c0 + 1]
    below = z00 + tx * (z[r0, c0 + 1] - z00) + ty * (z11 - z[r0, c0 + 1])  # tx >= ty
    above = z00 + ty * (z[r0 + 1, c0] - z00) + tx * (z11 - z[r0 + 1, c0])  # tx < ty
    return np.where(tx >= ty, below, above)


@lru_cache(maxsize=8)
def _footprint(radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(K, 2) sample offsets in the foot's footprint and (K,) the sphere's lift over each,
    less the radius (0 at the centre)."""
    pts = [(0.0, 0.0)]
    for frac, n in _RINGS:
        a = (np.arange(n) + 0.5 * (n % 16 != 0)) * (2 * np.pi / n)
        pts += list(zip(frac * radius_m * np.cos(a), frac * radius_m * np.sin(a), strict=True))
    o = np.array(pts)
    lift = np.sqrt(np.maximum(radius_m ** 2 - (o ** 2).sum(axis=1), 0.0)) - radius_m
    return o, lift


def cell_steepness(elevation: ElevationMap, radius_m: float) -> np.ndarray:
    """(ny - 1, nx - 1) for each cell, the steepest gradient (rise over run) of the
    heightfield's triangles that a footprint of ``radius_m`` centred in that cell can reach
    (inf where a height is NoData): the bound `rest_height` skips the footprint by."""
    z = elevation.elevation
    z00, z01, z10, z11 = z[:-1, :-1], z[:-1, 1:], z[1:, :-1], z[1:, 1:]
    dx, dy = elevation.dx, elevation.dy
    below = np.hypot((z01 - z00) / dx, (z11 - z01) / dy)
    above = np.hypot((z11 - z10) / dx, (z10 - z00) / dy)
    steep = np.nan_to_num(np.maximum(below, above), nan=np.inf)  # NoData: always sampled
    reach = (2 * math.ceil(radius_m / dy) + 1, 2 * math.ceil(radius_m / dx) + 1)
    return ndimage.maximum_filter(steep, size=reach, mode="nearest")


def rest_height(elevation: ElevationMap, xy: np.ndarray, radius_m: float,
                steepness: np.ndarray | None = None) -> np.ndarray:
    """(...,) the height at points (..., 2) in [m] of the lowest point of a sphere of
    ``radius_m`` whose centre is above the point and that rests on the heightfield's surface
    (`heightfield_height`): the highest of the surface plus the sphere's lower cap over its
    footprint, sampled (`_RINGS`). On a plane of slope s it is ``radius_m * (sqrt(1 + s**2)
    - 1)`` above the surface; beside a lone high cell, where the foot touches its side, it is
    above the surface under the centre by up to nearly that cell's height. Where the
    triangles the footprint reaches are no steeper than s (``steepness``, from
    `cell_steepness`), the footprint lifts the sphere by at most ``radius_m * (sqrt(1 +
    s**2) - 1)``; where that is under `_SKIP_M`, the surface under the centre is taken.
    0 radius: the surface itself."""
    xy = np.asarray(xy, dtype=float)
    best = heightfield_height(elevation, xy)
    if radius_m <= 0 or min(elevation.shape) < 2:  # a point foot, or a grid without triangles
        return best
    if steepness is None:
        steepness = cell_steepness(elevation, radius_m)
    r, c, _, _ = elevation.cell_at(xy)
    lift_bound = radius_m * (np.sqrt(1.0 + steepness[r, c] ** 2) - 1.0)
    need = np.flatnonzero(lift_bound.reshape(-1) > _SKIP_M)
    if not len(need):
        return best
    pts = xy.reshape(-1, 2)[need]
    offsets, lift = _footprint(float(radius_m))
    top = heightfield_height(elevation, pts)
    for o, up in zip(offsets[1:], lift[1:], strict=True):
        top = np.fmax(top, heightfield_height(elevation, pts + o) + up)
    flat = best.reshape(-1).copy()
    flat[need] = top
    return flat.reshape(best.shape)


@dataclass(frozen=True)
class RestSurface(ElevationMap):
    """A map whose heights (`height_at`) are those a robot's spherical foot of ``radius_m``
    rests at on it as MuJoCo simulates it (`rest_height`), so that the object's static tilt
    taken on them (`testbed.planning.tilt`) is the tilt the simulated object has; its grid
    (``elevation``) is the map's own.

    Attributes:
        radius_m: The foot's radius in [m] (>= 0).
    """

    radius_m: float = 0.0

    @classmethod
    def of(cls, elevation: ElevationMap, radius_m: float) -> RestSurface:
        """The rest surface over a map."""
        return cls(elevation.elevation, elevation.dx, elevation.dy, elevation.source,
                   elevation.georef, float(radius_m))

    @cached_property
    def steepness(self) -> np.ndarray:
        """`cell_steepness` of the grid, computed once."""
        return cell_steepness(self, self.radius_m)

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """The foot's rest height at points (..., 2) in [m] (`rest_height`)."""
        return rest_height(self, xy, self.radius_m, self.steepness)
