"""The closed-form quaternion rotation and cross product against scipy and NumPy."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from testbed.sim.rotations import cross, matrix_to_quat, quat_to_rpy, rotate, yaw_quat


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


def test_matrix_to_quat_of_a_batch_and_of_a_known_turn() -> None:
    """Scalar first: a quarter turn about z is (cos 45, 0, 0, sin 45) up to sign; a (2, 3)
    batch of matrices gives a (2, 3) batch of quaternions, each that of its own matrix."""
    quarter = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    q = matrix_to_quat(quarter)
    c = np.sqrt(0.5)
    np.testing.assert_allclose(q * np.sign(q[0]), [c, 0.0, 0.0, c], rtol=0, atol=1e-12)
    rots = Rotation.random(6, random_state=3)
    mats = rots.as_matrix().reshape(2, 3, 3, 3)
    got = matrix_to_quat(mats)
    assert got.shape == (2, 3, 4)
    want = rots.as_quat(scalar_first=True).reshape(2, 3, 4)
    np.testing.assert_allclose(np.abs(np.sum(got * want, axis=-1)), 1.0, rtol=0, atol=1e-12)


def test_cross_keeps_the_input_precision() -> None:
    a = np.array([1.0, 2.0, 3.0], dtype=np.float32)
    b = np.array([-1.0, 0.5, 2.0], dtype=np.float32)
    out = cross(a, b)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, np.cross(a, b), rtol=1e-6)


def test_yaw_quat_is_a_level_turn_about_z() -> None:
    """A quarter turn: (cos 45, 0, 0, sin 45); a batch keeps its shape; its attitude is level
    at that yaw."""
    c = np.sqrt(0.5)
    np.testing.assert_allclose(yaw_quat(np.pi / 2), [c, 0.0, 0.0, c], rtol=0, atol=1e-15)
    yaws = np.array([[0.0, 0.3], [-2.0, 3.0]])
    q = yaw_quat(yaws)
    assert q.shape == (2, 2, 4)
    np.testing.assert_allclose(quat_to_rpy(q), np.stack([0 * yaws, 0 * yaws, yaws], axis=-1),
                               rtol=0, atol=1e-12)
