"""Re-planning a stretch of a team's plan: on a window of the map, from where the team is to a
pose further along its old plan, spliced into what is left of it."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from testbed.planning.lattice import LatticePlanner
from testbed.planning.moves import fine_pieces, robots, unwrap
from testbed.sim.layout import Pose2D
from testbed.terrain.elevation import ElevationMap
from testbed.terrain.traversability import TraversabilityMap


def fit_pose(positions: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(3,) the rigid object's pose (x, y, yaw) whose robots best fit (N, 2) positions, in the
    least-squares sense (the 2-D Kabsch solution); rows with NaN are left out."""
    ok = np.isfinite(positions).all(axis=1)
    p, o = positions[ok], np.asarray(offsets, dtype=float)[ok]
    pc, oc = p - p.mean(axis=0), o - o.mean(axis=0)
    yaw = math.atan2(float((oc[:, 0] * pc[:, 1] - oc[:, 1] * pc[:, 0]).sum()),
                     float((oc * pc).sum()))
    c, s = math.cos(yaw), math.sin(yaw)
    centre = p.mean(axis=0) - np.array([c * o[:, 0].mean() - s * o[:, 1].mean(),
                                        s * o[:, 0].mean() + c * o[:, 1].mean()])
    return np.array([centre[0], centre[1], yaw])


def dense_poses(poses: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(M, 3) poses along the straight, uniformly turning moves between (K, 3) poses, finely
    (no robot travels more than `testbed.planning.moves.FINE_M` between two)."""
    parts = []
    for a, b in zip(poses[:-1], poses[1:], strict=True):
        t = np.linspace(0.0, 1.0, fine_pieces(a, b, offsets) + 1)[:-1, None]
        parts.append(a[None] + t * (b - a)[None])
    parts.append(poses[-1:])
    return np.concatenate(parts)


def centre_along(poses: np.ndarray) -> np.ndarray:
    """(M,) the object centre's distance along (M, 3) poses, in [m]."""
    steps = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    return np.concatenate([[0.0], np.cumsum(steps)])


def crop(tmap: TraversabilityMap, ground: ElevationMap, lo: np.ndarray, hi: np.ndarray
         ) -> tuple[TraversabilityMap, ElevationMap, np.ndarray]:
    """The cells of a map whose centres lie in the box [lo, hi] (map frame, in [m]), as a map
    of its own, its surface, and its origin in the map frame."""
    ny, nx = tmap.traversable.shape
    c0 = int(np.clip(math.floor(lo[0] / tmap.dx), 0, nx - 1))
    c1 = int(np.clip(math.ceil(hi[0] / tmap.dx), c0, nx - 1)) + 1
    r0 = int(np.clip(math.floor(lo[1] / tmap.dy), 0, ny - 1))
    r1 = int(np.clip(math.ceil(hi[1] / tmap.dy), r0, ny - 1)) + 1
    sub = TraversabilityMap(tmap.slope_deg[r0:r1, c0:c1], tmap.traversable[r0:r1, c0:c1],
                            tmap.dx, tmap.dy, tmap.max_slope_deg, tmap.patch_half_width)
    surface = replace(ground, elevation=ground.elevation[r0:r1, c0:c1], georef=None)  # its kind
    return sub, surface, np.array([c0 * tmap.dx, r0 * tmap.dy])


def plan_between(tmap: TraversabilityMap, ground: ElevationMap, offsets: np.ndarray,
                 start: np.ndarray, goal: np.ndarray, clearance_m: float, window_m: float,
                 soft_m: float = 0.0, soft_weight: float = 10.0,
                 tilt_limit_deg: float | None = None, spacing_m: float = 1.0,
                 headings: int = 32) -> np.ndarray | None:
    """(M, 3) dense poses of a plan from pose ``start`` to pose ``goal`` on the window of the
    map that holds both with ``window_m`` around them (None: the whole map), or None where
    the window has no plan. The window's edge counts as the map's (the planner keeps the
    clearance from it), so a window should leave room around the way."""
    lo = np.minimum(start[:2], goal[:2]) - (window_m if window_m else math.inf)
    hi = np.maximum(start[:2], goal[:2]) + (window_m if window_m else math.inf)
    ny, nx = tmap.traversable.shape
    lo = np.maximum(lo, 0.0)
    hi = np.minimum(hi, [(nx - 1) * tmap.dx, (ny - 1) * tmap.dy])
    sub, surface, origin = crop(tmap, ground, lo, hi)
    if min(sub.traversable.shape) < 4:
        return None
    planner = LatticePlanner(sub, offsets, clearance_m, spacing_m, headings, soft_m=soft_m,
                             soft_weight=soft_weight, elevation=surface,
                             tilt_limit_deg=tilt_limit_deg)
    shift = np.array([origin[0], origin[1], 0.0])
    a, b = start - shift, goal - shift
    plan = planner.plan(Pose2D(*a), Pose2D(*b))
    if plan is None:
        return None
    return dense_poses(unwrap(plan.poses + shift, 2 * math.pi), offsets)


def splice(old: np.ndarray, at: int, new: np.ndarray) -> np.ndarray:
    """(M, 3) the dense poses ``new`` (ending at old pose ``at``) then the old plan after it,
    with the yaws unwrapped across the seam."""
    rest = old[at + 1:].copy()
    if len(rest):
        rest[:, 2] += new[-1, 2] - old[at, 2]  # the same yaw modulo a whole turn
    return np.concatenate([new, rest])


def robot_paths(poses: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(M, N, 2) every robot's positions along (M, 3) poses."""
    return robots(poses, offsets)
