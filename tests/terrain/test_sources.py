"""Terrain sources: fBm, feature maps, .npy files and GeoTIFF DEMs (projected and geographic)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from testbed.errors import TerrainError
from testbed.scenario.spec import FbmSpec, Feature
from testbed.terrain.elevation import ElevationMap
from testbed.terrain.files import load_dem, load_npy
from testbed.terrain.synthesis import fbm_surface, feature_surface

from _support import MOLA_DEM


def test_fbm_seeded_and_scaled() -> None:
    spec = FbmSpec(seed=7, hurst=0.8, relief_m=2.5, cutoff_m=3.0)
    a = fbm_surface((81, 101), 0.5, 0.5, spec)
    b = fbm_surface((81, 101), 0.5, 0.5, spec)
    c = fbm_surface((81, 101), 0.5, 0.5, FbmSpec(seed=8, hurst=0.8, relief_m=2.5, cutoff_m=3.0))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert a.shape == (81, 101)
    assert a.min() == pytest.approx(0.0, abs=1e-12)
    assert a.max() - a.min() == pytest.approx(2.5)


def test_fbm_hurst_controls_roughness() -> None:
    """Spectral slope: a rougher surface (small H) has relatively more short-wave energy."""
    def short_wave_share(h: float) -> float:
        z = fbm_surface((256, 256), 1.0, 1.0, FbmSpec(seed=3, hurst=h, relief_m=1.0))
        p = np.abs(np.fft.rfft2(z - z.mean())) ** 2
        k = np.hypot(*np.meshgrid(np.fft.rfftfreq(256), np.fft.fftfreq(256)))
        return float(p[k > 0.1].sum() / p.sum())
    assert short_wave_share(0.2) > 3 * short_wave_share(0.9)


def test_disc_feature_profile() -> None:
    f = Feature(shape="disc", center=(10.0, 10.0), radius_m=3.0, height_m=2.0, flank_m=2.0)
    z = feature_surface((41, 41), 0.5, 0.5, (f,))
    assert z[20, 20] == pytest.approx(2.0)           # centre (10, 10): top
    assert z[20, 20 + 6] == pytest.approx(2.0)       # x = 13: edge of the top
    assert z[20, 20 + 8] == pytest.approx(1.0)       # x = 14: half way down the flank
    assert z[20, 20 + 10] == pytest.approx(0.0)      # x = 15: foot of the flank
    assert z[0, 0] == 0.0


def test_rect_feature_rotated() -> None:
    f = Feature(shape="rect", center=(10.0, 10.0), size_m=(8.0, 2.0), yaw_deg=90.0,
                height_m=1.0, flank_m=1.0)
    z = feature_surface((41, 41), 0.5, 0.5, (f,))
    assert z[20 + 7, 20] == pytest.approx(1.0)   # (10, 13.5): inside the turned long side
    assert z[20, 20 + 7] == 0.0                  # (13.5, 10): outside


def test_npy_orientation(tmp_path: Path) -> None:
    z = np.zeros((5, 7))
    z[1, 3] = 4.0  # x = 3 * 0.5, y = 1 * 0.5
    np.save(tmp_path / "z.npy", z)
    m = load_npy(tmp_path / "z.npy", 0.5)
    assert m.height_at(np.array([1.5, 0.5])) == pytest.approx(4.0)
    assert m.extent == (3.0, 2.0)


def test_npy_nonfinite_becomes_nodata(tmp_path: Path) -> None:
    z = np.zeros((5, 5))
    z[2, 2] = np.inf
    np.save(tmp_path / "z.npy", z)
    assert np.isnan(load_npy(tmp_path / "z.npy", 1.0).elevation[2, 2])


@pytest.mark.parametrize("arr, msg", [
    (np.zeros((3, 3, 3)), "must be 2-D"),
    (np.array([["a", "b"], ["c", "d"]]), "real numbers"),
    (np.zeros((2, 9)), "at least 3 x 3"),
    (np.full((4, 4), np.nan), "no finite values"),
])
def test_npy_bad(tmp_path: Path, arr: np.ndarray, msg: str) -> None:
    np.save(tmp_path / "z.npy", arr)
    with pytest.raises(TerrainError, match=msg):
        load_npy(tmp_path / "z.npy", 1.0)


def _write_tif(path: Path, z: np.ndarray, crs: str, transform, nodata=None) -> None:
    import rasterio

    with rasterio.open(path, "w", driver="GTiff", width=z.shape[1], height=z.shape[0],
                       count=1, dtype=z.dtype, crs=crs, transform=transform,
                       nodata=nodata) as ds:
        ds.write(z, 1)


def test_projected_dem(tmp_path: Path) -> None:
    from rasterio.transform import from_origin

    z = np.arange(12, dtype="float32").reshape(3, 4)  # row 0 is the north edge in the file
    z[0, 0] = -9999
    _write_tif(tmp_path / "p.tif", z, "EPSG:32633", from_origin(500000, 1000, 2.0, 2.0),
               nodata=-9999)
    m = load_dem(tmp_path / "p.tif")
    assert (m.dx, m.dy) == (2.0, 2.0)
    # flipped so that row 0 is the south edge
    np.testing.assert_array_equal(m.elevation[0], [8, 9, 10, 11])
    assert np.isnan(m.elevation[2, 0])
    assert "projected" in m.source


def test_mola_geographic_dem() -> None:
    """The real Mars DEM: geographic CRS on the Mars 2000 sphere, NoData polygon."""
    m = load_dem(MOLA_DEM)
    assert m.shape == (518, 400)
    r = 3_396_190.0
    lat0 = math.radians(72.333)
    assert m.dx == pytest.approx(r * math.cos(lat0) * math.radians(0.0078078), rel=2e-3)
    assert m.dy == pytest.approx(r * math.radians(0.0078104), rel=1e-4)
    assert 135 < m.dx < 146 and 460 < m.dy < 466  # non-square pixels
    valid = m.valid.mean()
    assert 0.25 < valid < 0.31
    assert np.nanmin(m.elevation) == -22277 and np.nanmax(m.elevation) == -19641


def test_mola_window_and_nodata_traversability() -> None:
    from testbed.terrain.traversability import analyze

    m = load_dem(MOLA_DEM, window=(150, 200, 120, 120))
    assert m.shape == (120, 120)
    t = analyze(m, 2, 3.0)
    assert not t.traversable[~m.valid].any()  # NoData is never traversable
    assert t.traversable.any()


def test_dem_window_outside(tmp_path: Path) -> None:
    with pytest.raises(TerrainError, match="exceeds the raster"):
        load_dem(MOLA_DEM, window=(390, 0, 20, 20))


def test_elevation_map_height_at_bilinear() -> None:
    z = np.add.outer(np.arange(4.0) * 2.0, np.arange(5.0))  # z = 2 r + c
    m = ElevationMap(z, 1.0, 1.0)
    pts = np.array([[1.5, 0.25], [4.0, 3.0], [0.0, 0.0]])
    np.testing.assert_allclose(m.height_at(pts), [1.5 + 0.5, 4.0 + 6.0, 0.0])
