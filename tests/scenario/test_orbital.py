"""The prior map beside the ground truth: [prior], [terrain.rocks] and [sensing] in scenarios."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from testbed.errors import ScenarioError, TerrainError
from testbed.scenario.dump import to_toml
from testbed.scenario.load import load_map_spec, load_scenario
from testbed.scenario.spec import RockFieldSpec, SensingSpec
from testbed.sim.world import build_world, check_clearance, load_world
from testbed.terrain.rocks import add_rocks

from _support import SCENARIO_DIR

ROCKS = {"abundance": 0.19, "seed": 4, "diameter_m": [0.5, 3.0], "detect_m": 1.0}


def _plane(nx: int, ny: int, res: float) -> np.ndarray:
    """A gentle plane (about 1.3 deg) sampled on a grid of cell size res [m]."""
    c, r = np.meshgrid(np.arange(nx), np.arange(ny))
    return 0.01 * c * res + 0.02 * r * res


def test_without_prior_or_rocks_the_prior_is_the_truth(write_scenario, flat_doc) -> None:
    world = load_world(write_scenario(flat_doc))
    assert world.prior_elevation is world.elevation and world.prior_tmap is world.tmap
    assert world.prior_ground is world.ground
    assert world.rocks is None and world.unmapped_rocks is None
    assert world.scenario.prior is None and world.scenario.terrain.rocks is None
    assert world.sensing_range_m == np.inf and world.scenario.sensing == SensingSpec()


def test_rocks_without_prior_leave_the_small_ones_off_the_map(write_scenario, flat_doc) -> None:
    flat_doc["terrain"]["rocks"] = dict(ROCKS)
    world = load_world(write_scenario(flat_doc))
    rocks = world.rocks
    assert world.scenario.terrain.rocks == RockFieldSpec(0.19, 4, (0.5, 3.0), 0.5, 1.0)
    seen = rocks.diameter >= 1.0
    assert len(rocks) > 20 and seen.any() and (~seen).any()
    zero = np.zeros(world.elevation.shape)
    np.testing.assert_array_equal(world.elevation.elevation, add_rocks(zero, 0.5, 0.5, rocks))
    np.testing.assert_array_equal(world.prior_elevation.elevation,
                                  add_rocks(zero, 0.5, 0.5, rocks, seen))
    np.testing.assert_array_equal(world.unmapped_rocks.diameter, rocks.diameter[~seen])
    assert world.tmap.obstacles.sum() > world.prior_tmap.obstacles.sum() > 0
    assert world.prior_tmap.traversable.shape == world.tmap.traversable.shape


@pytest.mark.parametrize("seed", range(8))
def test_rocks_never_block_a_start_or_target(write_scenario, flat_doc, seed: int) -> None:
    """Rocks are not drawn near the robots' starts and targets, so any seed builds."""
    flat_doc["terrain"]["rocks"] = {"abundance": 0.3, "seed": seed}
    world = load_world(write_scenario(flat_doc))
    assert len(world.rocks) > 30
    check_clearance(world)


@pytest.mark.parametrize("res", [1.0, 2.5, 5.0])
def test_a_coarser_prior_is_resampled_onto_the_truths_grid(write_scenario, flat_doc, tmp_path,
                                                          res: float) -> None:
    n = int(round(30 / res)) + 1
    np.save(tmp_path / "orbital.npy", _plane(n, n, res))
    flat_doc["prior"] = {"source": "file", "path": "orbital.npy", "resolution_m": res}
    world = load_world(write_scenario(flat_doc))
    prior = world.prior_elevation
    assert (prior.dx, prior.dy, prior.shape) == (0.5, 0.5, world.elevation.shape)
    np.testing.assert_allclose(prior.elevation, _plane(61, 61, 0.5), atol=1e-12)  # bilinear
    assert world.prior_tmap.traversable.shape == world.tmap.traversable.shape
    assert world.prior_tmap is not world.tmap and world.prior_ground.shape == prior.shape
    np.testing.assert_array_equal(world.elevation.elevation, 0.0)  # the truth is untouched


def test_a_prior_with_an_obstacle_the_ground_lacks(write_scenario, flat_doc) -> None:
    flat_doc["prior"] = {**flat_doc["terrain"], "size_m": [40.0, 35.0], "features": [
        {"shape": "disc", "center": [15.0, 12.0], "radius": 2.0, "height_m": 2.0}]}
    world = load_world(write_scenario(flat_doc))
    assert world.prior_tmap.obstacles.any() and not world.tmap.obstacles.any()
    assert world.prior_elevation.shape == world.elevation.shape  # cut to the truth's cells


def test_a_prior_must_cover_the_truth(write_scenario, flat_doc) -> None:
    flat_doc["prior"] = {**flat_doc["terrain"], "size_m": [30.0, 20.0]}
    with pytest.raises(TerrainError, match=r"\[prior\]: the prior map covers 0..30 x 0..20 m"):
        load_world(write_scenario(flat_doc))


def test_a_start_must_be_clear_on_the_prior_too(write_scenario, flat_doc) -> None:
    flat_doc["prior"] = {**flat_doc["terrain"], "features": [
        {"shape": "disc", "center": [5.0, 5.0], "radius": 2.0, "height_m": 2.0}]}
    with pytest.raises(ScenarioError, match="on the prior map: .*non-traversable"):
        load_world(write_scenario(flat_doc))


def test_the_new_tables_round_trip_through_dump(write_scenario, flat_doc, tmp_path) -> None:
    np.save(tmp_path / "orbital.npy", _plane(7, 7, 5.0))
    flat_doc["terrain"]["rocks"] = {**ROCKS, "height_ratio": 0.4}
    flat_doc["prior"] = {"source": "file", "path": "orbital.npy", "resolution_m": 5.0}
    flat_doc["sensing"] = {"range_m": 10.0}
    path = write_scenario(flat_doc)
    assert tomllib.loads(to_toml(flat_doc)) == flat_doc
    again = tmp_path / "again.toml"
    again.write_text(to_toml(tomllib.loads(path.read_text())), encoding="utf-8")
    a, b = load_scenario(path), load_scenario(again)
    assert a.terrain == b.terrain and a.prior == b.prior and a.sensing == b.sensing
    assert a.sensing.range_m == 10.0 and a.terrain.rocks.height_ratio == 0.4
    assert a.prior.resolution_m == 5.0 and a.prior.path == tmp_path / "orbital.npy"


def test_a_map_file_may_have_a_prior(write_scenario, flat_doc) -> None:
    doc = {k: v for k, v in flat_doc.items() if k not in ("team", "limits")}
    doc["prior"] = dict(doc["terrain"])
    doc["sensing"] = {"range_m": 5.0}
    spec = load_map_spec(write_scenario(doc))
    assert spec.prior == spec.terrain


def test_the_rocky_test_scenario() -> None:
    """test-2's task on its map with rocks: the prior is test-2's ground with the large
    rocks only, and the small ones add obstacles the plan does not know."""
    world = load_world(SCENARIO_DIR / "test-2-rocks.toml")
    plain = build_world(load_scenario(SCENARIO_DIR / "test-2.toml"))
    assert world.sensing_range_m == 10.0
    assert 200 < len(world.rocks) < 350
    assert world.unmapped_rocks.diameter.max() < 1.5 < world.rocks.diameter.max()
    seen = world.rocks.diameter >= 1.5
    base = plain.elevation.elevation
    np.testing.assert_array_equal(world.prior_elevation.elevation,
                                  add_rocks(base, 0.5, 0.5, world.rocks, seen))
    truth, prior = world.tmap.obstacles.mean(), world.prior_tmap.obstacles.mean()
    assert truth > prior + 0.02 and prior >= plain.tmap.obstacles.mean()


def test_no_rocks_drawn_leave_the_prior_the_truth(write_scenario, flat_doc) -> None:
    flat_doc["terrain"]["rocks"] = {"abundance": 0.0, "seed": 1}
    world = load_world(write_scenario(flat_doc))
    assert len(world.rocks) == 0 and len(world.unmapped_rocks) == 0
    assert world.prior_elevation is world.elevation and world.prior_tmap is world.tmap


def test_terrain_keys_name_rocks_as_valid(write_scenario, flat_doc) -> None:
    flat_doc["terrain"]["rock"] = {"abundance": 0.1, "seed": 1}
    with pytest.raises(ScenarioError, match=r"unknown key 'rock' \(valid keys: base, "
                                            r"features, resolution_m, rocks, "):
        load_scenario(write_scenario(flat_doc))
