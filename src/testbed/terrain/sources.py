"""A scenario's terrain sections -> its elevation maps (synthetic, .npy or DEM; truth, prior)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from testbed.errors import TerrainError
from testbed.scenario.spec import TerrainSpec
from testbed.terrain.elevation import ElevationMap, check_elevation, grid_shape
from testbed.terrain.files import load_dem, load_npy
from testbed.terrain.rocks import KeepClear, Rocks, add_rocks, draw_rocks
from testbed.terrain.synthesis import fbm_surface, feature_surface


def build_elevation(spec: TerrainSpec) -> ElevationMap:
    """Make the elevation map a scenario's terrain section describes."""
    if spec.source == "fbm":
        assert spec.fbm is not None
        shape = grid_shape(spec.size_m, spec.resolution_m)
        z = fbm_surface(shape, spec.resolution_m, spec.resolution_m, spec.fbm)
        return check_elevation(ElevationMap(z, spec.resolution_m, spec.resolution_m,
                                            source="fbm"), "[terrain]", nodata=False)
    if spec.source == "features":
        shape = grid_shape(spec.size_m, spec.resolution_m)
        res = spec.resolution_m
        base = (fbm_surface(shape, res, res, spec.fbm) if spec.fbm is not None
                else np.zeros(shape))
        z = base + feature_surface(shape, res, res, spec.features)
        return check_elevation(ElevationMap(z, res, res, source="features"), "[terrain]",
                               nodata=False)
    assert spec.path is not None
    if spec.source == "file":
        return check_elevation(load_npy(spec.path, spec.resolution_m), str(spec.path))
    return check_elevation(load_dem(spec.path, spec.window, spec.band), str(spec.path))


def _lerp(z: np.ndarray, f: np.ndarray, axis: int) -> np.ndarray:
    """Linear interpolation of z along one axis at fractional indices f (a NaN neighbour of
    weight 0 is not read)."""
    n = z.shape[axis]
    i0 = np.clip(np.floor(f).astype(int), 0, n - 1)
    i1 = np.minimum(i0 + 1, n - 1)
    t = np.clip(f - i0, 0.0, 1.0)
    shape = [1, 1]
    shape[axis] = -1
    t = t.reshape(shape)
    a, b = np.take(z, i0, axis=axis), np.take(z, i1, axis=axis)
    return np.where(t == 0.0, a, (1.0 - t) * a + t * b)


def prior_on_grid(prior: ElevationMap, truth: ElevationMap) -> ElevationMap:
    """The prior map on the truth's grid, so that both maps' analyses share its cells.

    Both maps have cell [0, 0] at the map frame's origin. A prior of the truth's cell size is
    cut to the truth's cells; any other (a 1 m or 5 m orbital DEM over a 0.5 m truth) is
    resampled bilinearly (order 1) at the truth's cell centres.

    Raises:
        TerrainError: If the prior does not cover the truth's extent.
    """
    (tx, ty), (px, py) = truth.extent, prior.extent
    tol = 1e-6 * max(truth.dx, truth.dy)
    if px < tx - tol or py < ty - tol:
        raise TerrainError(f"[prior]: the prior map covers 0..{px:g} x 0..{py:g} m, less than "
                           f"the terrain's 0..{tx:g} x 0..{ty:g} m")
    ny, nx = truth.shape
    if math.isclose(prior.dx, truth.dx) and math.isclose(prior.dy, truth.dy):
        z = prior.elevation[:ny, :nx]
        source = prior.source
    else:
        z = _lerp(prior.elevation, np.arange(nx) * truth.dx / prior.dx, axis=1)
        z = _lerp(z, np.arange(ny) * truth.dy / prior.dy, axis=0)
        source = f"{prior.source} resampled from {prior.dx:g} x {prior.dy:g} m cells"
    return ElevationMap(np.ascontiguousarray(z, dtype=float), truth.dx, truth.dy,
                        source=source, georef=truth.georef)


def _rocks(n: int) -> str:
    return f"{n} rock" if n == 1 else f"{n} rocks"


@dataclass(frozen=True)
class Maps:
    """A scenario's ground truth and prior map, on the truth's grid.

    Attributes:
        truth: The ground truth's elevation, rocks included.
        prior: The prior map: the [prior] source (or, without one, the truth before its
            rocks) with the rocks resolved from orbit; the very object ``truth`` where
            nothing tells them apart (no [prior], no rocks).
        rocks: Every rock on the truth (None without [terrain.rocks]).
        unmapped_rocks: The rocks on the truth only (under ``detect_m``), or None.
    """

    truth: ElevationMap
    prior: ElevationMap
    rocks: Rocks | None = None
    unmapped_rocks: Rocks | None = None


def build_maps(terrain: TerrainSpec, prior: TerrainSpec | None = None,
               keep_clear: KeepClear | None = None) -> Maps:
    """The ground truth of [terrain] (with its rocks) and the prior map beside it.

    Args:
        terrain: The ground truth's section.
        prior: The prior map's section, or None.
        keep_clear: Points no rock may come near (`KeepClear`), or None.

    Raises:
        TerrainError: For a bad terrain source, or a prior that does not cover the truth.
    """
    base = build_elevation(terrain)
    if prior is None:
        prior_base = base
    else:
        try:
            prior_base = prior_on_grid(build_elevation(prior), base)
        except TerrainError as exc:
            text = str(exc)
            raise TerrainError(text if text.startswith("[prior]") else f"[prior]: {text}"
                               ) from None
    spec = terrain.rocks
    if spec is None:
        return Maps(base, prior_base)
    rocks = draw_rocks(spec, base.extent)
    if keep_clear is not None:
        rocks = rocks.away_from(keep_clear.points, keep_clear.margin_m(base.dx, base.dy))
    seen = rocks.diameter >= spec.detect_m
    truth = base
    if len(rocks):
        truth = replace(base, elevation=add_rocks(base.elevation, base.dx, base.dy, rocks),
                        source=f"{base.source} with {_rocks(len(rocks))}")
    prior_map = prior_base
    if seen.any():
        prior_map = replace(prior_base, source=f"{prior_base.source} with "
                            f"{_rocks(int(seen.sum()))}", elevation=add_rocks(
                                prior_base.elevation, base.dx, base.dy, rocks, seen))
    return Maps(truth, prior_map, rocks, rocks.take(~seen))
