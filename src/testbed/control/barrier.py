"""A shared safety filter: the team's rigid motion, kept from driving a robot at its obstacle.

A rigid team moves as one: a push that takes one robot off its rock moves the others too, and
a robot on a path that keeps barely the collision threshold needs only a few centimetres of
straying to hit. A control barrier function (Ames et al. 2019, "Control barrier functions:
theory and applications", ECC) bounds how fast each robot i may close on its nearest
obstacle: with h_i = d_i - threshold - margin, its point's velocity v_i must keep

    u_i . v_i <= rate * max(h_i, 0),

u_i the unit vector from the robot to that obstacle. The filter takes the rigid motion
nearest the wanted one (least squares over the robots' point velocities) that keeps every
robot's bound: a quadratic programme in the motion's three numbers (translation and turn
rate), solved here exactly by trying every set of up to three bounds met as equalities.
Standing still keeps every bound, so there is always an answer. Robots that work it out from
the same delivered bounds (`testbed.control.sharing`) drive one rigid motion.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

_TOL = 1e-9  # a bound kept to this much [m/s]


def project(y: np.ndarray, g: np.ndarray, b: np.ndarray, active: np.ndarray) -> np.ndarray:
    """(Q, 3) the points of ``{x : g x <= b}`` nearest (Q, 3) points ``y``, for (Q, K, 3)
    bounds ``g`` and (Q, K) ``b >= 0`` (only those ``active``, (Q, K)): each is the projection
    of y on the equalities of some independent set of up to three bounds, so the nearest of
    those projections that keeps every bound is the answer (0 keeps every bound)."""
    k = b.shape[1]
    b = np.where(active, b, np.inf)

    def keeps(x: np.ndarray) -> np.ndarray:
        return ((g @ x[..., None])[..., 0] <= b + _TOL * (1.0 + np.abs(b))).all(axis=-1)

    inside = keeps(y)
    best = np.where(inside[:, None], y, 0.0)
    gap = np.where(inside, 0.0, (y * y).sum(axis=-1))
    for size in range(1, min(k, 3) + 1):
        for s in combinations(range(k), size):
            gs, bs = g[:, s], b[:, s]
            m = gs @ gs.transpose(0, 2, 1)  # (Q, s, s)
            ok = active[:, s].all(axis=-1) & (np.abs(np.linalg.det(m)) > 1e-12)
            m = np.where(ok[:, None, None], m, np.eye(size))
            rhs = (gs @ y[..., None])[..., 0] - np.where(ok[:, None], bs, 0.0)
            lam = np.linalg.solve(m, rhs[..., None])[..., 0]
            x = y - (gs.transpose(0, 2, 1) @ lam[..., None])[..., 0]
            d = ((x - y) ** 2).sum(axis=-1)
            take = ok & (d < gap) & keeps(x)
            best = np.where(take[:, None], x, best)
            gap = np.where(take, d, gap)
    return best


def filter_motion(wanted: np.ndarray, arms: np.ndarray, toward: np.ndarray,
                  room: np.ndarray, rate: float) -> np.ndarray:
    """(..., N, 2) the point velocities of the rigid motion nearest the rigid ``wanted``
    ((..., N, 2) at (..., N, 2) points ``arms``) that closes on no robot's obstacle faster
    than ``rate`` (1/s) times its ``room`` ((..., N), the distance it may still close, in
    [m]; non-finite: no bound), along (..., N, 2) ``toward`` (unit vectors to the obstacles;
    zero: no bound)."""
    shape = wanted.shape
    n = shape[-2]
    w = wanted.reshape(-1, n, 2)
    q = arms.reshape(-1, n, 2) - arms.reshape(-1, n, 2).mean(axis=1, keepdims=True)
    u = toward.reshape(-1, n, 2)
    h = room.reshape(-1, n)
    s = np.maximum((q * q).sum(axis=(1, 2)), 1e-12)  # (Q,) the turn's weight
    v = w.mean(axis=1)  # the wanted motion: translation at the centroid, turn rate
    turn = (q[..., 0] * w[..., 1] - q[..., 1] * w[..., 0]).sum(axis=1) / s
    root_n, root_s = np.sqrt(n), np.sqrt(s)
    y = np.column_stack([v * root_n, turn * root_s])  # scaled: |dy|^2 is the points' sum
    cross = q[..., 0] * u[..., 1] - q[..., 1] * u[..., 0]  # u . (turn x q) per unit turn
    g = np.concatenate([u / root_n, (cross / root_s[:, None])[..., None]], axis=-1)
    active = np.isfinite(h) & ((u * u).sum(axis=-1) > 0.5)
    b = rate * np.maximum(np.where(active, h, 0.0), 0.0)
    x = project(y, g, b, active)
    v, turn = x[:, :2] / root_n, x[:, 2] / root_s
    out = v[:, None, :] + turn[:, None, None] * np.stack([-q[..., 1], q[..., 0]], axis=-1)
    return out.reshape(shape)
