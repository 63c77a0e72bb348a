"""The surface a robot's foot rests on, checked against MuJoCo's own heightfield and sphere."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from testbed.planning.tilt import robot_tilt
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world
from testbed.terrain.contact import RestSurface, heightfield_height, rest_height
from testbed.terrain.elevation import ElevationMap, GeoRef


def _ray_heights(model: mujoco.MjModel, xy: np.ndarray) -> np.ndarray:
    """The height MuJoCo's terrain geom has under each point, by a ray cast straight down."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    terrain = model.geom("terrain").id
    top = float(model.geom_pos[terrain][2] + model.hfield_size[0][2]) + 10.0
    out = np.empty(len(xy))
    for i, (x, y) in enumerate(xy):
        hit = np.zeros(1, np.int32)
        dist = mujoco.mj_ray(model, data, np.array([x, y, top]), np.array([0.0, 0.0, -1.0]),
                             None, 1, -1, hit)
        assert hit[0] == terrain
        out[i] = top - dist
    return out


def test_heightfield_heights_are_those_of_the_simulated_terrain(write_scenario, flat_doc
                                                                ) -> None:
    """On a rocky map, the triangles' heights are MuJoCo's under a ray to float32 precision,
    where the bilinear heights are centimetres off beside the rocks."""
    flat_doc["terrain"]["base"] = {"kind": "fbm", "seed": 4, "hurst": 0.8, "relief_m": 0.3}
    flat_doc["terrain"]["rocks"] = {"abundance": 0.15, "seed": 2}
    world = build_world(load_scenario(write_scenario(flat_doc)))
    assert world.rocks is not None and len(world.rocks) > 10
    rng = np.random.default_rng(0)
    near = np.column_stack([world.rocks.x, world.rocks.y])[rng.integers(0, len(world.rocks),
                                                                         300)]
    xy = np.clip(near + rng.uniform(-0.6, 0.6, near.shape), 0.5, 29.5)
    simulated = _ray_heights(world.model, xy)
    np.testing.assert_allclose(heightfield_height(world.ground, xy), simulated, atol=2e-5)
    assert np.abs(world.ground.height_at(xy) - simulated).max() > 0.02


def _spike(height: float = 0.3) -> ElevationMap:
    """A flat 5 m map at 0.5 m with one raised grid point at (2.5, 2.5)."""
    z = np.zeros((11, 11))
    z[5, 5] = height
    return ElevationMap(z, 0.5, 0.5, "spike")


def test_heightfield_splits_each_cell_along_its_rising_diagonal() -> None:
    """Half way along the diagonal from (c, r) to (c + 1, r + 1) the height is the mean of its
    ends; across the other diagonal it is the mean of the other two corners (0 here)."""
    e = _spike()
    assert heightfield_height(e, np.array([2.25, 2.25])) == pytest.approx(0.15)
    assert heightfield_height(e, np.array([2.75, 2.25])) == pytest.approx(0.0, abs=1e-12)
    assert e.height_at(np.array([2.25, 2.25])) == pytest.approx(0.075)  # bilinear: a quarter
    np.testing.assert_allclose(heightfield_height(e, np.array([[2.5, 2.5], [0.0, 0.0]])),
                               [0.3, 0.0])


@pytest.mark.parametrize("slope", [0.0, 0.3, 1.0, 2.0])
def test_a_sphere_on_a_plane_rests_its_radius_times_sec_minus_one_above_it(slope) -> None:
    """On a plane of slope s the sphere's centre is r sqrt(1 + s^2) above the surface under
    it: the sampled footprint is never above that and at most 3 % of r below it."""
    x = np.arange(0.0, 10.0, 0.5)
    e = ElevationMap(np.tile(slope * x, (20, 1)), 0.5, 0.5, "plane")
    xy = np.array([[4.1, 3.3], [6.3, 7.7]])
    lift = rest_height(e, xy, 0.1) - heightfield_height(e, xy)
    exact = 0.1 * (math.sqrt(1 + slope ** 2) - 1)
    assert (lift <= exact + 1e-12).all() and (lift >= exact - 0.003).all()
    np.testing.assert_allclose(rest_height(e, xy, 0.0), heightfield_height(e, xy))


def _sphere_on(e: ElevationMap, radius: float) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A MuJoCo heightfield of the map (rows from the south, as the world builds it) and a
    sphere that may only move up and down."""
    ny, nx = e.shape
    z = e.elevation
    span = float(z.max() - z.min()) or 1.0
    xml = f"""<mujoco><option timestep="0.002"/>
      <asset><hfield name="h" nrow="{ny}" ncol="{nx}"
        size="{(nx - 1) * e.dx / 2} {(ny - 1) * e.dy / 2} {span} 0.5"/></asset>
      <worldbody>
        <geom name="terrain" type="hfield" hfield="h"
              pos="{(nx - 1) * e.dx / 2} {(ny - 1) * e.dy / 2} {z.min()}"/>
        <body name="foot" pos="0 0 0.6"><joint name="up" type="slide" axis="0 0 1" damping="5"/>
          <geom type="sphere" size="{radius}" mass="1"/></body>
      </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    model.hfield_data[:] = ((z - z.min()) / span).ravel()
    return model, mujoco.MjData(model)


def test_a_sphere_beside_a_lone_high_cell_rests_where_mujoco_puts_it() -> None:
    """A sphere that drops onto the spike's sides, at points where bilinear heights are up
    to 7 cm low, comes to rest where `rest_height` says, within its contact's give."""
    e, radius = _spike(0.3), 0.1
    model, data = _sphere_on(e, radius)
    rng = np.random.default_rng(3)
    xy = rng.uniform(2.0, 3.0, (25, 2))
    rests = []
    for x, y in xy:
        mujoco.mj_resetData(model, data)
        model.body("foot").pos[:2] = [x, y]
        data.qpos[0] = 0.0
        for _ in range(2000):
            mujoco.mj_step(model, data)
        rests.append(data.xpos[model.body("foot").id][2] - radius)
    rests = np.array(rests)
    np.testing.assert_allclose(rest_height(e, xy, radius), rests, atol=0.006)
    assert np.abs(e.height_at(xy) - rests).max() > 0.05


def test_the_tilt_on_the_feet_sees_a_rock_beside_a_robot_that_bilinear_heights_miss(
        ) -> None:
    """A robot next to a lone 0.3 m cell, on the cell's rising diagonal: its foot rests on
    the spike's face twice as high as bilinear heights say, and the object tilts that much
    more."""
    e = _spike(0.3)
    offsets = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    at = np.array([[2.25, 2.25], [0.25, 2.25], [0.25, 0.25], [2.25, 0.25]])
    bilinear = np.hypot(*robot_tilt(e, at, offsets))
    feet = np.hypot(*robot_tilt(RestSurface.of(e, 0.1), at, offsets))
    assert feet > 1.8 * bilinear > 0.0
    assert RestSurface.of(e, 0.1).elevation is e.elevation  # the same grid


def test_skipping_gentle_footprints_changes_no_height_by_more_than_a_millimetre() -> None:
    """Where no triangle the foot reaches is steep, the footprint is skipped: the heights
    are those of sampling it everywhere to within 1 mm, and on a gentle map most points skip
    it while a rock's faces do not."""
    from testbed.terrain.contact import cell_steepness

    rng = np.random.default_rng(5)
    z = np.cumsum(np.cumsum(rng.normal(0.0, 0.004, (41, 41)), axis=0), axis=1)
    z[20, 20] += 0.3
    e = ElevationMap(z, 0.5, 0.5, "gentle, one rock")
    xy = rng.uniform(0.0, 20.0, (4000, 2))
    steep = cell_steepness(e, 0.1)
    assert steep.shape == (40, 40) and steep[19:21, 19:21].min() > 0.5
    always = rest_height(e, xy, 0.1, np.full_like(steep, np.inf))
    skipped = rest_height(e, xy, 0.1, steep)
    assert np.abs(always - skipped).max() <= 1e-3
    assert (always - heightfield_height(e, xy) > 1e-3).any()  # near the rock, a lift
    plane = ElevationMap(np.tile(0.2 * np.arange(11.0) * 0.5, (11, 1)), 0.5, 0.5, "plane")
    np.testing.assert_allclose(cell_steepness(plane, 0.1), 0.2)


def _reference_height(e: ElevationMap, x: float, y: float) -> float:
    """One point of MuJoCo's surface, plainly: clamp to the map, find the cell, and
    interpolate on the triangle the point is in (the rising diagonal splits the cell)."""
    ny, nx = e.shape
    fx = min(max(x / e.dx, 0.0), nx - 1.0)
    fy = min(max(y / e.dy, 0.0), ny - 1.0)
    c, r = min(int(math.floor(fx)), nx - 2), min(int(math.floor(fy)), ny - 2)
    tx, ty = fx - c, fy - r
    z = e.elevation
    if tx >= ty:  # the triangle (c, r), (c + 1, r), (c + 1, r + 1)
        return z[r, c] + tx * (z[r, c + 1] - z[r, c]) + ty * (z[r + 1, c + 1] - z[r, c + 1])
    return z[r, c] + ty * (z[r + 1, c] - z[r, c]) + tx * (z[r + 1, c + 1] - z[r + 1, c])


def test_heightfield_heights_match_a_plain_reference_on_and_off_the_map() -> None:
    """Everywhere, the map's edges and beyond them too (clamped), on a non-square map of
    unequal cells."""
    rng = np.random.default_rng(8)
    for shape in ((7, 12), (2, 3), (3, 2)):
        e = ElevationMap(rng.normal(0.0, 0.3, shape), 0.5, 0.4, "random")
        (xmax, ymax) = e.extent
        xy = np.column_stack([rng.uniform(-1.0, xmax + 1, 500),
                              rng.uniform(-1.0, ymax + 1, 500)])
        xy[:20, 0], xy[20:40, 1] = xmax, ymax  # on the last column and the last row
        want = [_reference_height(e, x, y) for x, y in xy]
        np.testing.assert_allclose(heightfield_height(e, xy), want, rtol=0, atol=1e-12)


def test_skipping_holds_on_the_map_edges_and_beyond_them() -> None:
    """On a map with a steep cell in two opposite corners, skipping footprints still gives
    the sampled heights (to 1 mm) at points near and beyond the edges (clamped look-ups,
    which must not wrap round to the gentle corners)."""
    z = np.zeros((9, 11))
    z[0, 0] = z[-1, -1] = 0.4
    e = ElevationMap(z, 0.5, 0.5, "corners")
    rng = np.random.default_rng(11)
    xy = np.column_stack([rng.uniform(-0.6, 5.6, 3000), rng.uniform(-0.6, 4.6, 3000)])
    surface = RestSurface.of(e, 0.1)
    always = rest_height(e, xy, 0.1, np.full((8, 10), np.inf))
    assert np.abs(surface.height_at(xy) - always).max() <= 1e-3
    assert (always - heightfield_height(e, xy) > 0.01).any()  # the corners lift the foot


def test_a_grid_of_one_row_or_column_and_a_point_foot_read_the_map_itself() -> None:
    for z in (np.array([[0.0, 0.4, 0.1]]), np.array([[0.0], [0.4], [0.1]]), np.zeros((1, 1))):
        e = ElevationMap(z, 0.5, 0.5, "thin")
        xy = np.array([[0.3, 0.2], [0.7, 0.9], [-1.0, 5.0]])
        np.testing.assert_array_equal(heightfield_height(e, xy), e.height_at(xy))
        np.testing.assert_array_equal(RestSurface.of(e, 0.1).height_at(xy), e.height_at(xy))
        np.testing.assert_array_equal(rest_height(e, xy, 0.1), e.height_at(xy))
    spike = _spike()
    xy = np.array([[2.4, 2.45], [2.6, 2.3]])
    np.testing.assert_array_equal(RestSurface.of(spike, 0.0).height_at(xy),
                                  heightfield_height(spike, xy))
    assert (RestSurface.of(spike, 0.1).height_at(xy) > heightfield_height(spike, xy)).all()
    where = GeoRef("EPSG:4326", "degree", (10.0, 20.0), (0.01, 0.01), (11, 11))
    dem = RestSurface.of(ElevationMap(spike.elevation, 0.5, 0.4, "dem", where), 0.1)
    assert (dem.source, dem.georef, dem.dx, dem.dy) == ("dem", where, 0.5, 0.4)


def _reference_steepness(e: ElevationMap, radius: float) -> np.ndarray:
    ny, nx = e.shape
    z = e.elevation
    own = np.empty((ny - 1, nx - 1))
    for r in range(ny - 1):
        for c in range(nx - 1):
            below = math.hypot((z[r, c + 1] - z[r, c]) / e.dx,
                               (z[r + 1, c + 1] - z[r, c + 1]) / e.dy)
            above = math.hypot((z[r + 1, c + 1] - z[r + 1, c]) / e.dx,
                               (z[r + 1, c] - z[r, c]) / e.dy)
            own[r, c] = math.inf if math.isnan(below + above) else max(below, above)
    kr, kc = math.ceil(radius / e.dy), math.ceil(radius / e.dx)
    out = np.empty_like(own)
    for r in range(ny - 1):
        for c in range(nx - 1):
            out[r, c] = own[max(r - kr, 0):r + kr + 1, max(c - kc, 0):c + kc + 1].max()
    return out


@pytest.mark.parametrize("radius", [0.1, 0.6])
def test_cell_steepness_is_the_steepest_triangle_a_footprint_reaches(radius) -> None:
    from testbed.terrain.contact import cell_steepness

    rng = np.random.default_rng(9)
    z = rng.normal(0.0, 0.2, (9, 13))
    z[4, 6] = np.nan  # NoData: the footprint is never skipped near it
    e = ElevationMap(z, 0.5, 0.4, "random")
    np.testing.assert_allclose(cell_steepness(e, radius), _reference_steepness(e, radius))
    assert np.isinf(cell_steepness(e, radius)[3:5, 5:7]).all()


@pytest.mark.parametrize(("bound_mm", "lifted"), [(0.9, False), (1.1, True)])
def test_the_footprint_is_skipped_only_where_it_cannot_lift_the_foot_a_millimetre(
        bound_mm, lifted) -> None:
    """On a plane whose slope s bounds the lift r (sqrt(1 + s^2) - 1) just under 1 mm the
    footprint is skipped (the surface itself, exactly); just over it, it is sampled."""
    slope = math.sqrt((1 + bound_mm * 1e-3 / 0.1) ** 2 - 1)
    e = ElevationMap(np.tile(slope * 0.5 * np.arange(20.0), (20, 1)), 0.5, 0.5, "plane")
    xy = np.array([[4.1, 3.3], [6.3, 7.7]])
    lift = RestSurface.of(e, 0.1).height_at(xy) - heightfield_height(e, xy)
    assert (lift > 0).all() if lifted else (lift == 0).all()
