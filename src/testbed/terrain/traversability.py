"""Terrain traversability analysis: least-squares plane slope and the obstacle mask.

The slope of a cell is the angle between the vertical and the normal of the least-squares
plane through its (2L+1) x (2L+1) patch: the eigenvector of the smallest eigenvalue of the
scatter matrix Q (Choi & Kim, AAS 21-238, Eqs. 1-3).

On a regular grid the patch's x and y offsets are symmetric, so Q's xy entry vanishes, and on
square cells its xx and yy entries are the same constant ``a``. Rotating about the vertical by
the direction of ``(Qxz, Qyz)`` then leaves a 2 x 2 problem whose smallest eigenvector is at
the angle ``gamma = atan2(2 g, a - Qzz) / 2`` from the vertical, with ``g = |(Qxz, Qyz)|``.
That closed form is exact, and costs a few separable box filters over the whole map. Cells
where the closed form does not apply (truncated patches and non-square cells) fall back to a
batched ``numpy.linalg.eigh`` of their 3 x 3 scatter matrices.

Borders and NoData: a patch uses only the cells of the map that have data, so cells near the
map edge or near NoData are fitted on a truncated patch. A NoData cell, and a cell whose
valid patch points do not span a plane (fewer than 3, or collinear), has slope NaN and is
non-traversable.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from testbed.errors import TerrainError
from testbed.terrain.elevation import ElevationMap

_DEGENERATE = 1e-12  # relative determinant below which patch points are collinear [-]
_BLOCK_ROWS = 64  # rows per block of the closed form, sized for the CPU cache [cells]


@dataclass(frozen=True)
class TraversabilityMap:
    """The result of terrain traversability analysis.

    Attributes:
        slope_deg: (ny, nx) slope in [deg]; NaN where undefined.
        traversable: (ny, nx) bool.
        dx: Cell size along x in [m].
        dy: Cell size along y in [m].
        max_slope_deg: The threshold used, in [deg].
        patch_half_width: L.
    """

    slope_deg: np.ndarray = field(repr=False)
    traversable: np.ndarray = field(repr=False)
    dx: float
    dy: float
    max_slope_deg: float
    patch_half_width: int

    @property
    def obstacles(self) -> np.ndarray:
        """(ny, nx) bool: the non-traversable cells."""
        return ~self.traversable


def _box(arr: np.ndarray, size: int, axis: int) -> np.ndarray:
    """Sum over a centred window of `size` cells along `axis` (zero outside the map)."""
    return ndimage.uniform_filter1d(arr, size, axis=axis, mode="constant", cval=0.0) * size


def _row_sums(arr: np.ndarray, half: int) -> np.ndarray:
    """Sums over the ``2 half + 1`` rows about every row that has them all: (rows - 2 half,
    columns). Whole rows are contiguous, so this is a few fast passes where a filter along
    the rows would stride."""
    m = len(arr) - 2 * half
    out = arr[:m].copy()
    for k in range(1, 2 * half + 1):
        out += arr[k:k + m]
    return out


def _row_moments(arr: np.ndarray, half: int) -> np.ndarray:
    """`_row_sums` weighted by the row offsets -half..half: the sum of k (a[+k] - a[-k])."""
    m = len(arr) - 2 * half
    out = np.zeros((m, arr.shape[1]))
    for k in range(1, half + 1):
        diff = arr[half + k:half + k + m] - arr[half - k:half - k + m]
        if k > 1:
            diff *= k
        out += diff
    return out


def _closed_form_block(z: np.ndarray, half: int, d: float) -> np.ndarray:
    """Slope in [deg] of the rows of a block that have a full patch (all but ``half`` rows
    at each end, the block's halo); columns within ``half`` of the sides are not full
    patches (callers overwrite them)."""
    size = 2 * half + 1
    offsets = np.arange(-half, half + 1, dtype=float)  # a patch's offsets [cells]
    bx = _box(z, size, 1)
    sz = _row_sums(bx, half)
    # sums of (offset * z) along x and along y
    sxz = _row_sums(ndimage.correlate1d(z, offsets, axis=1, mode="constant", cval=0.0), half)
    syz = _row_moments(bx, half)
    szz = _row_sums(_box(z * z, size, 1), half)
    szz -= sz * sz / (size * size)
    a = size * np.sum(offsets ** 2)  # sum of offset^2 [cells^2]
    sxz *= sxz
    syz *= syz
    sxz += syz
    g = np.sqrt(sxz, out=sxz)
    g *= 2.0 / d
    szz *= -1.0 / (d * d)
    szz += a
    np.arctan2(g, szz, out=g)
    g *= 90.0 / np.pi  # half the angle, in degrees
    return g


def _closed_form(z: np.ndarray, half: int, d: float) -> np.ndarray:
    """Closed-form slope in [deg] of the whole map, in cache-sized blocks of rows.

    Cells within ``half`` of the map's sides are not full patches: their values are
    meaningless, and callers overwrite them.
    """
    ny, _ = z.shape
    out = np.zeros(z.shape)

    def block(r0: int) -> None:
        r1 = min(ny - half, r0 + _BLOCK_ROWS)
        out[r0:r1] = _closed_form_block(z[r0 - half:r1 + half], half, d)

    starts = range(half, ny - half, _BLOCK_ROWS)
    workers = min(len(starts), os.cpu_count() or 1)
    if workers > 1:  # NumPy and scipy.ndimage release the GIL: blocks run in parallel
        with ThreadPoolExecutor(max_workers=workers) as pool:
            list(pool.map(block, starts))
    else:
        for r0 in starts:
            block(r0)
    return out


def _patch_slopes(z: np.ndarray, valid: np.ndarray, cells: tuple[np.ndarray, np.ndarray],
                  half: int, dx: float, dy: float) -> np.ndarray:
    """Slope in [rad] at the given cells from their valid patch points, by batched eigh.

    The scatter matrix comes from the patch's moment sums about its centre cell (a shift
    leaves it unchanged and keeps the sums small). NaN where the valid points do not span a
    plane.
    """
    ny, nx = z.shape
    off = np.arange(-half, half + 1)
    oy, ox = (a.ravel() for a in np.meshgrid(off, off, indexing="ij"))
    rr = cells[0][:, None] + oy[None, :]
    cc = cells[1][:, None] + ox[None, :]
    inside = (rr >= 0) & (rr < ny) & (cc >= 0) & (cc < nx)
    flat = np.where(inside, rr * nx + cc, 0)
    w = (inside & valid.ravel()[flat]).astype(float)
    pz = w * (z.ravel()[flat] - z[cells][:, None])  # heights about the centre cell's
    x, y = ox * dx, oy * dy
    n = w.sum(axis=1)
    inv = 1.0 / np.maximum(n, 1.0)
    sx, sy, sz = w @ x, w @ y, pz.sum(axis=1)
    q = np.empty((len(n), 3, 3))
    q[:, 0, 0] = w @ (x * x) - sx * sx * inv
    q[:, 1, 1] = w @ (y * y) - sy * sy * inv
    q[:, 2, 2] = (pz * pz).sum(axis=1) - sz * sz * inv
    q[:, 0, 1] = q[:, 1, 0] = w @ (x * y) - sx * sy * inv
    q[:, 0, 2] = q[:, 2, 0] = pz @ x - sx * sz * inv
    q[:, 1, 2] = q[:, 2, 1] = pz @ y - sy * sz * inv
    det_xy = q[:, 0, 0] * q[:, 1, 1] - q[:, 0, 1] ** 2
    ok = (n >= 3) & (det_xy > _DEGENERATE * np.maximum(q[:, 0, 0] * q[:, 1, 1], 1e-300))
    out = np.full(n.shape, np.nan)
    if ok.any():
        _, vecs = np.linalg.eigh(q[ok])
        normal = vecs[:, :, 0]  # eigenvalues ascend: column 0 is the smallest
        out[ok] = np.arccos(np.clip(np.abs(normal[:, 2]), 0.0, 1.0))
    return out


def _border(ny: int, nx: int, half: int) -> tuple[np.ndarray, np.ndarray]:
    """(rows, columns) of the cells within ``half`` of the map's sides."""
    top = np.r_[0:half, ny - half:ny]
    side = np.r_[0:half, nx - half:nx]
    mid = np.arange(half, ny - half)
    rows = np.concatenate([np.repeat(top, nx), np.repeat(mid, len(side))])
    cols = np.concatenate([np.tile(np.arange(nx), len(top)), np.tile(side, len(mid))])
    return rows, cols


def slope_map(elevation: ElevationMap, patch_half_width: int = 2) -> np.ndarray:
    """Least-squares plane slope of every cell, vectorized over the whole map.

    Args:
        elevation: The elevation map (NaN = NoData).
        patch_half_width: L: patches are (2L+1) x (2L+1) cells.

    Returns:
        (ny, nx) slope in [deg], NaN where undefined (NoData, degenerate patch).
    """
    half = patch_half_width
    valid = elevation.valid
    all_valid = bool(valid.all())
    z = elevation.elevation
    # centring keeps the moment sums well conditioned
    z = z - float(z.mean()) if all_valid else np.where(valid, z - float(np.nanmean(z)), 0.0)
    ny, nx = z.shape
    square = abs(elevation.dx - elevation.dy) <= 1e-12 * max(elevation.dx, elevation.dy)
    if square and ny > 2 * half and nx > 2 * half:
        slope = _closed_form(z, half, elevation.dx)
        if all_valid:
            rest = _border(ny, nx, half)
        else:
            full = np.zeros(z.shape, dtype=bool)
            full[half:ny - half, half:nx - half] = True
            size = 2 * half + 1
            n_valid = _box(_box(valid.astype(float), size, 1), size, 0)
            full &= n_valid > size * size - 0.5
            rest = np.nonzero(~full)
    else:
        slope = np.full(z.shape, np.nan)
        rest = np.nonzero(np.ones(z.shape, dtype=bool))
    if rest[0].size:
        slope[rest] = np.degrees(_patch_slopes(z, valid, rest, half, elevation.dx, elevation.dy))
    if not all_valid:
        slope[~valid] = np.nan
    return slope


def analyze(elevation: ElevationMap, patch_half_width: int = 2,
            max_slope_deg: float = 3.0) -> TraversabilityMap:
    """Terrain traversability analysis: a cell is traversable where slope < max_slope_deg.

    Args:
        elevation: The elevation map.
        patch_half_width: L.
        max_slope_deg: Threshold in [deg].

    Returns:
        The traversability map.

    Raises:
        TerrainError: If the patch is larger than the map.
    """
    if 2 * patch_half_width + 1 > min(elevation.shape):
        raise TerrainError(f"[traversability]: a patch of {2 * patch_half_width + 1} cells "
                           f"(L = {patch_half_width}) is larger than the "
                           f"{elevation.shape[1]} x {elevation.shape[0]} cell map")
    slope = slope_map(elevation, patch_half_width)
    with np.errstate(invalid="ignore"):
        traversable = np.isfinite(slope) & (slope < max_slope_deg)
    return TraversabilityMap(slope, traversable, elevation.dx, elevation.dy, max_slope_deg,
                             patch_half_width)
