"""The planner-guided GFS: look-ahead targets on each robot's own path, decentralized."""

from __future__ import annotations

import numpy as np

from testbed.control.files import load_controller, reactive_controller_path
from testbed.control.guided import GuidedGFS, RobotPaths
from testbed.control.sensing import Observation
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episode
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world

from _support import plain_clearance


def _reactive():
    """The shipped reactive GFS (the genome these tests steer)."""
    return load_controller(str(reactive_controller_path()))[0]


def _line_paths(n: int = 2) -> RobotPaths:
    """Robot i drives along y = 10 i from x = 0 to x = 20, sampled every 0.5 m."""
    x = np.arange(41) * 0.5
    pts = np.stack([np.stack([x, np.full_like(x, 10.0 * i)], axis=-1) for i in range(n)],
                   axis=1)
    return RobotPaths.of(pts)


def _obs(pos: np.ndarray) -> Observation:
    n = pos.shape[0]
    z = np.zeros((1, n))
    return Observation(position=pos[None], velocity=np.zeros((1, n, 2)), heading=z,
                       target=pos[None], target_distance=z, target_angle=z,
                       obstacle=pos[None], obstacle_distance=np.full((1, n), 50.0),
                       obstacle_angle=z, cell_distance=np.full((1, n), 50.0),
                       episode=np.zeros(1, dtype=int), time_s=np.zeros(1))


def test_targets_lead_by_the_look_ahead_and_end_at_the_path_end() -> None:
    ctrl = GuidedGFS(_reactive(), [_line_paths()], lookahead_m=4.0)
    tgt = ctrl.targets(_obs(np.array([[3.1, 0.4], [1.0, 10.0]])))
    np.testing.assert_allclose(tgt[0], [[7.0, 0.0], [5.0, 10.0]])
    tgt = ctrl.targets(_obs(np.array([[18.0, 0.0], [19.0, 10.0]])))
    np.testing.assert_allclose(tgt[0], [[20.0, 0.0], [20.0, 10.0]])  # the real targets


def test_progress_never_goes_back_and_a_lost_robot_finds_its_place() -> None:
    ctrl = GuidedGFS(_reactive(), [_line_paths(1)], lookahead_m=2.0)
    ctrl.targets(_obs(np.array([[10.0, 0.0]])))
    # a step back, still near its place: progress holds
    assert ctrl.targets(_obs(np.array([[8.5, 0.5]])))[0, 0, 0] == 12.0
    # pushed 5 m off its path: it relocates on the whole path
    assert ctrl.targets(_obs(np.array([[4.0, 5.0]])))[0, 0, 0] == 6.0


def test_each_robot_uses_only_its_own_path_and_position() -> None:
    paths = _line_paths()
    ctrl_a = GuidedGFS(_reactive(), [paths])
    moved = paths.points.copy()
    moved[:, 1, 1] += 3.0  # robot 2's path elsewhere
    ctrl_b = GuidedGFS(_reactive(), [RobotPaths.of(moved)])
    pos = np.array([[2.0, 0.0], [2.0, 11.0]])
    a, b = ctrl_a(_obs(pos)), ctrl_b(_obs(pos))
    np.testing.assert_array_equal(a[0, 0], b[0, 0])
    assert not np.array_equal(a[0, 1], b[0, 1])


def test_on_the_way_in_a_robot_heeds_only_an_obstacle_nearer_than_its_target() -> None:
    """Robots 1-3 are on their way in (their targets are their paths' ends, 1, 1 and 3 m
    away), robot 4 is not (its target is 4 m ahead of it on its path). Robots 1 and 3 sense
    an obstacle 2 m away, robot 2 one 0.5 m away, robot 4 one 6 m away. Robots 2, 3 and 4
    heed theirs (robot 4 though it is farther than its target), robot 1 drives as if there
    were none."""
    seen = []

    class Spy:
        def __call__(self, obs: Observation, heed: np.ndarray | None = None) -> np.ndarray:
            seen.append(heed)
            return gfs(obs, heed=heed)

    gfs = _reactive()
    paths = _line_paths(4)
    pos = np.array([[19.0, 0.0], [19.0, 10.0], [17.0, 20.0], [2.0, 30.0]])
    obs = _obs(pos)
    sensed = Observation(**{**obs.__dict__,
                            "obstacle_distance": np.array([[2.0, 0.5, 2.0, 6.0]]),
                            "obstacle_angle": np.full((1, 4), 0.3)})
    cmd = GuidedGFS(Spy(), [paths], lookahead_m=4.0)(sensed)  # type: ignore[arg-type]
    np.testing.assert_array_equal(seen[0], [[False, True, True, True]])
    clear = GuidedGFS(gfs, [paths], lookahead_m=4.0)(obs)
    np.testing.assert_array_equal(cmd[0, 0], clear[0, 0])
    assert not np.allclose(cmd[0, 1], clear[0, 1]) and not np.allclose(cmd[0, 2], clear[0, 2])


def test_with_heed_below_plan_a_robot_ignores_an_obstacle_its_path_already_passes() -> None:
    """Robot i's path keeps 1.5 m at every sample; with a slack of 0.1 m, robots sensing
    their obstacle 1.45 m and 2.0 m away ignore it (their plan passes it), one at 1.35 m
    heeds it (it has drifted towards it), and one on its way in keeps the way-in rule: it
    heeds an obstacle 2.0 m away, nearer than its target 3 m away, whatever its path keeps.
    Without the setting all four heed theirs; paths without their clearance are refused."""
    import pytest

    seen = []

    class Spy:
        def __call__(self, obs: Observation, heed: np.ndarray | None = None) -> np.ndarray:
            seen.append(heed)
            return np.zeros(obs.position.shape)

    line = _line_paths(4)
    paths = RobotPaths(line.points, line.along, np.full(line.along.shape, 1.5))
    pos = np.array([[3.0, 0.0], [3.0, 10.0], [3.0, 20.0], [17.0, 30.0]])
    sensed = Observation(**{**_obs(pos).__dict__,
                            "obstacle_distance": np.array([[1.45, 2.0, 1.35, 2.0]])})
    GuidedGFS(Spy(), [paths], heed_below_plan_m=0.1)(sensed)  # type: ignore[arg-type]
    GuidedGFS(Spy(), [paths])(sensed)  # type: ignore[arg-type]
    np.testing.assert_array_equal(seen[0], [[False, False, True, True]])
    np.testing.assert_array_equal(seen[1], [[True, True, True, True]])
    with pytest.raises(ValueError, match="clearance"):
        GuidedGFS(Spy(), [line], heed_below_plan_m=0.1)  # type: ignore[arg-type]


def test_a_paths_clearance_is_the_sensed_distance_and_without_a_plan_infinite(
        write_scenario, flat_doc, tmp_path) -> None:  # noqa: ANN001
    """On a map with a ridge across it, a sample's clearance is its exact distance to the
    nearest obstacle cell or the map's edge (a plain cell-by-cell reference); a world without
    a plan gets +inf, so FIS2 heeds every obstacle on its straight lines."""
    from testbed.control.guided import heeding

    trav = np.zeros((61, 61))
    trav[:, 30] = 3.0
    np.save(tmp_path / "col.npy", trav)
    flat_doc["terrain"] = {"source": "file", "path": "col.npy", "resolution_m": 0.5}
    world = build_world(load_scenario(write_scenario(flat_doc)))
    assert (~world.tmap.traversable).any()
    x = np.array([2.0, 8.0, 12.3, 13.1, 17.5, 25.0])
    pts = np.stack([np.column_stack([x, np.full(6, 12.2)]),
                    np.column_stack([x, np.full(6, 29.0)])], axis=1)
    got = heeding(RobotPaths.of(pts), world, planned=True).clearance
    want = plain_clearance(world.tmap, pts).reshape(pts.shape[:2])
    np.testing.assert_allclose(got, want, atol=1e-9)
    assert len(np.unique(np.round(got, 6))) > 4
    assert np.isinf(heeding(RobotPaths.of(pts), world, planned=False).clearance).all()


def test_guidance_takes_the_team_through_a_gap(gap_world) -> None:  # noqa: ANN001
    """A wall between start and target with a gap off the straight line: guided along a plan
    that keeps the margin the GFS was trained for (0.5 m beyond the threshold, where the map
    allows), the shipped GFS gets through without a collision."""
    world, plan = gap_world([[24, 9], [26, 9], [26, 7], [24, 7]])
    guided = GuidedGFS(_reactive(), [RobotPaths.of(plan.robot_paths)])
    m = episode_metrics(run_episode(world, guided, "kinematic"), world)
    assert m.success and m.min_obstacle_distance_m > 1.0, m.reason


def test_near_an_obstacle_the_look_ahead_shrinks_in_proportion() -> None:
    """With lookahead_clearance_m = 2, a robot sensing its obstacle 1 m away looks 2 m ahead
    (4 m x 1/2), one 0.5 m away 1 m ahead, one 3 m away the whole 4 m; without it, all 4 m."""
    paths = _line_paths(3)
    pos = np.array([[3.0, 0.0], [3.0, 10.0], [3.0, 20.0]])
    sensed = Observation(**{**_obs(pos).__dict__,
                            "obstacle_distance": np.array([[1.0, 0.5, 3.0]])})
    near = GuidedGFS(_reactive(), [paths], lookahead_m=4.0, lookahead_clearance_m=2.0)
    np.testing.assert_allclose(near.targets(sensed)[0, :, 0], [5.0, 4.0, 7.0])
    fixed = GuidedGFS(_reactive(), [paths], lookahead_m=4.0)
    np.testing.assert_allclose(fixed.targets(sensed)[0, :, 0], [7.0, 7.0, 7.0])


def test_a_guided_controller_file_steers_with_its_look_ahead_rule(tmp_path) -> None:  # noqa: ANN001
    """The rule travels in the file's guidance and reaches the bound controller; a file
    without it (every file before it) keeps the fixed look-ahead."""
    import json

    from testbed._repo import models_dir, scenarios_dir
    from testbed.control.files import GUIDED_FILE

    shipped = models_dir() / GUIDED_FILE
    doc = json.loads(shipped.read_text())
    del doc["guidance"]["lookahead_clearance_m"]
    path = tmp_path / "c.json"
    path.write_text(json.dumps(doc))
    assert load_controller(str(path))[0].guidance.lookahead_clearance_m == 0
    doc["guidance"]["lookahead_clearance_m"] = 2.5
    path.write_text(json.dumps(doc))
    ctrl = load_controller(str(path))[0]
    world = build_world(load_scenario(scenarios_dir() / "train-1.toml"))
    assert ctrl.bind([world]).lookahead_clearance_m == 2.5


class _LoopReference:
    """The look-ups written plainly, one robot at a time (the first implementation)."""

    def __init__(self, paths: list[RobotPaths], lookahead_m: float, relocate_m: float,
                 clearance_m: float = 0.0) -> None:
        self.paths, self.lookahead_m, self.relocate_m = paths, lookahead_m, relocate_m
        self.clearance_m = clearance_m
        self.place: dict[int, np.ndarray] = {}

    def targets(self, episode: np.ndarray, position: np.ndarray,
                obstacle_distance: np.ndarray | None = None) -> np.ndarray:
        from testbed.control.guided import _WINDOW_M

        out = np.empty(position.shape)
        for row, e in enumerate(episode):
            path = self.paths[int(e)]
            place = self.place.setdefault(int(e), np.zeros(path.points.shape[1], dtype=int))
            for i in range(path.points.shape[1]):
                along = path.along[:, i]
                at = place[i]
                end = int(np.searchsorted(along, along[at] + _WINDOW_M, side="right"))
                pts = path.points[at:end, i]
                gap = np.hypot(pts[:, 0] - position[row, i, 0], pts[:, 1] - position[row, i, 1])
                j = int(gap.argmin())
                if gap[j] <= self.relocate_m:
                    place[i] = at + j
                else:
                    whole = np.hypot(path.points[:, i, 0] - position[row, i, 0],
                                     path.points[:, i, 1] - position[row, i, 1])
                    place[i] = int(whole.argmin())
                reach = self.lookahead_m
                if self.clearance_m > 0 and obstacle_distance is not None:
                    reach *= min(1.0, float(obstacle_distance[row, i]) / self.clearance_m)
                goal = along[place[i]] + reach
                k = min(int(np.searchsorted(along, goal)), len(along) - 1)
                out[row, i] = path.points[k, i]
        return out


def _wiggly(rng: np.random.Generator, m: int, n: int) -> RobotPaths:
    """Random robot paths with uneven steps, repeated samples and turns back."""
    steps = rng.normal(0.3, 0.25, size=(m - 1, n, 2)) * rng.integers(0, 2, size=(m - 1, n, 1))
    return RobotPaths.of(np.concatenate([np.zeros((1, n, 2)), np.cumsum(steps, axis=0)]))


def test_batched_look_ups_equal_the_plain_loop_exactly() -> None:
    rng = np.random.default_rng(3)
    paths = [_wiggly(rng, m, 4) for m in (120, 40, 300)]
    for lookahead, clearance, on_plan in ((0.7, 0.0, False), (4.0, 0.0, False),
                                          (9.0, 0.0, False), (4.0, 2.0, False),
                                          (4.0, 0.0, True), (9.0, 2.0, True)):
        ctrl = GuidedGFS(_reactive(), paths, lookahead_m=lookahead,
                         lookahead_clearance_m=clearance, lookahead_on_plan=on_plan)
        ref = _LoopReference([RobotPaths(p.points, p.plan_along()) for p in paths]
                             if on_plan else paths, lookahead, ctrl.relocate_m, clearance)
        pos = np.zeros((3, 4, 2))
        for step in range(200):
            live = np.flatnonzero(rng.random(3) < 0.8) if step % 7 else np.arange(3)
            pos += rng.normal(0.15, 0.6, size=pos.shape)
            if step % 50 == 25:
                pos[0, 2] += 8.0  # a robot pushed far off its path: it relocates
            z = np.zeros((live.size, 4))
            sensed = rng.uniform(0.0, 3.0, size=z.shape)
            obs = Observation(position=pos[live], velocity=np.zeros((live.size, 4, 2)),
                              heading=z, target=pos[live], target_distance=z,
                              target_angle=z, obstacle=pos[live],
                              obstacle_distance=sensed, obstacle_angle=z,
                              cell_distance=sensed, episode=live,
                              time_s=np.zeros(live.size))
            np.testing.assert_array_equal(ctrl.targets(obs),
                                          ref.targets(live, pos[live], sensed))


def test_on_the_plan_the_look_ahead_is_the_farthest_robots_and_every_robots_alike() -> None:
    """The team turns about robot 0 (which stays put) and then drives on: along the plan,
    every robot's distance is robot 2's (the farthest from the pivot), so robots at the same
    place aim at the same pose; along its own path robot 0 would aim past the turn."""
    yaw = np.linspace(0.0, np.pi / 2, 9)
    offsets = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    turn = np.stack([[[np.cos(a) * x - np.sin(a) * y, np.sin(a) * x + np.cos(a) * y]
                      for x, y in offsets] for a in yaw])
    drive = turn[-1] + np.arange(1, 11)[:, None, None] * np.array([0.0, 1.0])
    paths = RobotPaths.of(np.concatenate([turn, drive]))
    shared = paths.plan_along()
    arc = 2.0 * 2 * np.sin(np.pi / 32)  # robot 2's chord per step of the turn
    np.testing.assert_allclose(shared[:9, 0], np.arange(9) * arc)
    np.testing.assert_allclose(shared[9:, 0], 8 * arc + np.arange(1, 11))
    assert (shared == shared[:, :1]).all()
    np.testing.assert_allclose(paths.along[:, 2], shared[:, 2])  # the farthest robot's own
    on_plan = GuidedGFS(_reactive(), [paths], lookahead_m=2.0, lookahead_on_plan=True)
    own = GuidedGFS(_reactive(), [paths], lookahead_m=2.0)
    start = _obs(turn[0])
    k = int(np.searchsorted(shared[:, 0], 2.0))  # the first sample 2 m along the plan
    np.testing.assert_allclose(on_plan.targets(start)[0], paths.points[k])
    np.testing.assert_allclose(own.targets(start)[0, 0], paths.points[10, 0])  # past the turn


def test_a_sensing_fault_on_the_target_reaches_the_look_ahead_target() -> None:
    """A fault's error on the target channel (testbed.episodes.faults) is added to the
    distance and angle of each robot's own look-ahead target, robot by robot."""
    seen = []

    class Spy:
        def __call__(self, obs: Observation, heed: np.ndarray | None = None) -> np.ndarray:
            seen.append(obs)
            return np.zeros(obs.position.shape)

    pos = np.array([[3.0, 0.5], [1.0, 10.0]])
    GuidedGFS(Spy(), [_line_paths()], lookahead_m=4.0)(_obs(pos))  # type: ignore[arg-type]
    error = np.array([[[0.5, 0.1], [-0.2, -3.1]]])
    GuidedGFS(Spy(), [_line_paths()], lookahead_m=4.0)(  # type: ignore[arg-type]
        Observation(**{**_obs(pos).__dict__, "target_error": error}))
    clean, noisy = seen
    np.testing.assert_allclose(noisy.target_distance, clean.target_distance + error[..., 0])
    turned = np.angle(np.exp(1j * (clean.target_angle + error[..., 1])))
    np.testing.assert_allclose(noisy.target_angle, turned, atol=1e-12)
    assert abs(turned[0, 1]) < np.pi  # wrapped


def _segment_distance(p: np.ndarray, line: np.ndarray) -> float:
    """The exact distance from a point to a polyline, one segment at a time."""
    best = float(np.hypot(*(p - line[0])))
    for a, b in zip(line[:-1], line[1:], strict=True):
        ab = b - a
        u = 0.0 if not ab.any() else float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0, 1))
        best = min(best, float(np.hypot(*(p - (a + u * ab)))))
    return best


def test_the_distance_from_a_robots_own_path_agrees_with_the_exact_one() -> None:
    from testbed.control.guided import DENSE_M

    rng = np.random.default_rng(8)
    path = _wiggly(rng, 60, 3)
    lo, hi = path.points.reshape(-1, 2).min(0) - 2, path.points.reshape(-1, 2).max(0) + 2
    pos = rng.uniform(lo, hi, size=(40, 3, 2))
    pos[:5] = path.points[[0, 7, 20, 33, -1]] + rng.normal(0, 0.01, size=(5, 3, 2))  # on it
    got = path.off_path(pos)
    assert got.shape == (40, 3)
    exact = np.array([[_segment_distance(pos[t, i], path.points[:, i]) for i in range(3)]
                      for t in range(40)])
    # never nearer than the exact distance to its own path (its points lie on that path; to
    # another robot's path it would be nearer), and at most half a step of its sampling farther
    assert np.all(got >= exact - 1e-9) and np.all(got <= exact + DENSE_M / 2 + 1e-9)
    one = RobotPaths.of(np.zeros((1, 1, 2)))  # a path of one point: the distance to it
    np.testing.assert_allclose(one.off_path(np.array([[[3.0, 4.0]]])), [[5.0]])
