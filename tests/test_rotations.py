"""probmp.rotations: quaternion helpers (batched), their scalar fast paths, the coefficient tensors."""

import numpy as np

from probmp.rotations import (hamilton_coefficients, quat_angle, quat_conjugate, quat_exp, quat_log, quat_multiply,
                              quat_multiply_exp_scalar, quat_normalize, quat_normalize_scalar, quat_to_matrix,
                              quat_to_matrix_scalar, rotate, rotation_coefficients)


def test_quaternion_helpers_roundtrip():
    rng = np.random.default_rng(0)
    v = rng.uniform(-3.0, 3.0, size=(50, 3))
    v = v[np.linalg.norm(v, axis=1) < np.pi - 1e-3]
    q = quat_exp(v)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(quat_log(q), v, atol=1e-9)
    R = quat_to_matrix(q)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    a, b = q[:10], q[10:20]
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(a, b)), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-12)
    np.testing.assert_allclose(quat_angle(a, quat_multiply(a, quat_exp(v[:10]))), np.linalg.norm(v[:10], axis=1), atol=1e-7)
    np.testing.assert_allclose(quat_multiply(a, quat_conjugate(a)), np.tile([1.0, 0, 0, 0], (10, 1)), atol=1e-12)


def test_coefficient_tensors():
    rng = np.random.default_rng(1)
    a, b = rng.standard_normal((2, 20, 4))
    T, B = hamilton_coefficients(), rotation_coefficients()
    np.testing.assert_allclose(np.einsum("ni,nj,ijk->nk", a, b, T), quat_multiply(a, b), atol=1e-14)
    q = quat_normalize(a)
    np.testing.assert_allclose(np.einsum("nk,nj,kjab->nab", q, q, B), quat_to_matrix(q), atol=1e-14)
    np.testing.assert_array_equal(B, np.swapaxes(B, 0, 1))  # symmetric
    # the rotation is a homogeneous quadratic form: R(s q) = s² R(q)
    np.testing.assert_allclose(quat_to_matrix(2 * q), 4 * quat_to_matrix(q), atol=1e-13)
    v = rng.standard_normal((20, 3))
    np.testing.assert_allclose(rotate(q, v), np.einsum("nij,nj->ni", quat_to_matrix(q), v), atol=1e-14)


def test_scalar_fast_paths_equal_the_batched_functions():
    rng = np.random.default_rng(2)
    for _ in range(50):
        q = rng.standard_normal(4) * rng.uniform(0.5, 2.0)
        v = rng.standard_normal(3) * rng.choice([1e-10, 1e-3, 1.0, 5.0])
        qn = quat_normalize_scalar(tuple(q))
        np.testing.assert_allclose(qn, quat_normalize(q), rtol=0, atol=1e-15)
        np.testing.assert_allclose(quat_multiply_exp_scalar(qn, *v), quat_multiply(quat_normalize(q), quat_exp(v)),
                                   rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.reshape(quat_to_matrix_scalar(*qn), (3, 3)), quat_to_matrix(quat_normalize(q)),
                                   rtol=0, atol=1e-15)
