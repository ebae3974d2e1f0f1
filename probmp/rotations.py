"""Unit quaternions and rotations, written once for the whole project.

Conventions: quaternions are ``(w, x, y, z)`` (Hamilton product); a unit quaternion ``q``
maps the object frame to the world frame, ``v_world = R(q) v_object``; rotation vectors
``v`` (..., 3) have angle ``|v|`` about ``v / |v|`` and ``exp(v) = (cos(|v|/2), sin(|v|/2) v/|v|)``.

The batched functions take arrays (..., 4) or (..., 3) and broadcast. The Hamilton product
and the rotation matrix are bilinear / quadratic forms of constant coefficient tensors
(:func:`hamilton_coefficients`, :func:`rotation_coefficients`), so each is one small matrix
product — fast for the small batches of filtering, and the same coefficients serve the
compiled kernels of :mod:`ds.flight` (``∂R/∂q_k = 2 Σ_j q_j B_kj``).

The ``*_scalar`` functions are the same maps on tuples of Python floats, for the
single-trajectory fast paths where a 13-number state is cheaper in floats than in a dozen
numpy calls per step; tests check that they agree with the batched functions.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "hamilton_coefficients", "rotation_coefficients",
    "quat_multiply", "quat_conjugate", "quat_normalize", "quat_exp", "quat_from_rotvec", "quat_log",
    "quat_angle", "quat_to_matrix", "rotate",
    "quat_normalize_scalar", "quat_multiply_exp_scalar", "quat_to_matrix_scalar",
]


def hamilton_coefficients() -> np.ndarray:
    """Coefficients ``T (4, 4, 4)`` of the Hamilton product: ``(a ⊗ b)_k = Σ_ij a_i b_j T_ijk``."""
    e = np.eye(4)
    T = np.empty((4, 4, 4))
    for i in range(4):
        for j in range(4):
            aw, ax, ay, az = e[i]
            bw, bx, by, bz = e[j]
            T[i, j] = [aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                       aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw]
    return T


def rotation_coefficients() -> np.ndarray:
    """Symmetric coefficients ``B (4, 4, 3, 3)`` of the rotation matrix as a homogeneous
    quadratic form of the quaternion: ``R(q) = Σ_kj q_k q_j B_kj`` (so that
    ``∂R/∂q_k = 2 Σ_j q_j B_kj``)."""
    B = np.zeros((4, 4, 3, 3))
    for (i, j), coef in {(0, 0): np.eye(3), (1, 1): np.diag([1, -1, -1]), (2, 2): np.diag([-1, 1, -1]),
                         (3, 3): np.diag([-1, -1, 1])}.items():
        B[i, j] = coef

    def put(i, j, a, b, v):  # symmetric split of the cross terms
        B[i, j, a, b] += v / 2
        B[j, i, a, b] += v / 2
    put(1, 2, 0, 1, 2); put(0, 3, 0, 1, -2)
    put(1, 3, 0, 2, 2); put(0, 2, 0, 2, 2)
    put(1, 2, 1, 0, 2); put(0, 3, 1, 0, 2)
    put(2, 3, 1, 2, 2); put(0, 1, 1, 2, -2)
    put(1, 3, 2, 0, 2); put(0, 2, 2, 0, -2)
    put(2, 3, 2, 1, 2); put(0, 1, 2, 1, 2)
    return B


def _checked(x, name: str, size: int, check: bool = True) -> np.ndarray:
    """``x`` as a float array (..., size); TypeError for non-numbers, ValueError for a wrong
    last axis or (``check``) a NaN or inf entry, naming ``name``. The integrators' inner
    loops pass ``check=False`` (their entry points check the start states once)."""
    if isinstance(x, (str, bytes)) or x is None:
        raise TypeError(f"{name} must be a numeric array (..., {size}), got {type(x).__name__}")
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a numeric array (..., {size}), got {type(x).__name__}") from exc
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got {arr.shape}")
    if check and not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf")
    return arr


_HAMILTON = hamilton_coefficients().reshape(16, 4)
_ROTATION = rotation_coefficients().reshape(16, 9)


def quat_multiply(a, b, *, check: bool = True):
    """Hamilton product ``a ⊗ b`` of quaternions (..., 4).

    ``check=False`` skips the finiteness check of ``a`` and ``b`` (the seam for inner
    loops whose entry point checked the states; the shapes are still checked)."""
    a = _checked(a, "a", 4, check)
    b = _checked(b, "b", 4, check)
    try:
        shape = np.broadcast_shapes(a.shape, b.shape)
    except ValueError as exc:
        raise ValueError(f"a and b must broadcast, got shapes {a.shape} and {b.shape}") from exc
    outer = (a[..., :, None] * b[..., None, :]).reshape(shape[:-1] + (16,))
    return outer @ _HAMILTON


def quat_conjugate(q):
    """Conjugate (the inverse of a unit quaternion), (..., 4)."""
    q = _checked(q, "q", 4)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q, *, check: bool = True):
    """Unit quaternion(s) (..., 4).

    A zero quaternion has no direction, and a NaN or inf entry none either: ``ValueError``
    naming ``q`` (``check=False``, the inner loops' seam, lets NaN propagate). The norm is
    taken of ``q / max|q|`` where ``q`` is so large that its square overflows.
    """
    q = _checked(q, "q", 4, check)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise ValueError("q holds a zero quaternion, which has no direction to normalize")
    if np.any(np.isinf(n)):
        peak = np.max(np.abs(q), axis=-1, keepdims=True)
        with np.errstate(invalid="ignore"):
            n = np.where(np.isinf(n), peak * np.linalg.norm(q / np.where(peak > 0, peak, 1.0), axis=-1, keepdims=True), n)
    return q / n


def quat_exp(v, *, check: bool = True):
    """Unit quaternions (..., 4) ``exp((0, v / 2))`` of rotation vectors ``v`` (..., 3),
    i.e. the rotation by angle ``|v|`` about ``v / |v|`` (``check=False``: the inner loops'
    seam, no finiteness check)."""
    v = _checked(v, "v", 3, check)
    angle = np.sqrt(np.sum(v * v, axis=-1, keepdims=True))
    k = np.sin(0.5 * angle)
    # sin(angle / 2) / angle, 1/2 at angle = 0 (error < 1e-17 below 1e-8)
    np.divide(k, angle, out=k, where=angle > 1e-8)
    k[angle <= 1e-8] = 0.5
    return np.concatenate([np.cos(0.5 * angle), k * v], axis=-1)


quat_from_rotvec = quat_exp


def quat_log(q):
    """Rotation vectors (..., 3) of unit quaternions (..., 4) (angle in [0, π]).

    A zero quaternion (no rotation at all) is refused with a ``ValueError`` naming ``q``."""
    q = _checked(q, "q", 4)
    if not np.all(np.max(np.abs(q), axis=-1) > 0):
        raise ValueError("q holds a zero quaternion, which is no rotation")
    q = np.where(q[..., :1] < 0, -q, q)
    w = np.clip(q[..., :1], -1.0, 1.0)
    vec = q[..., 1:]
    s = np.linalg.norm(vec, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    small = s < 1e-10
    k = np.where(small, 2.0 / np.where(w == 0, 1.0, w), angle / np.where(small, 1.0, s))
    return k * vec


def quat_angle(a, b):
    """Geodesic angle (radians, in [0, π]) between unit quaternions (..., 4)."""
    a, b = _checked(a, "a", 4), _checked(b, "b", 4)
    try:
        dot = np.abs(np.sum(a * b, axis=-1))
    except ValueError as exc:
        raise ValueError(f"a and b must broadcast, got shapes {a.shape} and {b.shape}") from exc
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def quat_to_matrix(q, *, check: bool = True):
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4).

    A NaN, inf or zero quaternion is refused with a ``ValueError`` naming ``q`` unless
    ``check=False`` (the seam for inner loops whose entry point checked the states)."""
    q = _checked(q, "q", 4, check)
    if check and not np.all(np.max(np.abs(q), axis=-1) > 0):
        raise ValueError("q holds a zero quaternion, which is no rotation")
    outer = (q[..., :, None] * q[..., None, :]).reshape(q.shape[:-1] + (16,))
    return (outer @ _ROTATION).reshape(q.shape[:-1] + (3, 3))


def rotate(q, v):
    """Vectors v (..., 3) rotated by unit quaternions q (..., 4): ``R(q) v``."""
    R = quat_to_matrix(q)
    v = _checked(v, "v", 3)
    try:
        return np.einsum("...ij,...j->...i", R, v)
    except ValueError as exc:
        raise ValueError(f"q and v must broadcast, got shapes {np.shape(q)} and {v.shape}") from exc


# ------------------------------------------------------- scalar fast paths
def quat_normalize_scalar(q):
    """:func:`quat_normalize` of one quaternion given as 4 floats -> tuple of 4 floats."""
    try:
        sq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
    except (TypeError, IndexError) as exc:
        raise TypeError(f"q must be 4 numbers, got {type(q).__name__}") from exc
    if not sq > 0.0 or sq == math.inf:
        if sq == 0.0:
            raise ValueError("q is a zero quaternion, which has no direction to normalize")
        return tuple(quat_normalize(q).tolist())  # overflow or NaN: the batched rule (NaN refused)
    n = 1.0 / math.sqrt(sq)
    return q[0] * n, q[1] * n, q[2] * n, q[3] * n


def quat_multiply_exp_scalar(q, a, b, c):
    """``q ⊗ exp((a, b, c))`` of one quaternion (4 floats) and one rotation vector (3
    floats): :func:`quat_multiply` of :func:`quat_exp`, in floats.

    A non-numeric or non-finite ``a, b, c`` is refused (``TypeError``/``ValueError``); ``q``
    is not checked (the integrators normalise it every step with
    :func:`quat_normalize_scalar`, which refuses NaN)."""
    try:
        sq = a * a + b * b + c * c
    except TypeError as exc:
        raise TypeError(f"a, b, c must be numbers, got {type(a).__name__}, {type(b).__name__}, {type(c).__name__}") from exc
    if not math.isfinite(sq):
        raise ValueError(f"a, b, c must be finite (a rotation vector), got {a!r}, {b!r}, {c!r}")
    theta = math.sqrt(sq)
    k = math.sin(0.5 * theta) / theta if theta > 1e-8 else 0.5
    ew, ex, ey, ez = math.cos(0.5 * theta), k * a, k * b, k * c
    w, x, y, z = q
    return (w * ew - x * ex - y * ey - z * ez, w * ex + x * ew + y * ez - z * ey,
            w * ey - x * ez + y * ew + z * ex, w * ez + x * ey - y * ex + z * ew)


def quat_to_matrix_scalar(qw, qx, qy, qz):
    """:func:`quat_to_matrix` of one unit quaternion in floats: the 9 entries of R,
    row-major ``(r00, r01, r02, r10, ..., r22)``. Non-numeric or non-finite entries are
    refused (``TypeError``/``ValueError`` naming ``qw, qx, qy, qz``)."""
    try:
        sq = qw * qw + qx * qx + qy * qy + qz * qz
    except TypeError as exc:
        raise TypeError(f"qw, qx, qy, qz must be numbers, got {type(qw).__name__}, {type(qx).__name__}, "
                        f"{type(qy).__name__}, {type(qz).__name__}") from exc
    if not math.isfinite(sq):
        raise ValueError(f"qw, qx, qy, qz must be finite, got {qw!r}, {qx!r}, {qy!r}, {qz!r}")
    return (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy),
            2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx),
            2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy))
