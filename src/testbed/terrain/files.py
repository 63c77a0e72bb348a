"""Elevation from files: 2-D .npy arrays and GDAL rasters (GeoTIFF DEMs), checked before read."""

from __future__ import annotations

import math
import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from testbed.errors import TerrainError
from testbed.terrain.elevation import MAX_CELLS, ElevationMap, GeoRef, check_cells


def _npy_header(path: Path) -> tuple[tuple[int, ...], np.dtype]:
    """The shape and dtype a .npy file's header declares."""
    try:
        with open(path, "rb") as handle:
            start = handle.read(6)
            handle.seek(0)
            if start[:4] == b"PK\x03\x04":
                raise TerrainError(f"{path}: a .npz archive, not a .npy array (save one 2-D "
                                   "array with numpy.save)")
            if start != b"\x93NUMPY":
                raise TerrainError(f"{path}: not a .npy array (no NumPy header)")
            fmt = np.lib.format
            version = fmt.read_magic(handle)
            read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
            shape, _, dtype = read(handle)
    except FileNotFoundError:
        raise TerrainError(f"{path}: terrain file not found") from None
    except (OSError, ValueError, EOFError) as exc:
        raise TerrainError(f"{path}: not a readable .npy array ({exc})") from None
    return shape, dtype


def load_npy(path: Path, resolution_m: float) -> ElevationMap:
    """Load a 2-D float elevation array in [m] (``array[r, c]`` at ``y = r*res, x = c*res``)."""
    shape, dtype = _npy_header(path)  # checked before the array is read into memory
    if len(shape) != 2:
        raise TerrainError(f"{path}: terrain array must be 2-D, got shape {shape}")
    if dtype.kind not in "iuf":  # not bool, complex, times, text or records
        raise TerrainError(f"{path}: terrain array must be real numbers, got dtype {dtype}")
    check_cells(shape[1], shape[0], str(path))
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise TerrainError(f"{path}: not a readable .npy array ({exc})") from None
    if min(arr.shape) < 3:
        raise TerrainError(f"{path}: terrain array must be at least 3 x 3, got {arr.shape}")
    elevation = arr.astype(float)
    if not np.isfinite(elevation).any():
        raise TerrainError(f"{path}: terrain array has no finite values")
    elevation[~np.isfinite(elevation)] = np.nan
    return ElevationMap(elevation, resolution_m, resolution_m, source=f"file:{path.name}")


_SEMI_MAJOR = re.compile(r'(?:SPHEROID|ELLIPSOID)\["[^"]*",\s*([0-9.eE+-]+)')


def body_radius_m(crs) -> float:
    """Semi-major axis of a CRS's ellipsoid in [m] (Mars, Moon and Earth all work)."""
    match = _SEMI_MAJOR.search(crs.to_wkt())
    if match is None:
        raise TerrainError(f"cannot find the body radius in CRS {crs.to_string()!r}")
    radius = float(match.group(1))
    if not radius > 0:
        raise TerrainError(f"CRS has a non-positive body radius {radius}")
    return radius


def load_dem(path: Path, window: tuple[int, int, int, int] | None = None,
             band: int = 1) -> ElevationMap:
    """Load a GeoTIFF (or any GDAL raster) DEM with rasterio.

    A projected or local (engineering) CRS is converted from its linear unit (metres, km, feet)
    to metres. A geographic CRS (in its angular unit) is converted to metres by an
    equirectangular (latitude/longitude) projection about the map centre with the CRS's body
    radius: ``dx = R cos(lat0) dlon``, ``dy = R dlat`` (pixels may be non-square). Any other
    CRS (geocentric, say) is refused, as is a raster of more than MAX_CELLS cells (before it is
    read). Elevations are scaled and offset as the band says, and converted from its unit
    (none means metres; km and feet are known, any other unit is refused). NoData and
    non-finite cells become NaN. Rows are flipped so that row 0 is the southern edge.

    Args:
        path: The raster file.
        window: (col_off, row_off, width, height) in pixels, or None for the whole raster.
        band: Band number (1-based).

    Returns:
        The elevation map.
    """
    import rasterio
    from rasterio.errors import NotGeoreferencedWarning, RasterioIOError

    _use_bundled_proj_data(rasterio)
    if not path.exists():
        raise TerrainError(f"{path}: DEM file not found")
    with warnings.catch_warnings():  # a raster without georeferencing is refused below
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        try:
            ds = rasterio.open(path)
        except RasterioIOError as exc:
            raise TerrainError(f"{path}: not a readable raster ({_gdal_reason(exc)})"
                               ) from None
        return _read_dem(ds, path, window, band)


# a band's unit (GDAL's unit type) -> metres; no unit means metres
_VERTICAL_UNITS = {"": 1.0, "m": 1.0, "metre": 1.0, "meter": 1.0, "metres": 1.0, "meters": 1.0,
                   "km": 1000.0, "kilometre": 1000.0, "kilometer": 1000.0, "ft": 0.3048,
                   "foot": 0.3048, "feet": 0.3048, "us survey foot": 1200.0 / 3937.0,
                   "us-ft": 1200.0 / 3937.0}


def _gdal_reason(exc: BaseException) -> str:
    """The first line of the innermost cause of a rasterio error (GDAL's own message; the
    outer one may only say "See previous exception for details")."""
    while exc.__cause__ is not None:
        exc = exc.__cause__
    lines = str(exc).splitlines()
    return lines[0] if lines else type(exc).__name__


def _use_bundled_proj_data(rasterio: Any) -> None:
    """Point PROJ at the database that rasterio's wheel bundles, unless the user set one (else
    PROJ prints "Cannot find proj.db" when it looks up a CRS's units)."""
    bundled = Path(rasterio.__file__).parent / "proj_data"
    if not ({"PROJ_DATA", "PROJ_LIB"} & set(os.environ)) and (bundled / "proj.db").is_file():
        os.environ["PROJ_DATA"] = str(bundled)


def _read_dem(ds: Any, path: Path, window: tuple[int, int, int, int] | None, band: int
              ) -> ElevationMap:
    """`load_dem` on an open rasterio dataset (which it closes)."""
    from rasterio.errors import RasterioError
    from rasterio.windows import Window

    with ds:
        if band > ds.count:
            raise TerrainError(f"{path}: band {band} requested but the raster has {ds.count}")
        win = None
        if window is not None:
            col, row, width, height = window
            if col + width > ds.width or row + height > ds.height:
                raise TerrainError(f"{path}: window {list(window)} exceeds the raster "
                                   f"({ds.width} x {ds.height} pixels)")
            win = Window(col, row, width, height)
        cells = (win.width * win.height) if win is not None else ds.width * ds.height
        if cells > MAX_CELLS:  # before reading it into memory
            raise TerrainError(f"{path}: DEM of {cells:,} cells is too large (limit "
                               f"{MAX_CELLS // 1_000_000}M cells; use a window)")
        if ds.transform.is_identity and not ds.gcps[0]:  # what rasterio reports for none
            raise TerrainError(f"{path}: DEM has no geotransform (pixel size and origin)")
        if ds.dtypes[band - 1].startswith("complex"):
            raise TerrainError(f"{path}: band {band} holds complex numbers, not elevations")
        try:
            data = ds.read(band, window=win, masked=True).astype(float)
        except RasterioError as exc:
            raise TerrainError(f"{path}: cannot read the raster "
                               f"({_gdal_reason(exc)})") from None
        transform = ds.window_transform(win) if win is not None else ds.transform
        raster_size = (ds.width, ds.height)
        crs = ds.crs
        scale = ds.scales[band - 1] if ds.scales else 1.0
        offset = ds.offsets[band - 1] if ds.offsets else 0.0
        unit = (ds.units[band - 1] if ds.units else None) or ""
    to_m = _VERTICAL_UNITS.get(unit.strip().lower())
    if to_m is None:
        raise TerrainError(f"{path}: band {band}'s unit {unit!r} is not a length this loader "
                           f"knows ({', '.join(sorted(k for k in _VERTICAL_UNITS if k))})")
    scale, offset = scale * to_m, offset * to_m
    if transform.b != 0 or transform.d != 0:
        raise TerrainError(f"{path}: rotated rasters are not supported")
    elevation = np.ma.filled(data, np.nan) * scale + offset
    elevation[~np.isfinite(elevation)] = np.nan
    if min(elevation.shape) < 3:
        raise TerrainError(f"{path}: DEM must be at least 3 x 3 pixels, got {elevation.shape}")
    if not np.isfinite(elevation).any():
        raise TerrainError(f"{path}: DEM has no valid (non-NoData) cells")
    px, py = abs(transform.a), abs(transform.e)
    if not (px > 0 and py > 0 and math.isfinite(px) and math.isfinite(py)):
        raise TerrainError(f"{path}: DEM has a zero or non-finite pixel size ({px} x {py})")
    if crs is None:
        raise TerrainError(f"{path}: DEM has no coordinate reference system")
    dx, dy, kind = _cell_size(crs, transform, elevation.shape, px, py, path)
    ny, nx = elevation.shape
    # CRS coordinates of the centre of the cell that becomes [0, 0] (the south-west one)
    x0 = transform.c + transform.a * ((nx - 0.5) if transform.a < 0 else 0.5)
    y0 = transform.f + transform.e * ((ny - 0.5) if transform.e < 0 else 0.5)
    if transform.e < 0:  # north-up raster: row 0 is the north edge
        elevation = elevation[::-1]
    if transform.a < 0:
        elevation = elevation[:, ::-1]
    code = crs.to_epsg()
    georef = GeoRef(crs=f"EPSG:{code}" if code else crs.to_wkt(),
                    crs_units=str(crs.units_factor[0]),
                    origin=(float(x0), float(y0)),
                    pixel_size=(abs(float(transform.a)), abs(float(transform.e))),
                    raster_size=raster_size, window=window)
    return ElevationMap(np.ascontiguousarray(elevation), dx, dy,
                        source=f"dem:{path.name} ({kind})", georef=georef)


def _cell_size(crs: Any, transform: Any, shape: tuple[int, int], px: float, py: float,
               path: Path) -> tuple[float, float, str]:
    """(dx, dy) in metres of a raster's pixels of (px, py) CRS units, and a description.

    A projected or local CRS converts its linear unit; a geographic one its angular unit, by
    an equirectangular projection about the map centre with the CRS's body radius.
    """
    crs_unit, factor = crs.units_factor  # metres, or radians, per CRS unit
    if crs.is_geographic:
        radius = body_radius_m(crs)
        deg = math.degrees(factor)  # degrees per CRS unit (1 unless the CRS is in grads, say)
        px, py = px * deg, py * deg
        ny = shape[0]
        lat0 = (transform.f + transform.e * ny / 2) * deg
        lats = (transform.f * deg, (transform.f + transform.e * ny) * deg)
        if max(abs(v) for v in lats) > 90.0 or abs(lat0) >= 89.0:
            raise TerrainError(f"{path}: latitudes {min(lats):.4f}..{max(lats):.4f} deg are "
                               "outside -90..90 or too close to a pole for the "
                               "equirectangular projection (|lat| < 89 deg at the centre)")
        dx = radius * math.cos(math.radians(lat0)) * math.radians(px)
        dy = radius * math.radians(py)
        return dx, dy, f"geographic, R = {radius:.0f} m, lat0 = {lat0:.4f} deg"
    wkt = crs.to_wkt()
    if not (crs.is_projected or wkt.startswith(("LOCAL_CS", "ENGCRS", "ENGINEERINGCRS"))):
        raise TerrainError(f"{path}: DEM's CRS is neither geographic, projected nor local "
                           f"({wkt.split('[', 1)[0]}), so its cells have no map size")
    return px * factor, py * factor, ("projected" if factor == 1.0 else f"projected, {crs_unit}")
