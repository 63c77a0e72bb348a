"""The planner-guided GFS: look-ahead targets on each robot's own path, decentralized."""

from __future__ import annotations

import numpy as np

from testbed.control.files import load_controller, reactive_controller_path
from testbed.control.guided import GuidedGFS, RobotPaths
from testbed.control.sensing import Observation
from testbed.episodes.metrics import episode_metrics
from testbed.episodes.runner import run_episode
from testbed.planning.lattice import LatticePlanner
from testbed.scenario.load import load_scenario
from testbed.sim.world import build_world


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


def test_guidance_takes_the_team_through_a_gap(write_scenario, flat_doc, tmp_path) -> None:  # noqa: ANN001
    """A wall between start and target with a gap off the straight line: guided along a plan
    that keeps the clearance the GFS was trained for (threshold + 0.5 m), the shipped GFS
    gets through without a collision."""
    trav = np.zeros((61, 61))
    trav[:, 29:32] = 3.0
    trav[40:58, 29:32] = 0.0  # a gap at y = 20..29 m
    np.save(tmp_path / "wall.npy", trav)
    flat_doc["terrain"] = {"source": "file", "path": "wall.npy", "resolution_m": 0.5}
    flat_doc["team"] = {"initial": [[4, 9], [6, 9], [6, 7], [4, 7]],
                        "target": [[24, 9], [26, 9], [26, 7], [24, 7]]}
    flat_doc["limits"]["max_time_s"] = 120
    world = build_world(load_scenario(write_scenario(flat_doc)))
    plan = LatticePlanner(world.tmap, world.layout.offsets, 1.5, spacing_m=1.0,
                          headings=16).plan(world.layout.start, world.layout.goal)
    assert plan is not None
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
    assert "lookahead_clearance_m" not in doc["guidance"]
    assert load_controller(str(shipped))[0].guidance.lookahead_clearance_m == 0
    doc["guidance"]["lookahead_clearance_m"] = 2.5
    path = tmp_path / "c.json"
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
    for lookahead, clearance in ((0.7, 0.0), (4.0, 0.0), (9.0, 0.0), (4.0, 2.0)):
        ctrl = GuidedGFS(_reactive(), paths, lookahead_m=lookahead,
                         lookahead_clearance_m=clearance)
        ref = _LoopReference(paths, lookahead, ctrl.relocate_m, clearance)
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
