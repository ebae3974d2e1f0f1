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
