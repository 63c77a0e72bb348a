"""Rotation helpers on top of scipy.spatial.transform (quaternions are w, x, y, z)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """(..., 4) scalar-first quaternions -> (..., 3, 3) rotation matrices."""
    flat = quat.reshape(-1, 4)
    mats = Rotation.from_quat(flat, scalar_first=True).as_matrix()
    return mats.reshape(*quat.shape[:-1], 3, 3)


def matrix_to_quat(mat: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) scalar-first quaternions."""
    flat = mat.reshape(-1, 3, 3)
    q = Rotation.from_matrix(flat).as_quat(scalar_first=True)
    return q.reshape(*mat.shape[:-2], 4)


def quat_to_rpy(quat: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions -> (..., 3) roll, pitch, yaw in [rad] of the 3-2-1 (z-y-x) sequence.

    The body is turned first by yaw about z, then pitch about the new y, then roll about the
    newest x (intrinsic ZYX), as in the paper.
    """
    flat = quat.reshape(-1, 4)
    yaw_pitch_roll = Rotation.from_quat(flat, scalar_first=True).as_euler("ZYX")
    return yaw_pitch_roll[:, ::-1].reshape(*quat.shape[:-1], 3)


def yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """(...,) yaw in [rad] -> (..., 4) quaternions of a level body."""
    half = np.asarray(yaw) / 2
    zeros = np.zeros_like(half)
    return np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1)
