"""Elevation maps: the gridded map, its georeference, and the limits of what is accepted."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from testbed.errors import TerrainError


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

    def cell_at(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The grid cell of points (..., 2) in [m], clamped to the map: its lower-left corner's
        row and column, and the points' fractions (0 to 1) across it along y and x."""
        ny, nx = self.shape
        fx = np.clip(xy[..., 0] / self.dx, 0, nx - 1)
        fy = np.clip(xy[..., 1] / self.dy, 0, ny - 1)
        c0 = np.minimum(np.floor(fx).astype(int), nx - 2 if nx > 1 else 0)
        r0 = np.minimum(np.floor(fy).astype(int), ny - 2 if ny > 1 else 0)
        return r0, c0, fy - r0, fx - c0

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear elevation at points (..., 2) in [m], clamped to the map; NoData reads NaN."""
        ny, nx = self.shape
        r0, c0, ty, tx = self.cell_at(xy)
        c1 = np.minimum(c0 + 1, nx - 1)
        r1 = np.minimum(r0 + 1, ny - 1)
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
    check_cells(nx, ny, where)
    return ny, nx


def check_cells(nx: int, ny: int, where: str) -> None:
    """Refuse a grid of more than MAX_CELLS cells (TerrainError)."""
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
    check_cells(nx, ny, where)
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
