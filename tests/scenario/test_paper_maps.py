"""The paper scenarios' maps are what they claim: non-trivial, yet solvable with clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from testbed.results.paper import paper_ratio
from testbed.scenario.load import load_scenario
from testbed.scenario.reachability import check_scenario_map, geodesic_lengths
from testbed.sim.world import build_world

from _support import SCENARIO_DIR


def _world(name: str):
    return build_world(load_scenario(SCENARIO_DIR / f"{name}.toml"))


@pytest.mark.parametrize("name", ["train-1", "train-2", "test-1", "test-2", "test-3"])
def test_blocked_but_solvable(name: str) -> None:
    world = _world(name)
    chk = check_scenario_map(world)
    thr = world.scenario.limits.collision_threshold_m
    assert chk.straight_line_blocked(thr), "driving straight would be collision-free"
    assert chk.corridor_exists, "no corridor with 1 m clearance for every robot"
    assert chk.start_clearance_m > thr + 0.5
    assert chk.goal_clearance_m > thr + 0.5


def test_train_1_local_minimum_and_obstacle_near_target() -> None:
    """An obstacle straddles the straight line: it reaches 3 m or more to either side."""
    world = _world("train-1")
    sc = world.scenario
    a, b = sc.team.initial.mean(axis=0), sc.team.target.mean(axis=0)
    u = (b - a) / np.linalg.norm(b - a)
    labels, _ = ndimage.label(world.tmap.obstacles, structure=np.ones((3, 3)))
    rows, cols = np.nonzero(world.tmap.obstacles)
    rel = np.stack([cols * world.tmap.dx, rows * world.tmap.dy], axis=1) - a
    along, across = rel @ u, rel @ np.array([-u[1], u[0]])
    on_line = (np.abs(across) < 0.5) & (along > 0) & (along < np.linalg.norm(b - a))
    assert on_line.any()
    blocking = labels[rows[on_line], cols[on_line]][0]
    mine = labels[rows, cols] == blocking
    assert across[mine].min() < -3.0 and across[mine].max() > 3.0
    chk = check_scenario_map(world)
    assert chk.goal_clearance_m < 5.0  # an obstacle sits close to the target


def test_train_2_is_cluttered() -> None:
    world = _world("train-2")
    labels, n = ndimage.label(world.tmap.obstacles, structure=np.ones((3, 3)))
    assert n >= 6
    sc = world.scenario
    a, b = sc.team.initial.mean(axis=0), sc.team.target.mean(axis=0)
    pts = a + np.linspace(0, 1, 400)[:, None] * (b - a)
    rows, cols = np.nonzero(world.tmap.obstacles)
    cells = np.stack([cols * world.tmap.dx, rows * world.tmap.dy], axis=1)
    near = set()
    for p in pts:
        d = np.hypot(*(cells - p).T)
        near |= set(labels[rows[d < 4.0], cols[d < 4.0]].tolist())
    assert len(near) >= 3  # several obstacles across the way


def test_test_scenarios_share_one_map() -> None:
    maps = [_world(n).elevation.elevation for n in ("test-1", "test-2", "test-3")]
    assert maps[0].shape == (201, 201)
    assert np.array_equal(maps[0], maps[1]) and np.array_equal(maps[0], maps[2])
    frac = float(_world("test-1").tmap.obstacles.mean())
    assert 0.05 < frac < 0.4


@pytest.mark.parametrize("name", ["test-1", "test-2", "test-3"])
def test_the_rigid_detour_is_in_the_band_of_the_paper_detour(name: str) -> None:
    """The test map's criterion: the rigid team's shortest collision-free motion
    (the lattice plan, every robot more than the 1 m threshold from obstacles and the edge)
    detours 0.4 to 0.9 times what the paper's controller did."""
    from testbed.results.yardstick import rigid_ratio

    ratio = rigid_ratio(_world(name))
    assert math.isfinite(ratio), "no plan"
    share = (ratio - 1.0) / (paper_ratio(name) - 1.0)
    assert 0.4 <= share <= 0.9


def _disc_free(radius_m: float, cell_m: float = 0.25) -> np.ndarray:
    n = int(round(100 / cell_m)) + 1
    y, x = np.mgrid[0:n, 0:n] * cell_m
    return np.hypot(x - 50.0, y - 50.0) > radius_m


def test_geodesic_around_a_disc_matches_the_analytic_length() -> None:
    """Tangent, arc, tangent: 2 sqrt(d^2 - R^2) + R (pi - 2 acos(R / d)) for d = 30, R = 10."""
    d, r = 30.0, 10.0
    exact = 2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d))
    got = geodesic_lengths(_disc_free(r), 0.25, 0.25, np.array([[50 - d, 50.0]]),
                           np.array([[50 + d, 50.0]]))[0]
    assert exact * 0.995 <= got <= exact * 1.013  # cell rounding of the disc; 32 directions


@pytest.mark.parametrize("goal", [(90.0, 70.0), (60.0, 95.0), (95.0, 12.0)])
def test_geodesic_in_free_space_is_within_the_stated_bound(goal: tuple[float, float]) -> None:
    free = np.ones((201, 201), dtype=bool)
    start = np.array([[3.0, 7.0]])
    got = geodesic_lengths(free, 0.5, 0.5, start, np.array([goal]))[0]
    exact = float(np.linalg.norm(np.array(goal) - start[0]))
    assert exact - 1e-9 <= got <= exact * 1.0131


def test_geodesic_to_an_enclosed_target_is_infinite() -> None:
    free = _disc_free(10.0) | (np.hypot(*(np.mgrid[0:401, 0:401] * 0.25 - 50.0)) < 8.0)
    got = geodesic_lengths(free, 0.25, 0.25, np.array([[10.0, 10.0], [10.0, 10.0]]),
                           np.array([[50.0, 50.0], [90.0, 90.0]]))
    assert got[0] == np.inf and np.isfinite(got[1])


@pytest.mark.parametrize("name", ["train-1", "train-2", "test-1", "test-2", "test-3"])
def test_the_paper_result_is_possible(name: str) -> None:
    """The shortest collision-free paths leave room below the paper's path ratio.

    On a map where they did not, no controller could meet the paper's result; the maps are
    chosen (scripts/design_map.py) so that the optimum uses at most three quarters of the
    paper's detour.
    """
    chk = check_scenario_map(_world(name))
    assert 1.0 < chk.shortest_ratio <= 1.0 + 0.75 * (paper_ratio(name) - 1.0)


def test_shortest_paths_are_skipped_on_maps_too_large_to_search() -> None:
    world = _world("test-1")
    assert math.isnan(check_scenario_map(world, max_cells=1000).shortest_ratio)
