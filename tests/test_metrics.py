"""Tests of the benchmark metrics (ds.metrics)."""


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ds.metrics import direction_error, dtw_distance, final_point_error, flight_errors, swept_error_area, velocity_rmse
from probmp.rotations import quat_exp, quat_multiply


# ---------------------------------------------------------------- brute-force references

def dtw_reference(a, b):
    """Plain O(nm) Python DP; returns (cost, length of the optimal path).

    Ties prefer diagonal, then vertical, then horizontal steps (as documented)."""
    a = np.asarray(a, float).reshape(len(a), -1)
    b = np.asarray(b, float).reshape(len(b), -1)
    n, m = len(a), len(b)
    D = [[float("inf")] * (m + 1) for _ in range(n + 1)]
    L = [[0] * (m + 1) for _ in range(n + 1)]
    D[0][0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            c = float(np.sqrt(sum((a[i - 1][k] - b[j - 1][k]) ** 2 for k in range(a.shape[1]))))
            options = [(D[i - 1][j - 1], L[i - 1][j - 1]), (D[i - 1][j], L[i - 1][j]), (D[i][j - 1], L[i][j - 1])]
            best = min(range(3), key=lambda k: options[k][0])
            D[i][j] = c + options[best][0]
            L[i][j] = options[best][1] + 1
    return D[n][m], L[n][m]


def polygon_area(points):
    """Area of a simple polygon by splitting into a triangle fan from a brute-force loop."""
    area = 0.0
    for k in range(len(points)):
        x0, y0 = points[k]
        x1, y1 = points[(k + 1) % len(points)]
        area += x0 * y1 - x1 * y0
    return abs(area) / 2


# ---------------------------------------------------------------- velocity RMSE

def test_velocity_rmse_hand_computed():
    pred = np.array([[3.0, 4.0], [0.0, 0.0], [1.0, 1.0]])
    obs = np.array([[0.0, 0.0], [0.0, 2.0], [1.0, 1.0]])
    # per point: sqrt((9+16)/2), sqrt(4/2), 0
    expected = (np.sqrt(12.5) + np.sqrt(2.0) + 0.0) / 3
    assert velocity_rmse(pred, obs) == pytest.approx(expected, rel=1e-14)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 40), st.integers(1, 5), st.integers(0, 2**31 - 1))
def test_velocity_rmse_properties(n, d, seed):
    rng = np.random.default_rng(seed)
    p, o = rng.normal(size=(n, d)), rng.normal(size=(n, d))
    e = velocity_rmse(p, o)
    assert e >= 0 and velocity_rmse(o, p) == pytest.approx(e, rel=1e-14)
    assert velocity_rmse(p, p) == 0.0
    per_point = [np.sqrt(np.mean((p[i] - o[i]) ** 2)) for i in range(n)]
    assert e == pytest.approx(np.mean(per_point), rel=1e-12)
    # between the mean absolute difference and the global RMS (Jensen / power means)
    assert e <= np.sqrt(np.mean((p - o) ** 2)) * (1 + 1e-12)
    assert velocity_rmse(3.0 * p, 3.0 * o) == pytest.approx(3.0 * e, rel=1e-12)


def test_velocity_rmse_bad_input():
    with pytest.raises(ValueError, match="same shape"):
        velocity_rmse(np.zeros((3, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="predicted contains NaN"):
        velocity_rmse([[np.nan, 0.0]], [[0.0, 0.0]])
    with pytest.raises(ValueError, match="observed"):
        velocity_rmse(np.zeros((3, 2)), np.zeros((0, 2)))
    with pytest.raises(ValueError, match="predicted must have shape"):
        velocity_rmse(np.zeros((3, 2, 1)), np.zeros((3, 2, 1)))
    with pytest.raises(TypeError, match="predicted"):
        velocity_rmse("abc", np.zeros(3))


# ---------------------------------------------------------------- direction error

def test_direction_error_hand_computed():
    pred = np.array([[1.0, 0.0], [0.0, 2.0], [-1.0, 0.0], [1.0, 1.0]])
    obs = np.array([[5.0, 0.0], [3.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    expected = (0.0 + 1.0 + 2.0 + (1 - np.sqrt(0.5))) / 4
    assert direction_error(pred, obs) == pytest.approx(expected, rel=1e-14)


def test_direction_error_zero_vectors():
    z = np.zeros((1, 2))
    v = np.array([[1.0, 2.0]])
    assert direction_error(z, z) == 0.0  # both still: agree
    assert direction_error(z, v) == 1.0  # one still: counted as orthogonal
    assert direction_error(v, z) == 1.0
    tiny = np.array([[1e-9, 0.0]])
    assert direction_error(tiny, -v) > 1.0  # exact-zero rule by default
    assert direction_error(tiny, -v, zero_tol=1e-6) == 1.0
    with pytest.raises(ValueError, match="zero_tol"):
        direction_error(v, v, zero_tol=-1.0)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 40), st.integers(2, 5), st.integers(0, 2**31 - 1))
def test_direction_error_properties(n, d, seed):
    rng = np.random.default_rng(seed)
    p, o = rng.normal(size=(n, d)), rng.normal(size=(n, d))
    scale = rng.uniform(0.1, 10.0, size=(n, 1))
    e = direction_error(p, o)
    assert 0.0 <= e <= 2.0
    assert direction_error(o, p) == pytest.approx(e, rel=1e-12)
    assert direction_error(scale * p, o) == pytest.approx(e, rel=1e-9, abs=1e-12)  # speed-invariant
    assert direction_error(p, p) == pytest.approx(0.0, abs=1e-12)
    assert direction_error(-p, p) == pytest.approx(2.0, rel=1e-12)
    # rotation invariance
    q, _ = np.linalg.qr(rng.normal(size=(d, d)))
    assert direction_error(p @ q, o @ q) == pytest.approx(e, rel=1e-9, abs=1e-12)


def test_direction_error_bad_input():
    with pytest.raises(ValueError, match="same shape"):
        direction_error(np.ones((3, 2)), np.ones((3, 3)))
    with pytest.raises(ValueError, match="observed contains NaN"):
        direction_error(np.ones((1, 2)), [[np.inf, 1.0]])


# ---------------------------------------------------------------- DTW

def test_dtw_hand_computed():
    a = np.array([0.0, 1.0, 2.0])
    b = np.array([0.0, 2.0])
    # optimal path (0,0)->(1,0 or 1,1)->(2,1): costs 0 + 1 + 0
    assert dtw_distance(a, b) == pytest.approx(1.0)
    assert dtw_distance(a, b, normalize=True) == pytest.approx(1.0 / 3)
    # a repeated sample costs nothing: DTW absorbs the time shift
    assert dtw_distance([0.0, 0.0, 1.0, 2.0], [0.0, 1.0, 2.0, 2.0]) == 0.0


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 12), st.integers(1, 12), st.integers(1, 3), st.integers(0, 2**31 - 1))
def test_dtw_matches_brute_force(n, m, d, seed):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(n, d)), rng.normal(size=(m, d))
    ref, length = dtw_reference(a, b)
    assert dtw_distance(a, b) == pytest.approx(ref, rel=1e-12, abs=1e-12)
    assert dtw_distance(a, b, normalize=True) == pytest.approx(ref / length, rel=1e-12, abs=1e-12)
    assert max(n, m) <= length <= n + m - 1


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 30), st.integers(1, 30), st.integers(0, 2**31 - 1))
def test_dtw_invariances(n, m, seed):
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(n, 2)), rng.normal(size=(m, 2))
    d = dtw_distance(a, b)
    assert dtw_distance(b, a) == pytest.approx(d, rel=1e-12, abs=1e-12)
    assert dtw_distance(a, a) == 0.0
    assert dtw_distance(a, a, normalize=True) == 0.0
    shift = rng.normal(size=2)
    assert dtw_distance(a + shift, b + shift) == pytest.approx(d, rel=1e-9, abs=1e-12)
    # bounded by the point-wise sum when lengths agree (the diagonal is one warping path)
    if n == m:
        assert d <= np.sum(np.linalg.norm(a - b, axis=1)) * (1 + 1e-12)
    # at least the distance between the end points plus that between the start points
    lower = np.linalg.norm(a[0] - b[0]) + (np.linalg.norm(a[-1] - b[-1]) if n + m > 2 else 0.0)
    assert d >= lower * (1 - 1e-12)


def test_dtw_bad_input():
    with pytest.raises(ValueError, match="same number of dimensions"):
        dtw_distance(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="b needs at least 1"):
        dtw_distance(np.zeros((3, 2)), np.zeros((0, 2)))
    with pytest.raises(ValueError, match="a contains NaN"):
        dtw_distance([[np.nan, 0.0]], [[0.0, 0.0]])
    with pytest.raises(ValueError, match="a must have shape"):
        dtw_distance(np.zeros((2, 2, 2)), np.zeros((2, 2)))


# ---------------------------------------------------------------- swept error area

def test_sea_rectangle():
    # two parallel lines 3 apart, 10 long: the swept area is the 10 x 3 rectangle
    x = np.column_stack([np.linspace(0, 10, 11), np.zeros(11)])
    y = x + [0.0, 3.0]
    assert swept_error_area(x, y) == pytest.approx(30.0, rel=1e-12)
    assert swept_error_area(y, x) == pytest.approx(30.0, rel=1e-12)
    # different sampling of the same lines gives the same area
    y_coarse = np.column_stack([np.linspace(0, 10, 4), np.full(4, 3.0)])
    assert swept_error_area(x, y_coarse) == pytest.approx(30.0, rel=1e-12)
    assert swept_error_area(x, y_coarse, n_points=57) == pytest.approx(30.0, rel=1e-12)
    assert swept_error_area(x, x) == 0.0


def test_sea_triangle_and_trapezoid():
    # reproduction fans out from a common start: a triangle of base 4 and height 8
    x = np.column_stack([np.linspace(0, 8, 9), np.zeros(9)])
    y = np.column_stack([np.linspace(0, 8, 9), np.linspace(0, 4, 9)])
    assert swept_error_area(x, y) == pytest.approx(0.5 * 8 * 4, rel=1e-12)
    # a single concave quadrilateral: the shoelace area is exact
    a = np.array([[0.0, 0.0], [4.0, 0.0]])
    b = np.array([[0.0, 3.0], [1.0, 1.0]])
    assert swept_error_area(a, b) == pytest.approx(polygon_area([a[0], a[1], b[1], b[0]]), rel=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 30), st.integers(2, 30), st.integers(0, 2**31 - 1))
def test_sea_properties(n, m, seed):
    rng = np.random.default_rng(seed)
    a = np.cumsum(rng.normal(size=(n, 2)), axis=0)
    b = np.cumsum(rng.normal(size=(m, 2)), axis=0)
    e = swept_error_area(a, b)
    assert e >= 0
    assert swept_error_area(b, a) == pytest.approx(e, rel=1e-12, abs=1e-12)
    theta = rng.uniform(0, 2 * np.pi)
    rot = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    shift = rng.normal(size=2)
    assert swept_error_area(a @ rot.T + shift, b @ rot.T + shift) == pytest.approx(e, rel=1e-9, abs=1e-9)
    assert swept_error_area(2 * a, 2 * b) == pytest.approx(4 * e, rel=1e-9, abs=1e-9)
    # per-quad brute force on the resampled trajectories
    T = max(n, m)
    s = np.linspace(0, 1, T)
    ra = np.column_stack([np.interp(s, np.linspace(0, 1, n), a[:, k]) for k in range(2)])
    rb = np.column_stack([np.interp(s, np.linspace(0, 1, m), b[:, k]) for k in range(2)])
    ref = sum(polygon_area([ra[t], ra[t + 1], rb[t + 1], rb[t]]) for t in range(T - 1))
    assert e == pytest.approx(ref, rel=1e-9, abs=1e-9)


def test_sea_three_dimensions():
    # the rectangle, tilted into 3-D: planar convex quadrilaterals keep their area
    x = np.column_stack([np.linspace(0, 10, 11), np.zeros(11), np.zeros(11)])
    y = x + [0.0, 3.0, 4.0]
    assert swept_error_area(x, y) == pytest.approx(50.0, rel=1e-12)
    rng = np.random.default_rng(3)
    a = np.cumsum(rng.normal(size=(20, 2)), axis=0)
    b = a + rng.uniform(0.5, 1.0, size=2)  # translated copy: every quadrilateral is a parallelogram
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    lift = lambda p: np.column_stack([p, np.zeros(len(p))]) @ q.T  # noqa: E731
    assert swept_error_area(lift(a), lift(b)) == pytest.approx(swept_error_area(a, b), rel=1e-9)


def test_sea_bad_input():
    with pytest.raises(ValueError, match="at least 2 dimensions"):
        swept_error_area(np.zeros(5), np.zeros(5))
    with pytest.raises(ValueError, match="a needs at least 2"):
        swept_error_area(np.zeros((1, 2)), np.zeros((5, 2)))
    with pytest.raises(ValueError, match="n_points"):
        swept_error_area(np.zeros((3, 2)), np.zeros((5, 2)), n_points=1)
    with pytest.raises(ValueError, match="same number of dimensions"):
        swept_error_area(np.zeros((3, 2)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="b contains NaN"):
        swept_error_area(np.zeros((3, 2)), np.full((5, 2), np.inf))


# ---------------------------------------------------------------- final-point error

def test_final_point_error():
    traj = np.array([[5.0, 5.0], [1.0, 1.0], [3.0, 4.0]])
    assert final_point_error(traj, [0.0, 0.0]) == pytest.approx(5.0)
    assert final_point_error(traj, [3.0, 4.0]) == 0.0
    assert final_point_error(np.array([2.0, -1.0]), [1.0]) == pytest.approx(2.0)  # 1-D trajectory
    with pytest.raises(ValueError, match="target must have shape"):
        final_point_error(traj, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="trajectory contains NaN"):
        final_point_error([[np.nan, 0.0]], [0.0, 0.0])
    with pytest.raises(ValueError, match="trajectory needs at least 1"):
        final_point_error(np.zeros((0, 2)), [0.0, 0.0])


def test_flight_errors():
    """Grasp-point distance and geodesic angle between flight states (..., 13); the
    quaternions' sign and norm do not matter."""
    rng = np.random.default_rng(0)
    truth = rng.standard_normal((4, 5, 13))
    truth[..., 3:7] /= np.linalg.norm(truth[..., 3:7], axis=-1, keepdims=True)
    dp = rng.standard_normal((4, 5, 3))
    rot = rng.uniform(-1.0, 1.0, (4, 5, 3))
    pred = truth.copy()
    pred[..., :3] += dp
    pred[..., 3:7] = -2.0 * quat_multiply(truth[..., 3:7], quat_exp(rot))
    pe, oe = flight_errors(pred, truth)
    assert pe.shape == oe.shape == (4, 5)
    np.testing.assert_allclose(pe, np.linalg.norm(dp, axis=-1), rtol=1e-12)
    np.testing.assert_allclose(oe, np.linalg.norm(rot, axis=-1), rtol=1e-7)
    with pytest.raises(ValueError, match="shape"):
        flight_errors(np.zeros((2, 13)), np.zeros((3, 13)))
    with pytest.raises(ValueError, match="13"):
        flight_errors(np.zeros((2, 12)), np.zeros((2, 12)))
