"""Elevation maps: fBm synthesis, artificial feature maps, .npy files and GeoTIFF DEMs."""

from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from testbed.errors import TerrainError
from testbed.scenario import FbmSpec, Feature, TerrainSpec


@dataclass(frozen=True)
class GeoRef:
    """Where a DEM's map frame lies in its raster's coordinate reference system.

    Attributes:
        crs: The CRS (``EPSG:...`` where it has a code, else its WKT).
        crs_units: The CRS's axis unit ("degree", "metre", "US survey foot", ...).
        origin: CRS coordinates (x, y; longitude and latitude for a geographic CRS) of the
            centre of the map's cell [0, 0], the south-west corner of the grid.
        pixel_size: (x, y) size of a raster pixel in CRS units (positive).
        raster_size: (width, height) of the whole raster in pixels.
        window: (col_off, row_off, width, height) read, or None for the whole raster. The
            offsets count pixels from the raster's top-left corner (its first row is the
            north edge of a north-up raster), while the map's row 0 is its south edge.
    """

    crs: str
    crs_units: str
    origin: tuple[float, float]
    pixel_size: tuple[float, float]
    raster_size: tuple[int, int]
    window: tuple[int, int, int, int] | None = None


@dataclass(frozen=True)
class ElevationMap:
    """A gridded elevation map in the map frame.

    ``elevation[r, c]`` is the cell centred at ``x = c * dx``, ``y = r * dy``: row 0 is the
    lower (south) edge and the origin is the centre of the lower-left cell.

    Attributes:
        elevation: (ny, nx) elevation in [m]; NaN marks NoData.
        dx: Cell size along x in [m].
        dy: Cell size along y in [m].
        source: A short description of where the map came from.
        georef: Where a DEM's grid lies in its CRS (None for other sources).
    """

    elevation: np.ndarray = field(repr=False)
    dx: float
    dy: float
    source: str = ""
    georef: GeoRef | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx)."""
        return self.elevation.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float]:
        """(x_max, y_max) in [m]: the centres of the last column and row."""
        ny, nx = self.shape
        return (nx - 1) * self.dx, (ny - 1) * self.dy

    @property
    def valid(self) -> np.ndarray:
        """(ny, nx) bool: cells with data."""
        return np.isfinite(self.elevation)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Whether points (..., 2) in [m] lie on the map."""
        xmax, ymax = self.extent
        x, y = xy[..., 0], xy[..., 1]
        return (x >= 0) & (x <= xmax) & (y >= 0) & (y <= ymax)

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear elevation at points (..., 2) in [m], clamped to the map; NoData reads NaN."""
        ny, nx = self.shape
        fx = np.clip(xy[..., 0] / self.dx, 0, nx - 1)
        fy = np.clip(xy[..., 1] / self.dy, 0, ny - 1)
        c0 = np.minimum(np.floor(fx).astype(int), nx - 2 if nx > 1 else 0)
        r0 = np.minimum(np.floor(fy).astype(int), ny - 2 if ny > 1 else 0)
        c1 = np.minimum(c0 + 1, nx - 1)
        r1 = np.minimum(r0 + 1, ny - 1)
        tx, ty = fx - c0, fy - r0
        z = self.elevation
        return ((1 - ty) * ((1 - tx) * z[r0, c0] + tx * z[r0, c1])
                + ty * ((1 - tx) * z[r1, c0] + tx * z[r1, c1]))


MAX_CELLS = 25_000_000  # largest map, in cells
MAX_CELL_M = 100_000.0  # largest cell side [m] (a whole planet at 1 deg a cell is ~60 km)
MAX_ABS_ELEVATION_M = 1e6  # largest |elevation| accepted, in [m] (Olympus Mons: 2.2e4)


def grid_shape(size_m: tuple[float, float], resolution_m: float) -> tuple[int, int]:
    """(ny, nx) of a generated map: cell centres from 0 to size inclusive."""
    where = f"map of {size_m[0]:g} x {size_m[1]:g} m at {resolution_m:g} m"
    cells = (size_m[0] / resolution_m, size_m[1] / resolution_m)
    if not all(math.isfinite(c) and c < MAX_CELLS for c in cells):  # before int() and memory
        raise TerrainError(f"{where} is too large (limit {MAX_CELLS // 1_000_000}M cells)")
    nx = int(round(cells[0])) + 1
    ny = int(round(cells[1])) + 1
    if nx < 3 or ny < 3:
        raise TerrainError(f"{where} has fewer than 3 cells a side")
    _check_cells(nx, ny, where)
    return ny, nx


def _check_cells(nx: int, ny: int, where: str) -> None:
    if nx * ny > MAX_CELLS:
        raise TerrainError(f"{where}: {nx} x {ny} cells is too large (limit "
                           f"{MAX_CELLS // 1_000_000}M cells)")


def check_elevation(em: ElevationMap, where: str, nodata: bool = True) -> ElevationMap:
    """The map, if its size, cell size and elevations are within what the testbed handles.

    Raises:
        TerrainError: For more than MAX_CELLS cells, a cell size that is not finite, under
            1 mm or over MAX_CELL_M, an elevation beyond MAX_ABS_ELEVATION_M, or (with ``nodata``
            False, for generated maps) a non-finite one.
    """
    ny, nx = em.shape
    _check_cells(nx, ny, where)
    if not all(math.isfinite(d) and 1e-3 <= d <= MAX_CELL_M for d in (em.dx, em.dy)):
        raise TerrainError(f"{where}: cell size {em.dx:g} x {em.dy:g} m is not usable "
                           f"(1 mm to {MAX_CELL_M / 1000:g} km)")
    finite = np.isfinite(em.elevation)
    if not nodata and not finite.all():
        raise TerrainError(f"{where}: the generated elevations are not finite (too large?)")
    z = em.elevation[finite]
    top = float(np.abs(z).max()) if z.size else 0.0
    if top > MAX_ABS_ELEVATION_M:
        raise TerrainError(f"{where}: elevations beyond +-{MAX_ABS_ELEVATION_M:g} m "
                           f"(largest {top:.7g} m)")
    return em


def fbm_surface(shape: tuple[int, int], dx: float, dy: float, spec: FbmSpec) -> np.ndarray:
    """Fractional Brownian surface by spectral synthesis.

    White Gaussian noise is filtered in the Fourier domain with amplitude ``|k|^-(H+1)``
    (power spectrum ``|k|^-(2H+2)``), then scaled to the requested peak-to-peak relief with
    its minimum at 0.

    Args:
        shape: (ny, nx).
        dx: Cell size along x in [m].
        dy: Cell size along y in [m].
        spec: Seed, Hurst exponent, relief in [m] and optional short-wavelength cutoff in [m].

    Returns:
        (ny, nx) elevation in [m].
    """
    ny, nx = shape
    rng = np.random.default_rng(spec.seed)
    noise = rng.standard_normal((ny, nx))
    ky = np.fft.fftfreq(ny, d=dy)[:, None]
    kx = np.fft.rfftfreq(nx, d=dx)[None, :]
    k = np.hypot(kx, ky)
    amp = np.zeros_like(k)
    nz = k > 0
    amp[nz] = k[nz] ** (-(spec.hurst + 1.0))
    if spec.cutoff_m > 0:
        amp[k > 1.0 / spec.cutoff_m] = 0.0
    surface = np.fft.irfft2(np.fft.rfft2(noise) * amp, s=(ny, nx))
    span = float(surface.max() - surface.min())
    if span == 0 or spec.relief_m == 0:
        return np.zeros((ny, nx))
    return (surface - surface.min()) * (spec.relief_m / span)


def _feature_profile(feature: Feature, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Height of one feature: flat top, cosine flank of width flank_m, zero outside."""
    cx, cy = feature.center
    if feature.shape == "disc":
        s = np.hypot(x - cx, y - cy) - feature.radius_m
    else:
        yaw = math.radians(feature.yaw_deg)
        u = (x - cx) * math.cos(yaw) + (y - cy) * math.sin(yaw)
        v = -(x - cx) * math.sin(yaw) + (y - cy) * math.cos(yaw)
        qx = np.abs(u) - feature.size_m[0] / 2
        qy = np.abs(v) - feature.size_m[1] / 2
        s = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)
    with np.errstate(over="ignore"):  # a flank of a denormal width is a step
        t = np.clip(s / feature.flank_m, 0.0, 1.0)
    return feature.height_m * 0.5 * (1.0 + np.cos(math.pi * t))


def feature_surface(shape: tuple[int, int], dx: float, dy: float,
                    features: tuple[Feature, ...]) -> np.ndarray:
    """Raised (or sunken) features combined by maximum (minimum for negative heights)."""
    ny, nx = shape
    y, x = np.meshgrid(np.arange(ny) * dy, np.arange(nx) * dx, indexing="ij")
    up = np.zeros(shape)
    down = np.zeros(shape)
    for feature in features:
        profile = _feature_profile(feature, x, y)
        if feature.height_m >= 0:
            np.maximum(up, profile, out=up)
        else:
            np.minimum(down, profile, out=down)
    return up + down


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
    _check_cells(shape[1], shape[0], str(path))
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


def body_radius_m(crs) -> float:  # noqa: ANN001 - rasterio CRS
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
    crs_unit, factor = crs.units_factor  # metres, or radians, per CRS unit
    if crs.is_geographic:
        radius = body_radius_m(crs)
        deg = math.degrees(factor)  # degrees per CRS unit (1 unless the CRS is in grads, say)
        px, py = px * deg, py * deg
        ny, nx = elevation.shape
        lat0 = (transform.f + transform.e * ny / 2) * deg
        lats = (transform.f * deg, (transform.f + transform.e * ny) * deg)
        if max(abs(v) for v in lats) > 90.0 or abs(lat0) >= 89.0:
            raise TerrainError(f"{path}: latitudes {min(lats):.4f}..{max(lats):.4f} deg are "
                               "outside -90..90 or too close to a pole for the "
                               "equirectangular projection (|lat| < 89 deg at the centre)")
        dx = radius * math.cos(math.radians(lat0)) * math.radians(px)
        dy = radius * math.radians(py)
        kind = f"geographic, R = {radius:.0f} m, lat0 = {lat0:.4f} deg"
    else:
        wkt = crs.to_wkt()
        if not (crs.is_projected or wkt.startswith(("LOCAL_CS", "ENGCRS", "ENGINEERINGCRS"))):
            raise TerrainError(f"{path}: DEM's CRS is neither geographic, projected nor local "
                               f"({wkt.split('[', 1)[0]}), so its cells have no map size")
        dx, dy = px * factor, py * factor
        kind = "projected" if factor == 1.0 else f"projected, {crs_unit}"
    ny, nx = elevation.shape
    # CRS coordinates of the centre of the cell that becomes [0, 0] (the south-west one)
    x0 = transform.c + transform.a * ((nx - 0.5) if transform.a < 0 else 0.5)
    y0 = transform.f + transform.e * ((ny - 0.5) if transform.e < 0 else 0.5)
    if transform.e < 0:  # north-up raster: row 0 is the north edge
        elevation = elevation[::-1]
    if transform.a < 0:
        elevation = elevation[:, ::-1]
    code = crs.to_epsg()
    georef = GeoRef(crs=f"EPSG:{code}" if code else crs.to_wkt(), crs_units=str(crs_unit),
                    origin=(float(x0), float(y0)),
                    pixel_size=(abs(float(transform.a)), abs(float(transform.e))),
                    raster_size=raster_size, window=window)
    return ElevationMap(np.ascontiguousarray(elevation), dx, dy,
                        source=f"dem:{path.name} ({kind})", georef=georef)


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
