"""Straight moves of the rigid team between poses: robot positions, cost, validity, shortcuts."""

from __future__ import annotations

import math

import numpy as np

FINE_M = 0.05  # straight moves are checked and sampled every this much robot travel [m]


def robots(pose: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(..., N, 2) robot positions of (..., 3) poses."""
    c, s = np.cos(pose[..., 2:3]), np.sin(pose[..., 2:3])
    ox, oy = offsets[:, 0], offsets[:, 1]
    x = pose[..., 0:1] + c * ox - s * oy
    y = pose[..., 1:2] + s * ox + c * oy
    return np.stack([x, y], axis=-1)


def turn(a: float, b: float, period: float) -> float:
    """The turn from yaw a to yaw b the short way, modulo the team's symmetry period."""
    return (b - a + period / 2) % period - period / 2


def unwrap(poses: np.ndarray, period: float) -> np.ndarray:
    """Each pose's yaw as the one before plus the short turn to it, so that interpolation
    between neighbours turns the short way; the last pose keeps its yaw exactly (the goal)."""
    out = poses.copy()
    for k in range(1, len(out)):
        out[k, 2] = out[k - 1, 2] + turn(out[k - 1, 2], poses[k, 2], period)
    return out


def move(a: np.ndarray, b: np.ndarray, offsets: np.ndarray, valid, pieces: int  # noqa: ANN001
          ) -> tuple[np.ndarray, np.ndarray]:
    """Cost (robot travel over ``pieces`` pieces) and validity of straight moves a -> b."""
    t = np.linspace(0.0, 1.0, pieces + 1)[:, None, None]
    poses = a[None] + t * (b - a)[None]  # (pieces + 1, M, 3)
    ok = valid(poses[1:-1]).all(axis=0) if pieces > 1 else np.ones(len(a), dtype=bool)
    pts = robots(poses, offsets)  # (pieces + 1, M, N, 2)
    steps = np.diff(pts, axis=0)
    cost = np.hypot(steps[..., 0], steps[..., 1]).sum(axis=(0, 2))
    return cost, ok


def fine_pieces(a: np.ndarray, b: np.ndarray, offsets: np.ndarray) -> int:
    """Pieces for a move so that no robot travels more than FINE_M between checks."""
    radius = float(np.max(np.linalg.norm(offsets, axis=1)))
    travel = float(np.hypot(*(b[:2] - a[:2]))) + radius * abs(float(b[2] - a[2]))
    return max(2, int(math.ceil(travel / FINE_M)))


def _fine(a: np.ndarray, b: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(k, 3) the poses of a straight move a -> b at its fine samples, ends included."""
    return a[None] + np.linspace(0.0, 1.0, fine_pieces(a, b, offsets) + 1)[:, None] * (b - a)[None]


def straighten(poses: np.ndarray, offsets: np.ndarray, lowest, clearance: float,  # noqa: ANN001
                band: float, excess=None) -> np.ndarray:  # noqa: ANN001
    """Greedy shortcuts: from each kept pose, the farthest later pose joined by a straight
    move that keeps the clearance and comes no nearer than the moves it replaces, counting
    nearness only inside the band (``lowest``: poses -> the nearest robot's clearance), and,
    with ``excess`` (poses -> a cost that is 0 where it does not matter, e.g. the tilt beyond
    a margin), reaches no higher a maximum of it than they do."""
    pairs = list(zip(poses[:-1], poses[1:], strict=True))
    # each move's nearest approach (finely sampled), within the band
    floor = np.array([lowest(_fine(a, b, offsets)).min() for a, b in pairs])
    floor = np.minimum(floor, band)
    # each move's highest excess (finely sampled)
    ceiling = (np.zeros(len(pairs)) if excess is None else
               np.array([excess(_fine(a, b, offsets)).max() for a, b in pairs]))

    def keeps(at: float, top: float):  # noqa: ANN202
        def clear(p: np.ndarray) -> np.ndarray:
            low = lowest(p)
            return low > band if at >= band else (low > clearance) & (low >= at)
        if excess is None:
            return clear
        return lambda p: clear(p) & (excess(p) <= top + 1e-12)

    kept = [0]
    while kept[-1] < len(poses) - 1:
        i = kept[-1]
        j = len(poses) - 1
        while j > i + 1:
            _, ok = move(poses[i][None], poses[j][None], offsets,
                          keeps(float(floor[i:j].min()), float(ceiling[i:j].max())),
                          fine_pieces(poses[i], poses[j], offsets))
            if ok[0]:
                break
            j -= 1
        kept.append(j)
    return poses[kept]


def sample(poses: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(M, N, 2) robot positions along straight moves between the poses, finely."""
    parts = []
    for a, b in zip(poses[:-1], poses[1:], strict=True):
        t = np.linspace(0.0, 1.0, fine_pieces(a, b, offsets) + 1)[:-1, None]
        parts.append(robots(a[None] + t * (b - a)[None], offsets))
    parts.append(robots(poses[-1:], offsets))
    return np.concatenate(parts)


def length(paths: np.ndarray) -> float:
    steps = np.diff(paths, axis=0)
    return float(np.hypot(steps[..., 0], steps[..., 1]).sum())
