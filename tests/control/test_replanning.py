"""The re-planning guided GFS: shared knowledge over a modelled link, local re-plans, and a
team that gets round a rock its map did not show."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from testbed.control.files import load_controller, replanning_of
from testbed.control.knowledge import Link, TeamKnowledge
from testbed.control.replanning import Replanning, ReplanningGFS
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episode
from testbed.planning.guide import Guidance
from testbed.planning.local import centre_along, dense_poses, fit_pose, plan_between, splice
from testbed.planning.moves import robots
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world
from testbed.terrain.contact import RestSurface, rest_height
from testbed.terrain.elevation import ElevationMap
from testbed.terrain.traversability import TraversabilityMap

from _support import REPO, unmapped

SQUARE = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])


def _maps(n: int = 61, rock: tuple[int, int] | None = (30, 30)) -> tuple:
    prior = np.ones((n, n), dtype=bool)
    truth = prior.copy()
    if rock is not None:
        truth[rock[0] - 2:rock[0] + 3, rock[1] - 2:rock[1] + 3] = False
    make = lambda t: TraversabilityMap(np.where(t, 0.0, 10.0), t, 0.5, 0.5, 3.0, 2)  # noqa: E731
    return make(prior), make(truth)


def test_a_robots_scan_reaches_the_team_only_over_the_link() -> None:
    """A robot 12 m from a rock with an 8 m range learns nothing; at 6 m it senses it, and the
    shared map shows the rock only when the message arrives, delay_steps later."""
    prior, truth = _maps()
    k = TeamKnowledge(prior, truth, 8.0, Link(delay_steps=2), "t")
    far = np.array([[3.0, 15.0]])  # 12 m west of the rock at (15, 15)
    assert k.step(0, far).size == 0 and k.step(1, far).size == 0
    assert k.step(2, far).size == 0 and k.traversable.all()  # delivered: nothing in range
    near = np.array([[9.0, 15.0]])
    assert k.step(3, near).size == 0 and k.step(4, near).size == 0
    assert k.traversable.all()  # sent at 3, not yet arrived
    new = k.step(5, near)
    assert new.size == 25 and not k.traversable[28:33, 28:33].any()
    np.testing.assert_array_equal(k.positions[0], near[0])
    assert k.messages == 4 and k.positions_step == 5


def test_an_unlimited_range_learns_the_whole_ground_at_the_first_delivery() -> None:
    prior, truth = _maps()
    k = TeamKnowledge(prior, truth, math.inf, Link(), "t")
    assert not k.same_as_truth
    assert k.step(0, np.array([[1.0, 1.0]])).size == 0
    assert k.step(1, np.array([[1.0, 1.0]])).size == 25
    np.testing.assert_array_equal(k.traversable, truth.traversable)
    same = TeamKnowledge(truth, truth, math.inf, Link(), "t")
    assert same.same_as_truth


def test_lost_messages_arrive_later_and_the_losses_are_seeded() -> None:
    prior, truth = _maps()
    arrivals = []
    for _ in range(2):
        k = TeamKnowledge(prior, truth, 8.0, Link(loss=0.5, seed=3), "t")
        got = [k.step(s, np.array([[9.0, 15.0]])).size for s in range(12)]
        arrivals.append((got, k.resends))
    assert arrivals[0] == arrivals[1] and arrivals[0][1] > 0
    with pytest.raises(ValueError, match="loss"):
        Link(loss=1.0)
    with pytest.raises(ValueError, match="delay_steps"):
        Link(delay_steps=0)


def test_the_team_pose_is_fitted_to_its_robots_positions() -> None:
    pose = np.array([12.0, -3.0, 2.5])
    pts = robots(pose[None], SQUARE)[0]
    np.testing.assert_allclose(fit_pose(pts, SQUARE), pose, atol=1e-12)
    pts[2] = np.nan  # a robot not heard from yet
    np.testing.assert_allclose(fit_pose(pts, SQUARE), pose, atol=1e-12)


def test_a_local_plan_goes_round_a_new_rock_and_is_spliced_in() -> None:
    _, truth = _maps()
    ground = ElevationMap(np.zeros((61, 61)), 0.5, 0.5)
    old = dense_poses(np.array([[4.0, 15.0, 0.0], [26.0, 15.0, 0.0]]), SQUARE)
    goal_i = int(np.searchsorted(centre_along(old), 18.0))
    new = plan_between(truth, ground, SQUARE, old[0], old[goal_i], 1.0, 8.0)
    assert new is not None
    np.testing.assert_allclose(new[0], old[0]) and np.testing.assert_allclose(new[-1],
                                                                              old[goal_i])
    rock = np.array([15.0, 15.0])
    gap = np.hypot(*(robots(new, SQUARE) - rock).transpose(2, 0, 1)).min()
    assert gap > 1.0 + 1.25  # every robot beyond the threshold of the rock's 2.5 m cells
    whole = splice(old, goal_i, new)
    assert len(whole) == len(new) + len(old) - goal_i - 1
    np.testing.assert_allclose(whole[-1], old[-1])
    assert plan_between(truth, ground, SQUARE, old[0], old[goal_i], 1.0, 0.5) is None


@pytest.fixture
def hidden_rock(hidden_rock_file):
    """The world of `hidden_rock_file` (conftest): a mesa on the way that the prior lacks."""
    return build_world(load_scenario(hidden_rock_file))


def _guided(replanning: Replanning | None):
    ctrl, _ = load_controller(str(REPO / "models" / "controller_guided.json"))
    return type(ctrl)(ctrl.gfs, ctrl.guidance, replanning=replanning)


def test_a_team_that_re_plans_gets_round_a_rock_its_map_lacked(hidden_rock) -> None:
    """On its prior's plan (the straight line) the guided GFS meets the rock; re-planning on
    what its robots sensed, it goes round, and metrics.json records the link and re-plans."""
    assert hidden_rock.tmap.obstacles.any() and not hidden_rock.prior_tmap.obstacles.any()
    blind = episode_metrics(run_episode(hidden_rock, _guided(None), "kinematic"), hidden_rock)
    assert not blind.success and "replans" not in (blind.link or {})  # it never re-plans
    result = run_episode(hidden_rock, _guided(Replanning()), "kinematic")
    m = episode_metrics(result, hidden_rock)
    assert m.success, m.end_note()
    assert m.link["replans"] >= 1 and m.link["delay_steps"] == 1 and m.link["messages"] > 0
    assert m.min_obstacle_distance_m > 1.0


def test_a_re_plans_event_names_the_clearance_its_plan_keeps(hidden_rock) -> None:
    """Each re-plan's event in metrics.json names the clearance its plan was asked to keep:
    the threshold, or with ``clearance_extra_m`` that much more, where the flat map round the
    rock has the room (and the team then keeps it)."""
    for extra, kept in ((0.0, "1.00"), (0.2, "1.20")):
        m = episode_metrics(run_episode(hidden_rock, _guided(Replanning(
            clearance_extra_m=extra)), "kinematic"), hidden_rock)
        events = [e for e in m.link["events"] if "re-planned" in e]
        assert m.success and events, m.end_note()
        assert all(e.endswith(f" poses keeping {kept} m") for e in events), events
    assert m.min_obstacle_distance_m > 1.15


def test_a_robots_command_moves_only_with_what_a_message_carried(hidden_rock) -> None:
    """At a step, changing another robot's position (and so its scan) leaves every other
    robot's command as it was: that robot's news reaches them one step later."""
    from testbed.control.sensing import Sensor
    from testbed.sim.physics import make_backend

    bound = _guided(Replanning()).bind([hidden_rock])
    backend = make_backend("kinematic", [hidden_rock])
    sensor = Sensor([hidden_rock])
    state = backend.reset()
    goals = np.stack([hidden_rock.scenario.team.target])
    for k in range(40):  # drive up to the rock, re-planning on the way
        obs = sensor.observe(state, goals, None, k * 0.1)
        cmd = bound(obs)
        state = backend.step(cmd, np.array([True]))
    obs = sensor.observe(state, goals, None, 4.0)
    moved = copy.deepcopy(obs.position)
    moved[0, 2] += [0.7, -0.4]  # robot 2 elsewhere: its scan differs too
    a, b = copy.deepcopy(bound), copy.deepcopy(bound)
    other = type(obs)(**{**obs.__dict__, "position": moved})
    ca, cb = a(obs), b(other)
    np.testing.assert_array_equal(ca[0, [0, 1, 3]], cb[0, [0, 1, 3]])
    ka, kb = a.teams[0].knowledge, b.teams[0].knowledge
    np.testing.assert_array_equal(ka.positions, kb.positions)  # what the team knows of it
    np.testing.assert_array_equal(ka.known, kb.known)
    assert a.teams[0].replans >= 1  # it had re-planned on the way: the check is not idle
    later = {"time_s": obs.time_s + 0.1}
    a(type(obs)(**{**obs.__dict__, **later}))  # one step later the news has arrived
    b(type(obs)(**{**other.__dict__, **later}))
    assert not np.array_equal(ka.positions, kb.positions)


def test_replanning_settings_are_checked() -> None:
    assert replanning_of({"horizon_m": 20, "link": {"delay_steps": 2}}) == Replanning(
        horizon_m=20, link=Link(delay_steps=2))
    for bad, match in (({"horizon": 1}, "unknown replanning setting"),
                       ({"rejoin_m": -1}, "rejoin_m"), ({"link": {"lag": 1}}, "link"),
                       ({"link": {"loss": 2.0}}, "loss"), ([], "object")):
        with pytest.raises(ValueError, match=match):
            replanning_of(bad)


def test_a_guided_file_with_replanning_loads_and_binds(tmp_path, hidden_rock) -> None:
    import json

    doc = json.loads((REPO / "models" / "controller_guided.json").read_text())
    doc["replanning"] = {"link": {"delay_steps": 3}}
    path = tmp_path / "c.json"
    path.write_text(json.dumps(doc))
    ctrl, _ = load_controller(str(path))
    assert ctrl.replanning == Replanning(link=Link(delay_steps=3))
    assert isinstance(ctrl.bind([hidden_rock]), ReplanningGFS)
    doc["replanning"] = {"horizon_m": "far"}
    path.write_text(json.dumps(doc))
    from testbed.errors import ControllerFileError

    with pytest.raises(ControllerFileError, match="horizon_m"):
        load_controller(str(path))
    assert Guidance().tilt_margin_deg == 0.5


def test_with_hazards_a_sensed_bump_is_kept_clear_of_as_an_obstacle() -> None:
    """A 0.1 m bump that the analysis leaves traversable: with ``hazard_m`` 0.05 the shared
    map marks it (and a re-plan is due), without it only the shared surface learns it."""
    prior, _ = _maps(rock=None)
    truth = prior
    flat = ElevationMap(np.zeros((61, 61)), 0.5, 0.5)
    bumpy = np.zeros((61, 61))
    bumpy[30, 30] = 0.1
    ground = ElevationMap(bumpy, 0.5, 0.5)
    near = np.array([[9.0, 15.0]])
    for hazard, marked in ((0.05, True), (None, False), (0.2, False)):
        k = TeamKnowledge(prior, truth, 8.0, Link(), "t", flat, ground, hazard)
        k.step(0, near)
        new = k.step(1, near)
        assert (new.size == 1) == marked and k.traversable[30, 30] == (not marked)
        assert k.shared_ground().elevation[30, 30] == 0.1 and k.bumps.size == 1


def test_a_teams_episode_does_not_depend_on_its_batch(hidden_rock, write_scenario) -> None:
    """Alone, or beside another team that re-plans at other times, the same episode."""
    other = build_world(load_scenario(write_scenario(unmapped(
        {"shape": "disc", "center": [19.0, 14.5], "radius": 0.6, "height_m": 0.6}))))
    from testbed.episodes.runner import run_episodes

    alone = run_episode(hidden_rock, _guided(Replanning()), "kinematic")
    pair = run_episodes([hidden_rock, other], _guided(Replanning()), "kinematic")
    assert pair[1].link["replans"] >= 1 and alone.link["replans"] >= 1
    np.testing.assert_array_equal(alone.robot_pos, pair[0].robot_pos)


def test_the_re_planners_surface_widens_the_sensed_bumps() -> None:
    """With ``bump_widen_m`` 0.5 a sensed 0.1 m bump on 0.5 m cells is as high on its four
    neighbours too (not the diagonal ones, 0.71 m away); without it the surface is the
    shared one."""
    from types import SimpleNamespace

    prior, _ = _maps(rock=None)
    flat = ElevationMap(np.zeros((61, 61)), 0.5, 0.5)
    bumpy = np.zeros((61, 61))
    bumpy[30, 30] = 0.1
    k = TeamKnowledge(prior, prior, 8.0, Link(), "t", flat, ElevationMap(bumpy, 0.5, 0.5))
    k.step(0, np.array([[15.0, 15.0]]))
    k.step(1, np.array([[15.0, 15.0]]))
    robot = SimpleNamespace(radius_m=0.1)
    team = SimpleNamespace(knowledge=k, world=SimpleNamespace(
        prior_ground=flat, scenario=SimpleNamespace(robot=robot)))
    for widen, cells in ((0.5, 5), (0.0, 1)):
        for feet in (False, True):  # on the feet: the same grid, its heights the feet's
            gfs = SimpleNamespace(rules=Replanning(bump_widen_m=widen),
                                  guidance=Guidance(tilt_on_feet=feet))
            surface = ReplanningGFS._surface(gfs, team)
            z = surface.elevation
            assert (z == 0.1).sum() == cells and z[30, 30] == 0.1 and z[31, 31] == 0.0
            assert isinstance(surface, RestSurface) == feet
            at = np.array([15.25, 15.25])  # half way along a cell's rising diagonal
            grid = ElevationMap(z, 0.5, 0.5)
            assert surface.height_at(at) == (rest_height(grid, at, 0.1) if feet
                                             else grid.height_at(at))
    bump = ElevationMap(bumpy, 0.5, 0.5)  # the feet see the bump's face: twice as high
    assert rest_height(bump, at, 0.1) >= 0.05 == pytest.approx(2 * bump.height_at(at))
    assert replanning_of({"clearance_extra_m": 0.2, "bump_widen_m": 0.5}) == Replanning(
        clearance_extra_m=0.2, bump_widen_m=0.5)


@pytest.fixture
def hidden_wall(write_scenario):
    """The flat 30 m map with a wall right across it between start and target, which its
    prior lacks: there is no way at all."""
    return build_world(load_scenario(write_scenario(unmapped(
        {"shape": "rect", "center": [15.0, 15.0], "size": [1.0, 40.0], "height_m": 1.0}))))


def test_a_team_with_no_way_to_its_goal_halts_short_of_what_blocks_it(hidden_wall) -> None:
    """Sensing the wall as it goes (re-planning round the part it knows, then to the goal),
    the team finds no way round once it knows the wall from edge to edge (not even on the
    finer lattice), and stops itself: the episode ends "halted", well clear of the wall."""
    result = run_episode(hidden_wall, _guided(Replanning()), "kinematic")
    m = episode_metrics(result, hidden_wall)
    assert result.reason == "halted" and not m.success and not m.collided
    assert result.time_s < 20.0 and m.min_obstacle_distance_m > 2.0
    assert any("no way to the goal on the shared map, halted" in e for e in m.link["events"])
    assert np.abs(result.commands[-1]).max() == 0.0  # a halted team's last command: none


def test_a_team_that_cannot_rejoin_its_plan_plans_to_the_goal(hidden_rock, monkeypatch
                                                                ) -> None:
    """Where no stretch rejoins the old plan (here: the planner finds none but to the goal),
    the team plans from where it is to its goal, and still gets there."""
    import testbed.control.replanning as replanning

    real = replanning.plan_between
    goal = np.array([hidden_rock.layout.goal.x, hidden_rock.layout.goal.y])
    calls = []

    def only_to_the_goal(tmap, ground, offsets, start, to, *args):  # noqa: ANN001, ANN202
        calls.append(np.hypot(*(to[:2] - goal)) < 1e-9)
        return real(tmap, ground, offsets, start, to, *args) if calls[-1] else None

    monkeypatch.setattr(replanning, "plan_between", only_to_the_goal)
    result = run_episode(hidden_rock, _guided(Replanning()), "kinematic")
    m = episode_metrics(result, hidden_rock)
    assert m.success, m.end_note()
    assert any(e.endswith("to the goal: re-planned " + e.split()[-5] + " poses keeping 1.00 m")
               for e in m.link["events"])
    assert False in calls and True in calls and m.min_obstacle_distance_m > 1.0


@pytest.mark.parametrize("to_goal", [False, True])
def test_with_whole_map_to_goal_a_team_past_its_windows_plans_to_the_goal(
        hidden_rock, monkeypatch, to_goal: bool) -> None:  # noqa: ANN001
    """Where neither window has a stretch back to the old plan (here: the planner finds none
    on a window), the team rejoins its old plan on the whole map, or with
    ``whole_map_to_goal`` plans on the whole map to its goal instead; either gets there."""
    import testbed.control.replanning as replanning

    real = replanning.plan_between
    goal = np.array([hidden_rock.layout.goal.x, hidden_rock.layout.goal.y])
    calls = []  # (window, to the goal) of every plan asked for

    def no_window(tmap, ground, offsets, start, to, clearance, window, *args):  # noqa: ANN001, ANN202
        calls.append((window, bool(np.hypot(*(to[:2] - goal)) < 1e-9)))
        return None if window > 0 else real(tmap, ground, offsets, start, to, clearance,
                                             window, *args)

    monkeypatch.setattr(replanning, "plan_between", no_window)
    result = run_episode(hidden_rock, _guided(Replanning(whole_map_to_goal=to_goal)),
                         "kinematic")
    m = episode_metrics(result, hidden_rock)
    assert m.success, m.end_note()
    rejoins = [c for c in calls if c[0] == 0 and not c[1]]
    assert (rejoins == []) == to_goal  # a whole-map plan back to the old plan: only without
    assert any("to the goal: re-planned" in e for e in m.link["events"]) == to_goal
    assert m.min_obstacle_distance_m > 1.0


def test_whole_map_to_goal_is_a_flag() -> None:
    assert replanning_of({"whole_map_to_goal": True}) == Replanning(whole_map_to_goal=True)
    with pytest.raises(ValueError, match="whole_map_to_goal' must be true or false"):
        replanning_of({"whole_map_to_goal": 1})
    assert replanning_of({"detour_check_m": None}) == Replanning()
    with pytest.raises(ValueError, match="'detour_check_m' must be a finite number >= 0"):
        replanning_of({"detour_check_m": -1.0})


def _loop_back(team, to: int, out_m: float) -> np.ndarray:  # noqa: ANN001
    """Dense poses from the team's first pose out ``out_m`` to its left and back to its plan's
    pose ``to``: a stretch that goes far round to rejoin."""
    a, b = team.poses[0], team.poses[to]
    side = np.array([-math.sin(a[2]), math.cos(a[2]), 0.0]) * out_m
    legs = [np.linspace(a, a + side, 200), np.linspace(a + side, b + side, 200),
            np.linspace(b + side, b, 200)]
    return np.concatenate(legs)


@pytest.mark.parametrize(("check_m", "shorter"), [(None, False), (5.0, True), (50.0, False)])
def test_a_long_way_back_gives_way_to_a_shorter_plan_to_the_goal(hidden_rock, check_m,
                                                                   shorter) -> None:  # noqa: ANN001
    """A stretch back to the old plan that leaves 20 m more plan than the team had: with
    ``detour_check_m`` under that, the team plans to its goal on the whole map (the prior:
    open, so the straight way) and takes it, being shorter; with none, or one over 20 m, it
    keeps the stretch."""
    bound = _guided(Replanning(detour_check_m=check_m)).bind([hidden_rock])
    team = bound.teams[0]
    new = _loop_back(team, 40, 10.0)
    had = team.along[-1] - team.along[team.place]
    assert centre_along(new)[-1] + team.along[-1] - team.along[40] == pytest.approx(
        had + 20.0, abs=0.01)
    g = bound.guidance

    def way(to, c):  # noqa: ANN001, ANN202 - as the re-plan plans on the whole map
        return plan_between(team.knowledge.shared_map(), hidden_rock.prior_ground,
                            hidden_rock.layout.offsets, team.poses[0].copy(), to, c, 0.0,
                            g.margin_m, g.margin_weight, hidden_rock.scenario.limits.max_tilt_deg,
                            g.spacing_m, g.headings)

    got, goal_i, why = bound._shorter(team, new, 40, "blocked", way, 1.0)
    if shorter:
        assert goal_i == len(team.poses) - 1 and why == "blocked, to the goal, shorter"
        assert np.allclose(got[-1, :2], team.poses[-1, :2])
        assert centre_along(got)[-1] < had + 1.0  # about the straight way
    else:
        assert got is new and goal_i == 40 and why == "blocked"


def test_a_team_that_checks_every_detour_still_gets_round_the_rock(hidden_rock, monkeypatch
                                                                   ) -> None:  # noqa: ANN001
    """``detour_check_m`` 0: every stretch back to the old plan goes through the check, and
    the re-plan takes what it returns (its event says so); the team still gets round."""
    real = ReplanningGFS._shorter

    def marked(self, *args):  # noqa: ANN001, ANN202
        new, goal_i, why = real(self, *args)
        return new, goal_i, why + " [checked]"

    monkeypatch.setattr(ReplanningGFS, "_shorter", marked)
    result = run_episode(hidden_rock, _guided(Replanning(detour_check_m=0.0)), "kinematic")
    m = episode_metrics(result, hidden_rock)
    assert m.success, m.end_note()
    assert any("[checked]: re-planned" in e for e in m.link["events"])
    assert m.min_obstacle_distance_m > 1.0
