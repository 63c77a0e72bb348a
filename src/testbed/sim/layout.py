"""Where the robots sit on the object, and the object's start and goal poses (planar, rigid)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from testbed.errors import ScenarioError
from testbed.scenario.spec import Scenario

VERTEX_TOL_M = 0.02  # how far a listed position may be from the object's vertex [m]
_MAX_MATCHINGS = 50_000  # robot-to-vertex matchings tried at most (8 on 8 is 40,320)


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: centre (x, y) in [m] and yaw in [rad]."""

    x: float
    y: float
    yaw: float

    def apply(self, body_xy: np.ndarray) -> np.ndarray:
        """World coordinates of body-frame points (..., 2)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        rot = np.array([[c, -s], [s, c]])
        return body_xy @ rot.T + np.array([self.x, self.y])


@dataclass(frozen=True)
class Layout:
    """Where each robot sits on the object, and the object's start and goal poses.

    Attributes:
        offsets: (N, 2) robot positions in the object frame in [m] (the object's vertices,
            or the scenario's attach points).
        start: Object pose at the start.
        goal: Object pose at the goal.
        start_residual_m: Largest distance between a listed start and its place, in [m].
        goal_residual_m: Largest distance between a listed target and its place, in [m].
    """

    offsets: np.ndarray = field(repr=False)
    start: Pose2D
    goal: Pose2D
    start_residual_m: float
    goal_residual_m: float


def _fit_pose(body: np.ndarray, world: np.ndarray) -> tuple[Pose2D, float]:
    """Least-squares rigid planar transform body -> world (2-D Kabsch) and its max residual."""
    bm, wm = body.mean(axis=0), world.mean(axis=0)
    h = (body - bm).T @ (world - wm)
    yaw = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    centre = wm - rot @ bm
    pose = Pose2D(float(centre[0]), float(centre[1]), yaw)
    return pose, float(np.max(np.linalg.norm(pose.apply(body) - world, axis=1)))


def box_corners(size_m: tuple[float, ...]) -> np.ndarray:
    """(4, 2) plan-view corners of a box of the given size in its own frame in [m], in the
    robot order of the paper's tables (front left, front right, back right, back left)."""
    hx, hy = size_m[0] / 2, size_m[1] / 2
    return np.array([[-hx, hy], [hx, hy], [hx, -hy], [-hx, -hy]])


def object_vertices(scenario: Scenario) -> np.ndarray:
    """(K, 2) plan-view vertices of the scenario's object in its own frame in [m]: a prism's
    footprint (counter-clockwise), or the box's 4 corners (`box_corners`)."""
    if scenario.object.vertices:
        return np.array(scenario.object.vertices, dtype=float)
    return box_corners(scenario.object.size_m)


def _object_name(scenario: Scenario) -> str:
    """The object in words, for messages: "2x2 m" or "5-vertex prism"."""
    if scenario.object.vertices:
        return f"{len(scenario.object.vertices)}-vertex prism"
    return "x".join(f"{v:g}" for v in scenario.object.size_m[:2]) + " m"


def on_footprint(scenario: Scenario, points: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """(P,) whether (P, 2) points in the object's frame lie on its footprint (a convex
    polygon: inside or on every edge)."""
    verts = object_vertices(scenario)
    if not scenario.object.vertices:  # box_corners go clockwise
        verts = verts[::-1]
    edge = np.roll(verts, -1, axis=0) - verts  # (K, 2)
    rel = points[:, None, :] - verts[None]  # (P, K, 2)
    cross = edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]
    return (cross >= -tol * np.hypot(edge[:, 0], edge[:, 1])[None]).all(axis=1)


def build_layout(scenario: Scenario) -> Layout:
    """Match the listed robot positions to the object's vertices (or, with ``[team].attach``,
    to those attach points, in order: `_attached_layout`).

    Every injective assignment of robots to vertices is tried; the one whose rigid fit to the
    start positions has the smallest residual wins, and must fit both the start and the target
    positions to within 2 cm.

    Raises:
        ScenarioError: If the robots are not on distinct vertices of the declared object, at
            the start or (in the same order) at the target.
    """
    if scenario.team.attach is not None:
        return _attached_layout(scenario)
    verts = object_vertices(scenario)
    initial, target = scenario.team.initial, scenario.team.target
    n = initial.shape[0]
    if n > len(verts):
        raise ScenarioError(f"[team]: {n} robots but the object has only {len(verts)} vertices")
    if math.perm(len(verts), n) > _MAX_MATCHINGS:
        raise ScenarioError(f"[team]: too many ways to put {n} robots on {len(verts)} "
                            "vertices to try; list where each holds the object in "
                            "[team].attach")
    best: tuple[float, tuple[int, ...], Pose2D] | None = None
    for perm in itertools.permutations(range(len(verts)), n):
        pose, res = _fit_pose(verts[list(perm)], initial)
        if best is None or res < best[0]:
            best = (res, perm, pose)
    assert best is not None
    res, perm, start = best
    size = _object_name(scenario)
    if res > VERTEX_TOL_M:
        raise ScenarioError(f"[team].initial: robots are not on the vertices of the {size} "
                            f"object (best fit is off by {res:.3f} m)")
    offsets = verts[list(perm)]
    goal, goal_res = _fit_pose(offsets, target)
    if goal_res > VERTEX_TOL_M:
        raise ScenarioError(f"[team].target: targets are not the vertices of the {size} object "
                            f"in the robots' order (best fit is off by {goal_res:.3f} m)")
    return Layout(offsets, start, goal, res, goal_res)


def _attached_layout(scenario: Scenario) -> Layout:
    """The layout of robots at given attach points of the object, in the listed order.

    Raises:
        ScenarioError: If an attach point is off the object's footprint, two coincide, they
            lie on one line, or the start or target positions are not a rigid placement of
            them (to within 2 cm).
    """
    attach = np.asarray(scenario.team.attach, dtype=float)
    size = _object_name(scenario)
    off = np.flatnonzero(~on_footprint(scenario, attach))
    if off.size:
        frame = "its vertices' frame" if scenario.object.vertices else "its frame: centre at 0, 0"
        raise ScenarioError(f"[team].attach: point {int(off[0]) + 1} "
                            f"({attach[off[0], 0]:g}, {attach[off[0], 1]:g}) is off the {size} "
                            f"object's footprint ({frame})")
    gaps = np.linalg.norm(attach[:, None] - attach[None], axis=-1)[np.triu_indices(len(attach), 1)]
    if gaps.min() < 2 * VERTEX_TOL_M:
        raise ScenarioError("[team].attach: two robots attach at the same point")
    if np.linalg.matrix_rank(attach - attach.mean(axis=0), tol=VERTEX_TOL_M) < 2:
        raise ScenarioError("[team].attach: the points lie on one line, so the object "
                            "pivots about it; at least 3 must span its footprint")
    start, res = _fit_pose(attach, scenario.team.initial)
    if res > VERTEX_TOL_M:
        raise ScenarioError(f"[team].initial: robots are not at their attach points of the "
                            f"{size} object (best fit is off by {res:.3f} m)")
    goal, goal_res = _fit_pose(attach, scenario.team.target)
    if goal_res > VERTEX_TOL_M:
        raise ScenarioError(f"[team].target: targets are not the attach points of the {size} "
                            f"object in the robots' order (best fit is off by {goal_res:.3f} m)")
    return Layout(attach, start, goal, res, goal_res)
