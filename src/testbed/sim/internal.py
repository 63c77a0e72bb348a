"""Internal force: the part of the robots' forces on the object that squeezes it, not moves it.

N robots push on a rigid object with planar forces f_i at points r_i (relative to any point
of the object). Their net wrench is w = G f, with the planar grasp matrix G (3 x 2N) whose
columns for robot i are (1, 0, -y_i) and (0, 1, x_i). The least-squares split (Walker,
Freeman and Marcus 1991, "Analysis of motion and internal loading of objects grasped by
multiple cooperating manipulators", Int. J. Robotics Research 10(4), 396-409; Kumar and
Waldron 1988) writes f = G+ w + f_int: G+ w is the least-norm set of forces that gives the
same wrench, and f_int = (I - G+ G) f lies in G's null space: it sums to no force and no
moment, and only squeezes or stretches the object. Its size is

    F_int = 1/2 sum_i |f_int,i|  [N]

which for two robots pulling apart with forces T and -T along the line through them is T,
the tension in the object. A team whose forces are those of one rigid-body motion has
F_int = 0. The choice of the reference point does not change f_int.
"""

from __future__ import annotations

import numpy as np


def grasp_matrix(points: np.ndarray) -> np.ndarray:
    """(..., 3, 2N) the planar grasp matrix of (..., N, 2) contact points."""
    n = points.shape[-2]
    g = np.zeros((*points.shape[:-2], 3, 2 * n))
    g[..., 0, 0::2] = 1.0
    g[..., 1, 1::2] = 1.0
    g[..., 2, 0::2] = -points[..., 1]
    g[..., 2, 1::2] = points[..., 0]
    return g


def rigid_part(vectors: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., N, 2) the least-norm part of (..., N, 2) planar vectors at (..., N, 2) points
    that has their net force and moment, G+ G f: the one rigid motion (translation plus a
    turn about the points' centroid) they add up to, at each point. In closed form (G has
    full row rank for points not all at one place): the mean, plus the turn rate sum(r x f)
    / sum(|r|^2) about the centroid."""
    r = points - points.mean(axis=-2, keepdims=True)
    v = vectors.mean(axis=-2, keepdims=True)
    turn = ((r[..., 0] * vectors[..., 1] - r[..., 1] * vectors[..., 0]).sum(axis=-1)
            / np.maximum((r * r).sum(axis=(-2, -1)), 1e-12))[..., None]
    return v + turn[..., None] * np.stack([-r[..., 1], r[..., 0]], axis=-1)


def internal_part(forces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., N, 2) the internal part f_int of (..., N, 2) planar forces at (..., N, 2)
    points: the forces less the least-norm forces of the same net force and moment
    (`rigid_part`)."""
    return forces - rigid_part(forces, points)


def internal_force(forces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(...) F_int = 1/2 sum_i |f_int,i| in [N] (see the module docstring)."""
    part = internal_part(forces, points)
    return 0.5 * np.hypot(part[..., 0], part[..., 1]).sum(axis=-1)
