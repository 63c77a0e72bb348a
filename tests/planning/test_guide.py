"""The guided team's plan: its margin where it can, the threshold where it must, straight
lines last."""

from __future__ import annotations

import numpy as np
import pytest

from testbed.planning.guide import Guidance, guide_plan, guide_points
from testbed.planning.lattice import LatticePlanner
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world


def _world(write_scenario, flat_doc, tmp_path, wall_to_y: int | None, name: str):  # noqa: ANN001, ANN202
    """A 30 m flat map with a wall at x = 14.5..15.5 m from y = 0 up to row ``wall_to_y``
    (none: open), the team from x = 5 to x = 25."""
    elev = np.zeros((61, 61))
    if wall_to_y is not None:
        elev[:wall_to_y, 29:32] = 3.0
    np.save(tmp_path / f"{name}.npy", elev)
    flat_doc["terrain"] = {"source": "file", "path": f"{name}.npy", "resolution_m": 0.5}
    flat_doc["team"] = {"initial": [[4, 9], [6, 9], [6, 7], [4, 7]],
                        "target": [[24, 9], [26, 9], [26, 7], [24, 7]]}
    return build_world(load_scenario(write_scenario(flat_doc, f"{name}.toml")))


def _plans(world, clearance: float):  # noqa: ANN001, ANN202
    return LatticePlanner(world.tmap, world.layout.offsets, clearance).plan(
        world.layout.start, world.layout.goal)


def test_the_plan_keeps_the_margin_where_it_can(write_scenario, flat_doc, tmp_path) -> None:  # noqa: ANN001
    world = _world(write_scenario, flat_doc, tmp_path, 45, "gap")
    plan = guide_plan(world, Guidance(margin_m=0.5))
    assert plan is not None and plan.soft_m == 0.5
    assert plan.min_clearance_m > 1.5
    hard = _plans(world, 1.5)  # the plan that must keep the margin: the same way round
    assert plan.length_m == pytest.approx(hard.length_m, rel=0.01)
    assert guide_plan(world, Guidance(margin_m=0.5)) is plan  # planned once per world
    assert guide_plan(world, Guidance(margin_m=0.0)).min_clearance_m < 1.4  # no band: hugs


def test_where_the_margin_cannot_be_kept_the_plan_still_keeps_the_threshold(
        write_scenario, flat_doc, tmp_path) -> None:  # noqa: ANN001
    # open map: a robot starts 4 m from the map's edge, so no plan keeps 1 + 4 m
    open_world = _world(write_scenario, flat_doc, tmp_path, None, "open")
    assert _plans(open_world, 5.0) is None
    plan = guide_plan(open_world, Guidance(margin_m=4.0))
    assert plan is not None and plan.clearance_m == 1.0 and plan.min_clearance_m > 3.9
    # over the wall's end no plan keeps 1 + 8 m or 1 + 4 m: it keeps the threshold
    gap = _world(write_scenario, flat_doc, tmp_path, 45, "gap")
    assert _plans(gap, 9.0) is None and _plans(gap, 5.0) is None
    plan = guide_plan(gap, Guidance(margin_m=8.0))
    assert plan is not None and plan.clearance_m == gap.scenario.limits.collision_threshold_m
    assert plan.min_clearance_m > 1.0


def test_without_any_plan_each_robot_drives_its_straight_line(
        write_scenario, flat_doc, tmp_path) -> None:  # noqa: ANN001
    world = _world(write_scenario, flat_doc, tmp_path, 61, "closed")  # a wall across the map
    assert guide_plan(world, Guidance()) is None
    pts = guide_points(world, Guidance())
    np.testing.assert_array_equal(pts, np.stack([world.start_positions(),
                                                 world.scenario.team.target]))
    # with the heed rule, FIS2 still heeds every obstacle on those straight lines
    from testbed.control.files import load_controller, reactive_controller_path
    from testbed.control.guided import GuidedController

    gfs = load_controller(str(reactive_controller_path()))[0]
    bound = GuidedController(gfs, Guidance(heed_below_plan_m=0.05)).bind([world])
    assert bound.paths[0].clearance is not None and np.isinf(bound.paths[0].clearance).all()
    assert np.hypot(*np.diff(pts, axis=0).T).sum() == pytest.approx(4 * 20.0)


@pytest.mark.parametrize("bad", [{"margin_m": -1}, {"lookahead_m": 0}, {"headings": 2.5},
                                 {"spacing_m": float("nan")}, {"speed": 1}])
def test_bad_guidance_is_named(bad: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        Guidance.from_dict(bad)


def test_guidance_weighs_the_tilt_by_default_and_a_file_without_the_key_does_too() -> None:
    assert Guidance.from_dict({}).tilt_margin_deg == 0.5 == Guidance().tilt_margin_deg
    off = Guidance.from_dict({"tilt_margin_deg": None})
    assert off.tilt_margin_deg is None and Guidance.from_dict(off.to_dict()) == off
    for bad in ({"tilt_margin_deg": 0.0}, {"tilt_weight": -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            Guidance.from_dict(bad)


def test_the_guided_plan_records_the_tilt_it_weighed(write_scenario, flat_doc, tmp_path) -> None:  # noqa: ANN001
    """The planner's tilt itself is tested in test_tilt; here guide_plan hands it the world's
    ground and limit (or none), and records the plan's tilt on flat ground (0 deg)."""
    world = _world(write_scenario, flat_doc, tmp_path, 45, "gap")
    aware = guide_plan(world, Guidance())
    blind = guide_plan(world, Guidance(tilt_margin_deg=None))
    assert aware.tilt_limit_deg == world.scenario.limits.max_tilt_deg
    assert np.isnan(blind.tilt_limit_deg)
    assert aware.max_tilt_deg == blind.max_tilt_deg == 0.0
    np.testing.assert_array_equal(aware.poses, blind.poses)  # flat: the tilt costs nothing


def test_tilt_on_feet_is_a_flag_off_by_default_and_reaches_the_planner(
        write_scenario, flat_doc, tmp_path) -> None:  # noqa: ANN001
    """With ``tilt_on_feet`` the planner weighs the tilt on the feet's rest heights (of the
    scenario's robot radius), a stored plan's key differs, and a crop of the surface keeps
    its kind; a file without the key plans as before."""
    from testbed.planning.guide import plan_settings, world_planner
    from testbed.planning.local import crop
    from testbed.terrain.contact import RestSurface

    assert Guidance.from_dict({}).tilt_on_feet is False
    with pytest.raises(ValueError, match="tilt_on_feet"):
        Guidance.from_dict({"tilt_on_feet": 1})
    on = Guidance.from_dict({"tilt_on_feet": True})
    assert Guidance.from_dict(on.to_dict()) == on
    world = _world(write_scenario, flat_doc, tmp_path, 45, "gap")
    feet = world_planner(world, 1.0, on_feet=True).elevation
    assert isinstance(feet, RestSurface)
    assert feet.radius_m == world.scenario.robot.radius_m > 0
    assert not isinstance(world_planner(world, 1.0).elevation, RestSurface)
    base = plan_settings(world, 1.0, 1.0, 32, 0.5, 10.0, 0.5, 10.0)
    assert plan_settings(world, 1.0, 1.0, 32, 0.5, 10.0, 0.5, 10.0, True) == (
        *base, world.scenario.robot.radius_m)
    _, surface, _ = crop(world.tmap, feet, np.array([2.0, 2.0]), np.array([9.0, 9.0]))
    assert isinstance(surface, RestSurface) and surface.radius_m == feet.radius_m
    np.testing.assert_array_equal(surface.elevation, world.ground.elevation[4:19, 4:19])
    # flat ground: the feet rest on it, so the plan is the same
    np.testing.assert_array_equal(guide_plan(world, on).poses, guide_plan(world, Guidance()).poses)
