"""Traversability: the plane-fit slope against analytic planes and a per-cell reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.terrain.elevation import ElevationMap
from testbed.terrain.traversability import analyze, slope_map


def reference_slope(z: np.ndarray, dx: float, dy: float, half: int) -> np.ndarray:
    """Plain per-cell plane fit: scatter matrix Q of the valid patch points, then eigh."""
    ny, nx = z.shape
    out = np.full(z.shape, np.nan)
    for r in range(ny):
        for c in range(nx):
            if not np.isfinite(z[r, c]):
                continue
            pts = [((cc - c) * dx, (rr - r) * dy, z[rr, cc])
                   for rr in range(max(0, r - half), min(ny, r + half + 1))
                   for cc in range(max(0, c - half), min(nx, c + half + 1))
                   if np.isfinite(z[rr, cc])]
            p = np.array(pts)
            p -= p.mean(axis=0)
            if len(pts) < 3 or np.linalg.matrix_rank(p[:, :2]) < 2:
                continue
            _, vecs = np.linalg.eigh(p.T @ p)
            out[r, c] = math.degrees(math.acos(min(1.0, abs(vecs[2, 0]))))
    return out


@pytest.mark.parametrize("slope_deg, azimuth_deg", [(0.0, 0.0), (1.0, 30.0), (2.9, 200.0),
                                                     (3.1, 90.0), (25.0, 315.0), (60.0, 10.0)])
def test_analytic_plane(slope_deg: float, azimuth_deg: float) -> None:
    ny, nx, d = 30, 40, 0.5
    y, x = np.meshgrid(np.arange(ny) * d, np.arange(nx) * d, indexing="ij")
    az = math.radians(azimuth_deg)
    z = math.tan(math.radians(slope_deg)) * (x * math.cos(az) + y * math.sin(az)) + 100.0
    s = slope_map(ElevationMap(z, d, d), 2)
    np.testing.assert_allclose(s, slope_deg, atol=1e-9)  # borders included
    t = analyze(ElevationMap(z, d, d), 2, 3.0)
    assert t.traversable.all() == (slope_deg < 3.0)


def test_analytic_plane_non_square_cells() -> None:
    y, x = np.meshgrid(np.arange(20) * 3.0, np.arange(25) * 1.0, indexing="ij")
    z = 0.05 * x - 0.02 * y
    expected = math.degrees(math.atan(math.hypot(0.05, 0.02)))
    np.testing.assert_allclose(slope_map(ElevationMap(z, 1.0, 3.0), 2), expected, atol=1e-9)


@pytest.mark.parametrize("dx, dy, half", [(0.5, 0.5, 2), (0.5, 0.5, 1), (1.0, 0.7, 2),
                                          (2.0, 2.0, 3)])
def test_matches_reference_on_random_map(dx: float, dy: float, half: int) -> None:
    rng = np.random.default_rng(42)
    z = rng.normal(size=(19, 23)) * 0.05 + rng.normal() * np.linspace(0, 1, 23)[None, :]
    z += 1234.5  # a large offset, as in real DEMs
    z[4, 6] = np.nan
    z[10:12, 15:18] = np.nan
    ours = slope_map(ElevationMap(z, dx, dy), half)
    ref = reference_slope(z, dx, dy, half)
    np.testing.assert_array_equal(np.isfinite(ours), np.isfinite(ref))
    assert np.nanmax(np.abs(ours - ref)) <= 1e-9


def test_nodata_is_not_traversable() -> None:
    z = np.zeros((12, 12))
    z[5, 5] = np.nan
    t = analyze(ElevationMap(z, 1.0, 1.0), 2, 3.0)
    assert not t.traversable[5, 5]
    assert t.traversable.sum() == 143


def test_degenerate_patch_is_nan() -> None:
    z = np.full((9, 9), np.nan)
    z[4, :] = 0.0  # one row: the points are collinear
    s = slope_map(ElevationMap(z, 1.0, 1.0), 2)
    assert np.isnan(s).all()
