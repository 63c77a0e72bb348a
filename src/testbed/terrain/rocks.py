"""Rock fields on the ground truth: Golombek & Rapp's size-frequency law, drawn and added.

Golombek & Rapp (1997, JGR 102(E2), 4117-4129) fit the rocks at the Viking and Pathfinder
sites with a cumulative fractional area F_k(D) = k exp(-q(k) D) covered by rocks of diameter
at least D, q(k) = 1.79 + 0.152 / k, where k is the total rock abundance (about 0.02 at
Phoenix, 0.05 at Spirit, 0.19 at Pathfinder). Per square metre the rocks of diameter in
[D, D + dD] then number k q exp(-q D) dD / (pi D^2 / 4). A rock is drawn as a half-ellipsoid
of height ``height_ratio`` D (about 0.5 D: Golombek et al. 2003, JGR 108(E12), 8086; 2008,
JGR 113, E00A09), raised above the terrain under it. Rocks are obstacles only through the
usual traversability analysis of the elevation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import special

from testbed.scenario.spec import RockFieldSpec

_BIN_M = 0.01  # width of the diameter bins whose counts are drawn [m]


def rock_q(abundance: float) -> float:
    """q(k) = 1.79 + 0.152 / k of Golombek & Rapp, in [1/m] (k > 0)."""
    return 1.79 + 0.152 / abundance


def cumulative_area_fraction(abundance: float, diameter_m: np.ndarray | float
                             ) -> np.ndarray | float:
    """F_k(D): the fraction of the ground covered by rocks of diameter >= D [m] (all sizes)."""
    if abundance <= 0:
        return 0.0 * np.asarray(diameter_m)
    return abundance * np.exp(-rock_q(abundance) * np.asarray(diameter_m))


def area_fraction(spec: RockFieldSpec, diameter_m: float) -> float:
    """The expected fraction of the ground covered by the rocks drawn (diameters in
    ``spec.diameter_m``) of diameter >= ``diameter_m`` [m]: F_k(max(D, min)) - F_k(max)."""
    lo, hi = spec.diameter_m
    d = min(max(diameter_m, lo), hi)
    return float(cumulative_area_fraction(spec.abundance, d)
                 - cumulative_area_fraction(spec.abundance, hi))


def expected_density(spec: RockFieldSpec, lo_m: float, hi_m: float) -> float:
    """The expected number of rocks per square metre with diameter in [lo_m, hi_m] [m]
    (0 < lo_m <= hi_m): the integral of k q exp(-q D) / (pi D^2 / 4) dD, in closed form
    with the exponential integral E1."""
    if spec.abundance <= 0:
        return 0.0
    k, q = spec.abundance, rock_q(spec.abundance)
    # d/dD (q E1(q D) - exp(-q D) / D) = exp(-q D) / D^2
    def antiderivative(d: float) -> float:
        return q * float(special.exp1(q * d)) - math.exp(-q * d) / d
    return 4.0 * k * q / math.pi * (antiderivative(hi_m) - antiderivative(lo_m))


def expected_count(spec: RockFieldSpec, extent: tuple[float, float]) -> float:
    """The expected number of rocks `draw_rocks` draws over a map of (x, y) extent [m]."""
    return expected_density(spec, *spec.diameter_m) * extent[0] * extent[1]


@dataclass(frozen=True)
class Rocks:
    """Rocks on a map, one entry each.

    Attributes:
        x: (M,) centre x in [m], map frame.
        y: (M,) centre y in [m].
        diameter: (M,) diameter D in [m].
        height: (M,) height above the terrain in [m].
    """

    x: np.ndarray = field(repr=False)
    y: np.ndarray = field(repr=False)
    diameter: np.ndarray = field(repr=False)
    height: np.ndarray = field(repr=False)

    def __len__(self) -> int:
        return int(self.x.size)

    def take(self, keep: np.ndarray) -> Rocks:
        """The rocks where ``keep`` (M,) bool is True."""
        return Rocks(self.x[keep], self.y[keep], self.diameter[keep], self.height[keep])

    def detected(self, detect_m: float) -> Rocks:
        """The rocks of diameter >= detect_m [m] (those on the prior map)."""
        return self.take(self.diameter >= detect_m)

    def away_from(self, points: np.ndarray, margin_m: float) -> Rocks:
        """The rocks whose edge (centre distance minus D / 2) is at least ``margin_m`` [m]
        from every one of (P, 2) points."""
        pts = np.asarray(points, float).reshape(-1, 2)
        if not len(self) or not len(pts):
            return self
        gap = np.hypot(self.x[:, None] - pts[None, :, 0], self.y[:, None] - pts[None, :, 1])
        return self.take(gap.min(axis=1) - self.diameter / 2 >= margin_m)

    def area_fraction(self, extent: tuple[float, float], diameter_m: float = 0.0) -> float:
        """The fraction of a map of (x, y) extent [m] covered by the rocks of diameter >=
        diameter_m [m] (their discs, overlaps counted twice)."""
        d = self.diameter[self.diameter >= diameter_m]
        return float(np.sum(math.pi * d**2 / 4) / (extent[0] * extent[1]))


@dataclass(frozen=True)
class KeepClear:
    """Where no rock is drawn, so that a rock field never blocks a scenario's starts and
    targets: a rock is dropped if its edge is within `margin_m` of one of the points.

    A rock reaches the obstacle region through the analysis patch: a cell is an obstacle at
    most L cells (along rows and columns, so sqrt(2) L cells across a diagonal) from a cell
    under the rock, and its nearest point is half a cell diagonal nearer still. The margin is
    therefore the collision threshold plus sqrt(2) (L + 1/2) cells.

    Attributes:
        points: (P, 2) the robots' start and target positions in [m].
        threshold_m: The collision threshold in [m].
        patch_half_width: L of the traversability analysis, in cells.
    """

    points: np.ndarray = field(repr=False)
    threshold_m: float
    patch_half_width: int

    def margin_m(self, dx: float, dy: float) -> float:
        """The margin between a rock's edge and each point in [m], for cells of dx by dy [m]."""
        return self.threshold_m + math.sqrt(2.0) * (self.patch_half_width + 0.5) * max(dx, dy)


def draw_rocks(spec: RockFieldSpec, extent: tuple[float, float]) -> Rocks:
    """Draw a rock field over a map: the count of each 1 cm diameter bin is Poisson with its
    expectation (`expected_density` times the area), diameters uniform within the bin,
    centres uniform over [0, x] x [0, y].

    Args:
        spec: The rock field (the same seed and extent give the same rocks).
        extent: (x, y) extent of the map in [m].

    Returns:
        The rocks, ordered by diameter bin.
    """
    rng = np.random.default_rng(spec.seed)
    lo, hi = spec.diameter_m
    if spec.abundance <= 0:
        empty = np.zeros(0)
        return Rocks(empty, empty, empty, empty)
    n_bins = max(1, math.ceil((hi - lo) / _BIN_M - 1e-9))
    edges = np.linspace(lo, hi, n_bins + 1)
    area = extent[0] * extent[1]
    mean = np.array([expected_density(spec, a, b) for a, b in zip(edges[:-1], edges[1:],
                                                                  strict=True)]) * area
    counts = rng.poisson(np.maximum(mean, 0.0))
    left = np.repeat(edges[:-1], counts)
    diameter = left + rng.uniform(0.0, 1.0, left.size) * np.repeat(np.diff(edges), counts)
    x = rng.uniform(0.0, extent[0], left.size)
    y = rng.uniform(0.0, extent[1], left.size)
    return Rocks(x, y, diameter, spec.height_ratio * diameter)


def rock_layer(shape: tuple[int, int], dx: float, dy: float, rocks: Rocks) -> np.ndarray:
    """(ny, nx) the height of the highest rock over each cell centre in [m] (0 off rocks):
    h sqrt(1 - (r / R)^2) within R = D / 2 of a rock's centre. Each rock touches only the
    cells of its bounding box; rocks of one box size are done together."""
    ny, nx = shape
    layer = np.zeros(shape)
    if not len(rocks):
        return layer
    radius = rocks.diameter / 2
    half_c = np.ceil(radius / dx).astype(int)
    half_r = np.ceil(radius / dy).astype(int)
    for hc, hr in sorted(set(zip(half_c.tolist(), half_r.tolist(), strict=True))):
        idx = np.flatnonzero((half_c == hc) & (half_r == hr))
        oc, orow = np.meshgrid(np.arange(-hc, hc + 1), np.arange(-hr, hr + 1))
        cols = np.rint(rocks.x[idx] / dx).astype(int)[:, None, None] + oc
        rows = np.rint(rocks.y[idx] / dy).astype(int)[:, None, None] + orow
        r2 = ((cols * dx - rocks.x[idx, None, None]) ** 2
              + (rows * dy - rocks.y[idx, None, None]) ** 2) / radius[idx, None, None] ** 2
        bump = rocks.height[idx, None, None] * np.sqrt(np.maximum(1.0 - r2, 0.0))
        on = (r2 < 1.0) & (cols >= 0) & (cols < nx) & (rows >= 0) & (rows < ny)
        np.maximum.at(layer, (rows[on], cols[on]), bump[on])
    return layer


def add_rocks(elevation: np.ndarray, dx: float, dy: float, rocks: Rocks,
              mask: np.ndarray | None = None) -> np.ndarray:
    """The elevation with rocks on it: at each cell, the terrain plus the highest rock over
    it (a new array; NoData stays NoData).

    Args:
        elevation: (ny, nx) elevation in [m], ``elevation[r, c]`` at x = c dx, y = r dy.
        dx: Cell size along x in [m].
        dy: Cell size along y in [m].
        rocks: The rocks.
        mask: (M,) bool, the rocks to add (None: all).
    """
    chosen = rocks if mask is None else rocks.take(np.asarray(mask, bool))
    return elevation + rock_layer(elevation.shape, dx, dy, chosen)


__all__ = ["KeepClear", "RockFieldSpec", "Rocks", "add_rocks", "area_fraction",
           "cumulative_area_fraction", "draw_rocks", "expected_count", "expected_density",
           "rock_layer", "rock_q"]
