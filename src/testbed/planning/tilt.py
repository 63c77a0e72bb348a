"""The carried object's static tilt at a pose: the planes through the terrain under its robots.

The robots hold the object at their attach points (``offsets``, in the object frame). Standing
still on uneven ground a rigid object rests on three of its robots, so its tilt is taken as
the steepest of the planes ``z = a + b*u + c*v`` (fitted in the object frame: u forward along
its x axis, v to its left) through the terrain heights under the robots: the least-squares
plane through all of them, and the plane of each large support triangle (three robots at
corners of the footprint's convex hull, spanning at least a quarter of its area). On a plane
they all agree; with one robot on a rock they differ, and the triangles through that robot
tilt as the object does when it rests on it (a 0.1 m rock under one corner of a 2 m square
tilts it by about 4 deg, where the least-squares plane says 1.4). Pitch is ``atan(b)``,
positive where the object's front (+u) is higher, and roll ``atan(c)``, positive where its
left side (+v) is higher. Only the magnitudes matter for the tilt limit.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
from scipy.spatial import ConvexHull

from testbed.planning.moves import robots
from testbed.terrain.elevation import ElevationMap

_CHUNK = 1 << 18  # poses per height look-up, to bound memory


def plane_fit(offsets: np.ndarray) -> np.ndarray:
    """(3, N) the matrix that turns N heights under the robots into (a, b, c) of the plane.

    Raises:
        ValueError: For fewer than 3 robots or robots on one line (no plane).
    """
    u = np.asarray(offsets, dtype=float)
    design = np.column_stack([np.ones(len(u)), u])  # (N, 3)
    if len(u) < 3 or np.linalg.matrix_rank(design) < 3:
        raise ValueError("a tilt needs at least 3 robots that are not on one line")
    return np.linalg.pinv(design)


def support_fits(offsets: np.ndarray) -> np.ndarray:
    """(T, 2, N) the matrices that turn N heights under the robots into (b, c) of each plane:
    the least-squares one first, then every support triangle's (module docstring).

    Raises:
        ValueError: For fewer than 3 robots or robots on one line (no plane).
    """
    u = np.asarray(offsets, dtype=float)
    fits = [plane_fit(u)[1:]]
    if len(u) > 3:
        hull = ConvexHull(u)
        for tri in combinations(hull.vertices, 3):
            corners = u[list(tri)]
            (ax, ay), (bx, by) = corners[1] - corners[0], corners[2] - corners[0]
            area = 0.5 * abs(float(ax * by - ay * bx))
            if area >= 0.25 * hull.volume:  # a 2-D hull's volume is its area
                m = np.zeros((2, len(u)))
                m[:, list(tri)] = plane_fit(corners)[1:]
                fits.append(m)
    return np.stack(fits)


def robot_tilt(elevation: ElevationMap, points: np.ndarray, offsets: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """(...,) roll and (...,) pitch in [deg] of the object held at ``offsets`` ((N, 2) in [m],
    N >= 3 not on one line) by robots at (..., N, 2) map points in [m] (in the order of the
    offsets): those of the steepest plane (module docstring, which gives the signs). Heights
    are the map's bilinear ones (NaN on NoData)."""
    fits = support_fits(offsets)  # (T, 2, N): the rows of b and c of each plane
    n = fits.shape[2]
    flat = np.asarray(points, dtype=float).reshape(-1, n, 2)
    slopes = np.empty((len(flat), 2))
    for k in range(0, len(flat), _CHUNK):
        each = np.einsum("mn,tbn->mtb", elevation.height_at(flat[k:k + _CHUNK]), fits)
        steepest = np.nan_to_num(np.abs(each), nan=-1.0).max(axis=2).argmax(axis=1)
        slopes[k:k + _CHUNK] = each[np.arange(len(each)), steepest]
    angles = np.degrees(np.arctan(slopes))
    shape = np.shape(points)[:-2]
    return angles[:, 1].reshape(shape), angles[:, 0].reshape(shape)


def static_tilt(elevation: ElevationMap, poses: np.ndarray, offsets: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """(...,) roll and (...,) pitch in [deg] of the object at (..., 3) poses (x, y in [m], yaw
    in [rad]) held at ``offsets`` (`robot_tilt`)."""
    offsets = np.asarray(offsets, dtype=float)
    poses = np.asarray(poses, dtype=float)
    roll, pitch = np.empty(poses.shape[:-1]), np.empty(poses.shape[:-1])
    flat = poses.reshape(-1, 3)
    r, p = roll.reshape(-1), pitch.reshape(-1)
    for k in range(0, len(flat), _CHUNK):  # robot positions a chunk at a time
        r[k:k + _CHUNK], p[k:k + _CHUNK] = robot_tilt(
            elevation, robots(flat[k:k + _CHUNK], offsets), offsets)
    return roll, pitch


def max_tilt(elevation: ElevationMap, poses: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(...,) the larger of |roll| and |pitch| in [deg] at (..., 3) poses (`static_tilt`)."""
    roll, pitch = static_tilt(elevation, poses, offsets)
    return np.maximum(np.abs(roll), np.abs(pitch))
