"""DEMs as users bring them: units, size, georeferencing, damage; read right or refused."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from testbed import map as map_cli
from testbed.errors import TerrainError
from testbed.terrain.elevation import check_elevation
from testbed.terrain.files import load_dem

from _support import MOLA_DEM, one_line


def _geotiff(path: Path, data: np.ndarray, transform: Any, crs: str | None) -> Path:
    import rasterio

    with rasterio.open(path, "w", driver="GTiff", width=data.shape[1], height=data.shape[0],
                       count=1, dtype=data.dtype, crs=crs, transform=transform) as ds:
        ds.write(data, 1)
    return path


def test_dem_units_are_read_from_the_crs_and_the_band(tmp_path: Path) -> None:
    """Feet, grads and km are converted; the same ground in other units gives the same map."""
    import rasterio
    from rasterio.transform import Affine

    data = np.arange(64, dtype=np.float32).reshape(8, 8)
    feet = 'LOCAL_CS["local",UNIT["US survey foot",0.304800609601219]]'
    m = load_dem(_geotiff(tmp_path / "ft.tif", data, Affine(2.0, 0, 0, 0, -2.0, 16.0), feet))
    assert m.dx == pytest.approx(2.0 * 1200 / 3937, rel=1e-12)
    degrees = 'GEOGCS["d",DATUM["d",SPHEROID["s",3396190,0]],PRIMEM["p",0],UNIT["degree",' \
              '0.0174532925199433]]'
    grads = degrees.replace('UNIT["degree",0.0174532925199433]', 'UNIT["grad",0.015707963267949]')
    deg = load_dem(_geotiff(tmp_path / "deg.tif", data, Affine(0.01, 0, 10, 0, -0.01, 20), degrees))
    g = 1 / 0.9  # grads per degree
    grd = load_dem(_geotiff(tmp_path / "grad.tif", data,
                            Affine(0.01 * g, 0, 10 * g, 0, -0.01 * g, 20 * g), grads))
    assert (grd.dx, grd.dy) == pytest.approx((deg.dx, deg.dy), rel=1e-9)
    assert deg.dy == pytest.approx(3396190 * np.radians(0.01), rel=1e-12)
    with rasterio.open(tmp_path / "ft.tif", "r+") as ds:
        ds.units = ["km"]
    assert np.nanmax(load_dem(tmp_path / "ft.tif").elevation) == pytest.approx(63_000.0)
    with rasterio.open(tmp_path / "ft.tif", "r+") as ds:
        ds.units = ["furlong"]
    with pytest.raises(TerrainError, match="furlong"):
        load_dem(tmp_path / "ft.tif")
    geocentric = _geotiff(tmp_path / "xyz.tif", data, Affine(1, 0, 0, 0, -1, 8), "EPSG:4978")
    with pytest.raises(TerrainError, match="neither geographic, projected nor local"):
        load_dem(geocentric)


def test_a_dem_too_large_is_refused_before_it_is_read(tmp_path: Path) -> None:
    import rasterio
    from rasterio.transform import Affine

    path = tmp_path / "big.tif"
    with rasterio.open(path, "w", driver="GTiff", width=6000, height=5000, count=1, dtype="uint8",
                       crs="EPSG:32633", transform=Affine(1, 0, 5e5, 0, -1, 4e6), tiled=True,
                       compress="deflate", sparse_ok=True):
        pass  # no block written: a few kB on disk, 30M cells
    with pytest.raises(TerrainError, match="30,000,000 cells is too large"):
        load_dem(path)
    assert load_dem(path, window=(0, 0, 100, 100)).elevation.shape == (100, 100)


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")  # writing it
def test_a_raster_without_georeferencing_isone_line(write_scenario, flat_doc, tmp_path,
                                                     capsys) -> None:
    import rasterio

    plain = tmp_path / "plain.tif"
    with rasterio.open(plain, "w", driver="GTiff", width=40, height=40, count=1,
                       dtype="uint8") as ds:
        ds.write(np.zeros((40, 40), dtype=np.uint8), 1)
    flat_doc["terrain"] = {"source": "dem", "path": str(plain)}
    one_line(capsys, map_cli.main([str(write_scenario(flat_doc)), "--out", str(tmp_path / "m")]),
              "no geotransform")


def test_truncated_dem(tmp_path: Path) -> None:
    cut = tmp_path / "cut.tif"
    cut.write_bytes(MOLA_DEM.read_bytes()[:20_000])
    with pytest.raises(TerrainError, match="cannot read|not a readable raster"):
        load_dem(cut)


def test_complex_dem(tmp_path: Path) -> None:
    from rasterio.transform import Affine

    path = _geotiff(tmp_path / "c.tif", np.ones((8, 8), dtype=np.complex64),
                    Affine(1.0, 0.0, 0.0, 0.0, -1.0, 8.0), "EPSG:32633")
    with pytest.raises(TerrainError, match="complex"):
        load_dem(path)


def test_dem_with_impossible_latitudes(tmp_path: Path) -> None:
    from rasterio.transform import Affine

    data = np.ones((8, 8), dtype=np.float32)
    north = _geotiff(tmp_path / "n.tif", data, Affine(0.01, 0.0, 10.0, 0.0, -0.01, 200.0),
                     "EPSG:4326")
    with pytest.raises(TerrainError, match="latitudes"):
        load_dem(north)


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")  # writing it
def test_cells_too_large_and_dems_without_a_geotransform(tmp_path: Path) -> None:
    from rasterio.transform import Affine

    data = np.zeros((8, 8), dtype=np.float32)
    huge = _geotiff(tmp_path / "huge.tif", data, Affine(1e300, 0, 0, 0, -1e300, 0), "EPSG:32633")
    with pytest.raises(TerrainError, match="cell size .* is not usable"):
        check_elevation(load_dem(huge), "huge.tif")
    bare = _geotiff(tmp_path / "bare.tif", data, Affine.identity(), "EPSG:32633")
    with pytest.raises(TerrainError, match="no geotransform"):
        load_dem(bare)
