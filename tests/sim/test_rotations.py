"""The closed-form quaternion rotation and cross product against scipy and NumPy."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from testbed.sim.rotations import cross, rotate


def test_rotate_matches_scipy() -> None:
    rng = np.random.default_rng(0)
    quat = rng.normal(size=(500, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    vec = rng.normal(size=(500, 3))
    expected = Rotation.from_quat(quat, scalar_first=True).apply(vec)
    np.testing.assert_allclose(rotate(quat, vec), expected, rtol=0.0, atol=1e-14)
    # broadcasting: one quaternion per episode, several vectors (robots) each
    many = rng.normal(size=(500, 4, 3))
    matrices = Rotation.from_quat(quat, scalar_first=True).as_matrix()
    np.testing.assert_allclose(rotate(quat[:, None, :], many),
                               np.einsum("bij,bnj->bni", matrices, many),
                               rtol=0.0, atol=1e-14)


def test_rotate_analytic_quarter_turn() -> None:
    half = np.pi / 4  # 90 deg about z
    quat = np.array([np.cos(half), 0.0, 0.0, np.sin(half)])
    np.testing.assert_allclose(rotate(quat, np.array([1.0, 0.0, 0.0])), [0.0, 1.0, 0.0],
                               atol=1e-15)


def test_cross_matches_numpy() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(50, 1, 3)), rng.normal(size=(50, 4, 3))
    np.testing.assert_array_equal(cross(a, b), np.cross(a, b))
