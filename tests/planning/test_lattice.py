"""The rigid team's planner: straight where it can, through gaps the team fits, never closer
than the clearance, turning to the goal yaw, deterministic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed.planning.lattice import LatticePlanner
from testbed.planning.moves import robots
from testbed.sim.layout import Pose2D
from testbed.terrain.clearance import ClearanceField
from testbed.terrain.traversability import TraversabilityMap

SQUARE = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]])


def _tmap(trav: np.ndarray) -> TraversabilityMap:
    return TraversabilityMap(np.zeros(trav.shape), trav, 0.5, 0.5, 3.0, 2)


def _wall(gap_cells: int) -> np.ndarray:
    """A 30 m map with a wall at x = 15 m, 1.5 m thick, and a gap centred on y = 15 m."""
    trav = np.ones((61, 61), dtype=bool)
    trav[:, 29:32] = False
    lo = 30 - gap_cells // 2
    trav[lo:lo + gap_cells, 29:32] = True
    return trav


def test_open_ground_is_a_straight_line() -> None:
    planner = LatticePlanner(_tmap(np.ones((61, 61), dtype=bool)), SQUARE, 1.0, spacing_m=1.0,
                             headings=16)
    start, goal = Pose2D(5.3, 5.1, 0.1), Pose2D(24.2, 22.7, 0.1)
    plan = planner.plan(start, goal)
    assert plan is not None
    assert plan.length_m == pytest.approx(4 * math.hypot(24.2 - 5.3, 22.7 - 5.1), rel=1e-12)
    np.testing.assert_allclose(plan.poses[[0, -1]], [[5.3, 5.1, 0.1], [24.2, 22.7, 0.1]])


def test_a_gap_the_team_fits_through_and_one_it_does_not() -> None:
    """A 2 m square keeping 1 m needs 4 m between the cells' edges: 4.5 m passes, 3.5 m
    does not (the way round is walled off)."""
    start, goal = Pose2D(5.0, 15.0, 0.0), Pose2D(25.0, 15.0, math.pi / 2)
    wide = _tmap(_wall(10))  # 10 cells: 4.5 m between the wall cells' edges
    plan = LatticePlanner(wide, SQUARE, 1.0, spacing_m=1.0, headings=16).plan(start, goal)
    assert plan is not None
    _, d = ClearanceField([wide]).query(plan.robot_paths.reshape(1, -1, 2))
    assert d.min() > 1.0 and plan.min_clearance_m == pytest.approx(d.min())
    # every robot ends at its own target: the yaw turns by exactly +90 deg
    np.testing.assert_allclose(plan.robot_paths[-1], goal.apply(SQUARE), atol=1e-12)
    np.testing.assert_allclose(plan.robot_paths[0], start.apply(SQUARE), atol=1e-12)
    narrow = _tmap(_wall(8))  # 3.5 m
    assert LatticePlanner(narrow, SQUARE, 1.0, spacing_m=1.0, headings=16).plan(start, goal) is None


def test_a_detour_costs_what_its_robots_drive() -> None:
    """An off-centre gap: the plan's length is the sum of its sampled robot paths, longer
    than straight, and the same on a second planner (deterministic)."""
    trav = np.ones((61, 61), dtype=bool)
    trav[:, 29:32] = False
    trav[40:52, 29:32] = True  # a gap at y = 20..26 m
    start, goal = Pose2D(5.0, 10.0, 0.0), Pose2D(25.0, 10.0, 0.0)
    plans = [LatticePlanner(_tmap(trav), SQUARE, 1.0, spacing_m=1.0, headings=16).plan(start, goal)
             for _ in range(2)]
    steps = np.diff(plans[0].robot_paths, axis=0)
    assert plans[0].length_m == pytest.approx(np.hypot(steps[..., 0], steps[..., 1]).sum())
    assert plans[0].length_m > 4 * 20.0 * 1.2
    assert plans[0].length_m <= plans[0].lattice_length_m + 1e-9
    np.testing.assert_array_equal(plans[0].poses, plans[1].poses)


def test_no_plan_from_an_invalid_pose() -> None:
    planner = LatticePlanner(_tmap(_wall(10)), SQUARE, 1.0, spacing_m=1.0, headings=16)
    assert planner.plan(Pose2D(15.0, 5.0, 0.0), Pose2D(25.0, 15.0, 0.0)) is None  # in the wall
    assert planner.plan(Pose2D(0.5, 15.0, 0.0), Pose2D(25.0, 15.0, 0.0)) is None  # at the edge


def test_a_soft_margin_is_kept_where_the_map_allows_and_given_up_where_it_must() -> None:
    """Off the gap's centre line a plan at the threshold hugs the gap's edge; with a 0.5 m
    soft band it keeps 1.5 m through a 6.5 m gap, and still passes a 4.5 m one (1.25 m at
    best) rather than finding none."""
    start, goal = Pose2D(5.0, 11.0, 0.0), Pose2D(25.0, 11.0, math.pi / 2)
    wide = _tmap(_wall(14))
    hard = LatticePlanner(wide, SQUARE, 1.0, spacing_m=1.0, headings=16).plan(start, goal)
    soft = LatticePlanner(wide, SQUARE, 1.0, spacing_m=1.0, headings=16, soft_m=0.5).plan(
        start, goal)
    assert hard.min_clearance_m < 1.4
    assert soft.min_clearance_m > 1.5 and soft.soft_m == 0.5 and soft.clearance_m == 1.0
    assert soft.length_m < 1.02 * hard.length_m  # the band's cost is not travel
    assert soft.length_m <= soft.lattice_length_m + 1e-9 < 1.1 * soft.length_m
    narrow = LatticePlanner(_tmap(_wall(10)), SQUARE, 1.0, spacing_m=1.0, headings=16,
                            soft_m=0.5).plan(start, goal)
    assert narrow is not None and 1.2 < narrow.min_clearance_m < 1.5
    np.testing.assert_allclose(narrow.robot_paths[-1], goal.apply(SQUARE), atol=1e-12)


@pytest.mark.parametrize("soft_m", [0.0, 0.5])
def test_every_lattice_move_is_in_the_graph_as_a_move_checked_one_at_a_time(soft_m) -> None:
    """The graph (built in bulk, each move and its reverse checked once) against a plain
    reference: every move from every valid node, interpolated, checked at its quarters with
    `valid` and costed by `moves.move` (times the band's cost), one move at a time. The team
    is lopsided, so that a move and its reverse travel differently."""
    from testbed.planning.lattice import _MOVES, _PIECES
    from testbed.planning.moves import move

    trav = _wall(10)
    trav[8:14, 8:12] = False  # a block, so that turning moves are cut too
    team = np.array([[-1.0, 1.0], [1.6, 1.2], [1.0, -1.0], [-1.0, -0.4]])
    planner = LatticePlanner(_tmap(trav), team, 1.0, spacing_m=1.0, headings=8, soft_m=soft_m)
    graph = planner.graph().tocoo()
    got = {(int(i), int(j)): c for i, j, c in zip(graph.row, graph.col, graph.data, strict=True)}
    nodes = planner._nodes()
    want = {}
    for dx, dy, dh in _MOVES:
        b = nodes + np.array([dx, dy, dh])
        inside = (b[:, 0] >= 0) & (b[:, 0] < planner.nx) & (b[:, 1] >= 0) & (b[:, 1] < planner.ny)
        a, b = nodes[inside], b[inside]
        pa, pb = planner._pose(a), planner._pose(b)  # b's yaw unwrapped: a's plus the turn
        cost, ok = move(pa, pb, team, planner.valid, _PIECES)
        ends = planner.valid(pa) & planner.valid(pb)
        t = np.linspace(0.0, 1.0, _PIECES + 1)[:, None, None]
        depth = planner._depth(planner.lowest(pa[None] + t * (pb - pa)[None])).mean(axis=0)
        cost = cost * (1.0 + planner.soft_weight * depth)
        b[:, 2] %= planner.headings
        keep = ok & ends
        for i, j, c in zip(planner._flat(a)[keep], planner._flat(b)[keep], cost[keep],
                           strict=True):
            want[int(i), int(j)] = c
    assert len(want) > 10_000
    assert got.keys() == want.keys()
    np.testing.assert_allclose([got[k] for k in want], list(want.values()), rtol=1e-12)
    if soft_m:
        assert max(want.values()) > 2 * min(want.values())  # the band's cost is in play


def test_a_gap_the_team_clears_by_a_centimetre_and_a_half_is_found() -> None:
    """A 5.5 m gap and a square team 3.47 m wide keeping 1 m: it clears the gap's sides by
    1.5 cm, less than the raster's bound can tell (it is low by up to 8.8 cm), so the poses
    in the gap are decided on exact values, and the plan is the straight line through it (the
    raster alone finds none: the team cannot turn narrower)."""
    trav = np.ones((61, 61), dtype=bool)
    trav[:, 29:32] = False
    trav[25:36, 29:32] = True  # the gap: y = 12.25 .. 17.75 m between the cells' edges
    half = (5.5 - 2.0) / 2 - 0.015
    team = np.array([[-half, half], [half, half], [half, -half], [-half, -half]])
    planner = LatticePlanner(_tmap(trav), team, 1.0, spacing_m=1.0, headings=16)
    in_gap = np.array([16.0, 15.0, 0.0])  # two robots in the gap
    # the raster alone cannot pass the gap: its bound there is at or below the clearance
    assert planner.field.lower(robots(in_gap, team)).min() <= 1.0
    assert planner.valid(in_gap[None])[0]
    assert planner.lowest(in_gap[None])[0] == pytest.approx(1.015, abs=1e-9)
    plan = planner.plan(Pose2D(5.0, 15.0, 0.0), Pose2D(25.0, 15.0, 0.0))
    assert plan is not None
    assert plan.length_m == pytest.approx(4 * 20.0, rel=1e-9)
    assert 1.0 < plan.min_clearance_m == pytest.approx(1.015, abs=1e-9)
    # a millimetre less room than the clearance: no plan
    team *= (half + 0.016) / half
    assert LatticePlanner(_tmap(trav), team, 1.0, spacing_m=1.0, headings=16).plan(
        Pose2D(5.0, 15.0, 0.0), Pose2D(25.0, 15.0, 0.0)) is None


def test_a_map_too_large_to_plan_on_is_refused_in_one_line() -> None:
    """A km-scale DEM (a MOLA window of 141 m x 463 m cells) would need a raster of 10^10
    points: the planner says so instead of running out of memory."""
    from testbed.errors import RunError
    from testbed.planning.raster import MAX_POINTS

    big = TraversabilityMap(np.zeros((120, 120)), np.ones((120, 120), bool), 140.5, 463.0,
                            3.0, 2)
    with pytest.raises(RunError, match="plan on a smaller map or window"):
        LatticePlanner(big, SQUARE, 1.0)
    small = LatticePlanner(_tmap(np.ones((40, 40), bool)), SQUARE, 1.0)  # 20 m, 0.125 m apart
    assert small.field.safe.size == (161 + 2) ** 2 < MAX_POINTS  # 161 points, 2 of border
