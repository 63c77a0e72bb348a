"""A scenario's terrain section -> its elevation map (synthetic, .npy or DEM)."""

from __future__ import annotations

import numpy as np

from testbed.scenario.spec import TerrainSpec
from testbed.terrain.elevation import ElevationMap, check_elevation, grid_shape
from testbed.terrain.files import load_dem, load_npy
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
