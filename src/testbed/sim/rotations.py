"""Rotation helpers on top of scipy.spatial.transform (quaternions are w, x, y, z)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def rotate(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Rotate (..., 3) vectors by (..., 4) unit quaternions (broadcast), in closed form.

    ``v + 2 w (u x v) + 2 u x (u x v)`` with ``q = (w, u)``: a few array operations, for the
    per-step state read-out; scipy's `Rotation` is its reference in the tests.
    """
    w = quat[..., :1]
    u = quat[..., 1:]
    t = cross(u, vec)
    t += t  # 2 (u x v)
    return vec + w * t + cross(u, t)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(..., 3) x (..., 3) cross products (broadcast); `numpy.cross` without its overhead."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    first = a1 * b2 - a2 * b1
    out = np.empty((*first.shape, 3), dtype=first.dtype)
    out[..., 0] = first
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def matrix_to_quat(mat: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) scalar-first quaternions."""
    flat = mat.reshape(-1, 3, 3)
    q = Rotation.from_matrix(flat).as_quat(scalar_first=True)
    return q.reshape(*mat.shape[:-2], 4)


def quat_to_rpy(quat: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions -> (..., 3) roll, pitch, yaw in [rad] of the 3-2-1 (z-y-x) sequence.

    The body is turned first by yaw about z, then pitch about the new y, then roll about the
    newest x (intrinsic ZYX), as in the paper. A zero or non-finite quaternion gives NaN.
    """
    flat = quat.reshape(-1, 4)
    norm = np.linalg.norm(flat, axis=1)
    ok = np.isfinite(norm) & (norm > 1e-12)  # a broken simulation's state has no attitude: NaN
    out = np.full((flat.shape[0], 3), np.nan)
    if ok.any():
        out[ok] = Rotation.from_quat(flat[ok], scalar_first=True).as_euler("ZYX")[:, ::-1]
    return out.reshape(*quat.shape[:-1], 3)


def yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """(...,) yaw in [rad] -> (..., 4) quaternions of a level body."""
    half = np.asarray(yaw) / 2
    zeros = np.zeros_like(half)
    return np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1)
