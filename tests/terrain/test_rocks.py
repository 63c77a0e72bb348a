"""Rock fields: Golombek & Rapp's counts and areas, the drawn rocks, their elevation profile."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate

from testbed.terrain.rocks import (
    KeepClear,
    RockFieldSpec,
    Rocks,
    add_rocks,
    area_fraction,
    cumulative_area_fraction,
    draw_rocks,
    expected_count,
    expected_density,
    rock_q,
)

PATHFINDER = RockFieldSpec(abundance=0.19, seed=3)


def _one(x: float, y: float, d: float, h: float) -> Rocks:
    return Rocks(np.array([x]), np.array([y]), np.array([d]), np.array([h]))


@pytest.mark.parametrize("k", [0.02, 0.05, 0.07, 0.19])
@pytest.mark.parametrize(("lo", "hi"), [(0.5, 3.0), (0.1, 1.0), (1.5, 2.0)])
def test_expected_density_is_the_integral_of_the_law(k: float, lo: float, hi: float) -> None:
    """The closed form (with E1) against numerical quadrature of k q exp(-q D) / (pi D^2 / 4)."""
    q = 1.79 + 0.152 / k
    ref, _ = integrate.quad(lambda d: k * q * math.exp(-q * d) / (math.pi * d * d / 4), lo, hi)
    got = expected_density(RockFieldSpec(k, 0, (lo, hi)), lo, hi)
    assert got == pytest.approx(ref, rel=1e-10)


def test_the_law_and_its_numbers() -> None:
    """q(k) of Golombek & Rapp, F_k at D = 0 is k, and k = 0.07 gives about 270 rocks of 0.5
    to 3 m on a 100 m map."""
    assert rock_q(0.19) == pytest.approx(1.79 + 0.8)
    assert cumulative_area_fraction(0.05, 0.0) == pytest.approx(0.05)
    assert cumulative_area_fraction(0.0, 1.0) == 0.0
    assert expected_count(RockFieldSpec(0.07, 0), (100.0, 100.0)) == pytest.approx(271.8, abs=0.1)
    # the area of rocks in [D, D + dD] is k q exp(-q D) dD: it integrates to F_k's difference
    spec = RockFieldSpec(0.07, 0)
    assert area_fraction(spec, 1.0) == pytest.approx(
        cumulative_area_fraction(0.07, 1.0) - cumulative_area_fraction(0.07, 3.0))


def test_drawn_counts_are_poisson_about_the_expectation() -> None:
    spec = RockFieldSpec(0.07, 0)
    mean = expected_count(spec, (60.0, 40.0))
    counts = np.array([len(draw_rocks(RockFieldSpec(0.07, s), (60.0, 40.0)))
                       for s in range(200)])
    assert abs(counts.mean() - mean) < 4 * math.sqrt(mean / len(counts))
    assert counts.var() == pytest.approx(mean, rel=0.3)  # Poisson: variance = mean


@pytest.mark.parametrize("d", [0.5, 1.0, 1.5, 2.0])
def test_drawn_area_fraction_follows_f_k(d: float) -> None:
    """On a 2 km map the area covered by rocks of diameter >= D is F_k(D) - F_k(max), within
    4 standard deviations of the compound Poisson sum (estimated from the rocks drawn)."""
    extent = (2000.0, 2000.0)
    rocks = draw_rocks(PATHFINDER, extent)
    big = rocks.diameter[rocks.diameter >= d]
    sigma = math.sqrt(np.sum((math.pi * big**2 / 4) ** 2)) / (extent[0] * extent[1])
    got = rocks.area_fraction(extent, d)
    assert abs(got - area_fraction(PATHFINDER, d)) < 4 * sigma
    assert area_fraction(PATHFINDER, d) == pytest.approx(
        0.19 * (math.exp(-rock_q(0.19) * d) - math.exp(-rock_q(0.19) * 3.0)))


def test_rocks_are_drawn_within_their_range_and_map() -> None:
    rocks = draw_rocks(RockFieldSpec(0.19, 5, (0.7, 1.3), height_ratio=0.4), (80.0, 30.0))
    assert len(rocks) > 50
    assert rocks.diameter.min() >= 0.7 and rocks.diameter.max() <= 1.3
    assert np.all((rocks.x >= 0) & (rocks.x <= 80) & (rocks.y >= 0) & (rocks.y <= 30))
    np.testing.assert_array_equal(rocks.height, 0.4 * rocks.diameter)
    assert len(draw_rocks(RockFieldSpec(0.0, 5), (80.0, 30.0))) == 0


def test_the_same_seed_draws_the_same_rocks() -> None:
    a, b = draw_rocks(PATHFINDER, (50.0, 50.0)), draw_rocks(PATHFINDER, (50.0, 50.0))
    for name in ("x", "y", "diameter", "height"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    c = draw_rocks(RockFieldSpec(0.19, 4), (50.0, 50.0))
    assert len(a) != len(c) or not np.array_equal(a.x, c.x)


def test_a_rock_is_a_half_ellipsoid_of_height_half_its_diameter() -> None:
    """A 2 m rock centred on cell (20, 20) of a 0.1 m grid over a plane z = 0.01 x."""
    dx = 0.1
    ny = nx = 41
    plane = np.tile(np.arange(nx) * dx * 0.01, (ny, 1))
    d = 2.0
    z = add_rocks(plane, dx, dx, _one(2.0, 2.0, d, 0.5 * d))
    bump = z - plane
    assert bump[20, 20] == pytest.approx(0.5 * d)  # the centre: h = 0.5 D
    rr, cc = np.mgrid[0:ny, 0:nx]
    r = np.hypot(cc * dx - 2.0, rr * dx - 2.0)
    inside = r < d / 2
    np.testing.assert_allclose(bump[inside], d / 2 * np.sqrt(1 - (r[inside] / (d / 2)) ** 2),
                               atol=1e-12)
    assert np.all(bump[~inside] == 0.0)  # nothing beyond R
    assert plane[0, 0] == 0.0  # the input is left as it was


def test_overlapping_rocks_take_the_higher_one_and_nodata_stays() -> None:
    z = np.zeros((21, 21))
    z[0, 0] = np.nan
    rocks = Rocks(np.array([5.0, 5.0, 0.0]), np.array([5.0, 5.0, 0.0]),
                  np.array([2.0, 4.0, 2.0]), np.array([1.0, 0.5, 1.0]))
    out = add_rocks(z, 0.5, 0.5, rocks)
    assert out[10, 10] == pytest.approx(1.0)  # max(1.0, 0.5), not the sum
    assert np.isnan(out[0, 0])  # NoData under a rock is still NoData
    only = add_rocks(z, 0.5, 0.5, rocks, mask=np.array([False, True, False]))
    assert only[10, 10] == pytest.approx(0.5) and only[0, 1] == 0.0


def test_detected_rocks_are_those_of_detect_m_and_more() -> None:
    rocks = draw_rocks(RockFieldSpec(0.19, 1, (0.5, 3.0)), (200.0, 200.0))
    seen = rocks.detected(1.5)
    assert 0 < len(seen) < len(rocks)
    assert seen.diameter.min() >= 1.5
    assert len(rocks.take(rocks.diameter < 1.5)) + len(seen) == len(rocks)


def test_keep_clear_drops_rocks_near_the_points() -> None:
    rocks = draw_rocks(PATHFINDER, (60.0, 60.0))
    pts = np.array([[10.0, 10.0], [50.0, 30.0]])
    rule = KeepClear(pts, threshold_m=1.0, patch_half_width=2)
    margin = rule.margin_m(0.5, 0.5)
    assert margin == pytest.approx(1.0 + math.sqrt(2) * 2.5 * 0.5)
    kept = rocks.away_from(pts, margin)
    assert 0 < len(kept) < len(rocks)
    gap = np.hypot(kept.x[:, None] - pts[:, 0], kept.y[:, None] - pts[:, 1]).min(axis=1)
    assert np.all(gap - kept.diameter / 2 >= margin)
