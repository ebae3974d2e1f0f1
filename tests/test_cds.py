"""Tests of ds.cds.CoupledDS: certified parts, fingers consistent under a target jump, model files."""

import numpy as np
import pytest

import probmp.io
from ds.cds import CoupledDS, reach_grasp_demonstrations


@pytest.fixture(scope="module")
def cds():
    H, F = reach_grasp_demonstrations(6, random_state=0)
    return CoupledDS.from_demonstrations(H, F, 0.01, alpha=8.0, max_iter=30, random_state=0)


def test_master_and_slave_certified(cds):
    m, s = cds.certificates()
    assert m < 0 and s < 0
    assert cds.master.certificate() <= -cds.master.margin_


def test_coupling_opens_far_and_closes_at_target(cds):
    psi = cds.desired_fingers([0.0, 0.3])[:, 0]
    assert psi[0] > 0.9 and psi[1] < 0.2


def test_rollout_converges_to_closed_hand(cds):
    X = cds.rollout(np.array([0.4, 0.1, -0.2, 0.3]), 0.01, 800)
    np.testing.assert_allclose(X[-1], cds.attractor(), atol=0.03)
    assert X[:, 3].min() < 0.2            # the fingers open during the reach


def test_fingers_reopen_when_target_jumps(cds, tmp_path):
    """Mid-reach the target jumps (the catch point re-planned): the fingers re-open, then close in time."""
    x, c, dt = np.array([0.3, 0.0, 0.1]), np.array([0.3]), 0.005
    target = np.zeros(3)
    log = []
    for k in range(600):
        if k == 150:
            target = np.array([0.25, 0.2, 0.0])
        e = x - target
        x = x + dt * 4.0 * cds.master.predict((cds.master.target_ + e)[None])[0]
        c = np.clip(c + dt * cds.finger_velocity(e[None], c[None])[0], 0, 1)
        log.append((np.linalg.norm(x - target), c[0]))
    d, cl = np.array(log).T
    assert cl[149] > 0.7                       # closing as the hand neared the first target
    assert cl[150:300].min() < 0.3             # re-opened after the jump
    assert cl[-1] > 0.9 and d[-1] < 0.01       # closed again at the new target
    # closure follows the distance: never closed while still far
    assert np.all(cl[(d > 0.15) & (np.arange(600) > 200)] < 0.5)


def test_model_file_round_trip(cds, tmp_path):
    loaded = probmp.io.load(probmp.io.save(cds, tmp_path / "cds"))
    X = np.random.default_rng(0).normal(size=(5, 4)) * 0.2
    np.testing.assert_array_equal(loaded.predict(X), cds.predict(X))


def test_bad_input(cds):
    with pytest.raises(ValueError, match="X"):
        cds.predict(np.full((2, 4), np.nan))
    with pytest.raises(ValueError, match="x_m"):
        cds.finger_velocity(np.ones((2, 2)), np.ones((2, 1)))
    with pytest.raises(TypeError, match="master"):
        CoupledDS(None, cds.coupling, cds.slave)
    with pytest.raises(ValueError, match="hand"):
        CoupledDS.from_demonstrations([np.full((5, 3), np.nan)], [np.ones((5, 1))], 0.01)


def test_finger_rate_function_equals_the_loops_numpy_path(cds):
    """finger_rate_function's compiled kernel (ds._cds_kernels.finger_rate) gives the numbers of np.interp on
    the tabulated coupling and the compiled single-point field of the slave bit for bit (the catching loop's
    path before it), its numpy reference (compiled=False) the same to rounding, and finger_velocity's at Φ
    on the grid; beyond phi_max the coupling is Ψ(phi_max)."""
    from ds.timed import single_point_field

    rng = np.random.default_rng(3)
    fast, ref = cds.finger_rate_function(), cds.finger_rate_function(compiled=False)
    grid = np.linspace(0.0, 1.0, 401)
    psi = cds.desired_fingers(grid)[:, 0]
    f = single_point_field(cds.slave)
    c_star = cds.slave.target_.copy()
    for c, phi in zip(rng.uniform(-0.1, 1.1, 300), np.concatenate([rng.uniform(0.0, 1.5, 290), [0.0, 1.0] * 5])):
        loop = cds.alpha * f(c_star + cds.beta * (np.array([c]) - np.interp(min(phi, 1.0), grid, psi)))[0]
        assert fast(c, phi) == loop
        assert abs(ref(c, phi) - loop) <= 1e-13 * max(1.0, abs(loop))
    # at a tabulated distance the interpolation is the coupling itself: finger_velocity at a hand that far
    x_m = np.array([[0.0, grid[37], 0.0]])
    np.testing.assert_allclose(fast(0.4, grid[37]), cds.finger_velocity(x_m, [[0.4]])[0, 0], rtol=1e-12)
    assert fast(0.4, 3.0) == fast(0.4, 1.0)
    with pytest.raises(ValueError, match="n_grid"):
        cds.finger_rate_function(n_grid=1)
    with pytest.raises(ValueError, match="phi_max"):
        cds.finger_rate_function(phi_max=-1.0)
