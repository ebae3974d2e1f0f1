"""Throw simulator and mocap sensor: physics invariants, reproducibility, sensor statistics."""

import dataclasses

import numpy as np
import pytest

from probmp.rotations import quat_angle, quat_to_matrix
from robots.throws import GRAVITY, OBJECTS, MocapSensor, make_dataset, simulate_throws


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_inertia_not_diagonal_and_grasp_off_com(name):
    spec = OBJECTS[name]
    I = spec.inertia
    np.testing.assert_allclose(I, I.T)
    assert np.all(np.linalg.eigvalsh(I) > 0)
    if name != "ball":
        assert np.max(np.abs(I - np.diag(np.diag(I)))) > 1e-3 * np.max(np.diag(I))
        assert np.linalg.norm(spec.grasp_offset) > 0.05


def test_torque_free_drag_free_body_conserves_momentum_and_energy():
    spec = dataclasses.replace(OBJECTS["racket"], drag_area=(0.0, 0.0, 0.0), drag_torque=0.0)
    throws = simulate_throws(spec, 3, duration=1.0, rate=100, random_state=1)
    I = spec.inertia
    r = np.asarray(spec.grasp_offset)
    for th in throws:
        R = quat_to_matrix(th.quaternion)
        L_world = np.einsum("tij,jk,tk->ti", R, I, th.omega)
        np.testing.assert_allclose(L_world, np.broadcast_to(L_world[0], L_world.shape), atol=1e-6 * np.abs(L_world).max())
        energy = np.einsum("ti,ij,tj->t", th.omega, I, th.omega)
        np.testing.assert_allclose(energy, energy[0], rtol=1e-6)
        # centre of mass on a parabola
        t = th.t[:, None]
        com_pred = th.com[0] + (th.velocity[0] - R[0] @ np.cross(th.omega[0], r)) * t + 0.5 * GRAVITY * t ** 2
        np.testing.assert_allclose(th.com, com_pred, atol=1e-9)
        # grasp point rigidly attached
        np.testing.assert_allclose(np.linalg.norm(th.position - th.com, axis=1), np.linalg.norm(r), atol=1e-9)
        # the finite-difference velocity of the grasp point matches
        fd = np.gradient(th.position, th.t, axis=0)
        assert np.median(np.linalg.norm(fd - th.velocity, axis=1)) < 0.02


def test_drag_slows_the_flight_and_slosh_damps_the_spin():
    x0 = np.array([[0, 0, 1.5, 4.0, 0.0, 3.0, 1, 0, 0, 0, 0.0, 8.0, 0.0]])
    ball = simulate_throws("ball", 1, duration=0.8, initial_state=x0)[0]
    vacuum = simulate_throws(dataclasses.replace(OBJECTS["ball"], drag_area=(0.0, 0.0, 0.0)), 1, duration=0.8, initial_state=x0)[0]
    assert ball.position[-1, 0] < vacuum.position[-1, 0] - 0.01
    half = simulate_throws("bottle_half", 1, duration=1.0, initial_state=x0)[0]
    assert np.linalg.norm(half.omega[-1]) < 0.6 * np.linalg.norm(half.omega[0])


def test_throws_reproducible_and_random():
    a = simulate_throws("hammer", 2, duration=0.3, random_state=5)
    b = simulate_throws("hammer", 2, duration=0.3, random_state=5)
    c = simulate_throws("hammer", 2, duration=0.3, random_state=6)
    np.testing.assert_array_equal(a[1].state, b[1].state)
    assert not np.allclose(a[1].state, c[1].state)
    assert a[0].state.shape == (len(a[0].t), 13)


def test_sensor_noise_drops_and_outliers():
    throws = simulate_throws("racket", 1, duration=1.0, rate=240, random_state=0)
    sensor = MocapSensor(rate=120, noise_position=2e-3, drop_rate=0.3, outlier_rate=0.05, random_state=3)
    ms = [sensor.measure(throws[0]) for _ in range(20)]
    m = ms[0]
    assert len(m.t) == 121 and np.allclose(np.diff(m.t), 1 / 120)
    valid = np.concatenate([x.valid for x in ms])
    assert abs(1 - valid.mean() - 0.3) < 0.05
    assert np.all(np.isnan(m.position[~m.valid])) and np.all(np.isfinite(m.position[m.valid]))
    outlier = np.concatenate([x.outlier for x in ms])
    assert 0.02 < outlier.sum() / valid.sum() < 0.08
    truth = throws[0].position[::2]
    err = np.concatenate([np.linalg.norm(x.position - truth, axis=1)[x.valid & ~x.outlier] for x in ms])
    assert 1.5e-3 < np.sqrt(np.mean(err ** 2) / 3) < 2.5e-3
    gross = np.concatenate([np.linalg.norm(x.position - truth, axis=1)[x.outlier] for x in ms])
    assert np.all(gross > 0.2)
    both = m.valid[1:] & m.valid[:-1]
    assert np.all(np.sum(m.quaternion[1:] * m.quaternion[:-1], axis=1)[both] >= 0)  # sign continuity
    clean = MocapSensor(rate=120, noise_rotation=np.deg2rad(0.5), random_state=0).measure(throws[0])
    ang = quat_angle(clean.quaternion, throws[0].quaternion[::2])
    assert np.deg2rad(0.3) < np.sqrt(np.mean(ang ** 2) / 3) < np.deg2rad(0.7)


def test_make_dataset_reproducible():
    th1, m1 = make_dataset("bottle_empty", 3, duration=0.4, random_state=11)
    th2, m2 = make_dataset("bottle_empty", 3, duration=0.4, random_state=11)
    for a, b in zip(m1, m2):
        np.testing.assert_array_equal(a.z, b.z)
    assert len(th1) == 3 and m1[0].z.shape == (len(m1[0].t), 7)


def test_bad_input():
    with pytest.raises(ValueError, match="obj"):
        simulate_throws("frisbee")
    with pytest.raises(ValueError, match="n_throws"):
        simulate_throws("ball", 0)
    with pytest.raises(ValueError, match="duration"):
        simulate_throws("ball", 1, duration=-1.0)
    with pytest.raises(ValueError, match="initial_state"):
        simulate_throws("ball", 2, initial_state=np.zeros((1, 13)))
    th = simulate_throws("ball", 1, duration=0.2, rate=100)[0]
    with pytest.raises(ValueError, match="rate"):
        MocapSensor(rate=70).measure(th)
    with pytest.raises(ValueError, match="drop_rate"):
        MocapSensor(rate=100, drop_rate=1.5).measure(th)
    with pytest.raises(TypeError, match="throw"):
        MocapSensor().measure(np.zeros(3))


def test_zero_quaternion_refused_not_nan():
    """Issue 13: a zero quaternion in initial_state raised nothing and gave NaN positions."""
    x0 = np.zeros((2, 13))
    x0[:, 2] = 1.5
    x0[:, 6] = 1.0
    x0[1, 6:10] = 0.0
    with pytest.raises(ValueError, match=r"initial_state\[:, 6:10\].*row 1"):
        simulate_throws("ball", 2, duration=0.2, initial_state=x0)
    x0[1, 6:10] = (0.0, 2.0, 0.0, 0.0)  # not unit: normalised, finite
    throws = simulate_throws("ball", 2, duration=0.2, initial_state=x0)
    assert all(np.all(np.isfinite(th.position)) for th in throws)
    np.testing.assert_allclose(throws[1].quaternion[0], [0.0, 1.0, 0.0, 0.0])


def test_sizes_bounded_and_types_checked():
    with pytest.raises(ValueError, match="duration"):
        simulate_throws("ball", 1, duration=1e300)
    with pytest.raises(TypeError, match="n_throws"):
        simulate_throws("ball", 2.0)
    with pytest.raises(ValueError, match="n_throws"):
        simulate_throws("ball", 2**62)
    with pytest.raises(TypeError, match="substeps"):
        simulate_throws("ball", 1, substeps=True)
    with pytest.raises(ValueError, match="rate"):
        simulate_throws("ball", 1, rate=float("nan"))
    with pytest.raises(ValueError, match="sim_rate"):
        make_dataset("ball", 1, sim_rate=-5.0)
    with pytest.raises(TypeError, match="sensor"):
        make_dataset("ball", 1, sensor="mocap")


def test_sensor_and_specs_checked_at_construction():
    with pytest.raises(ValueError, match="outlier_rate"):
        MocapSensor(outlier_rate=-0.1)
    with pytest.raises(TypeError, match="noise_position"):
        MocapSensor(noise_position="1mm")
    with pytest.raises(ValueError, match="rate"):
        MocapSensor(rate=0.0)
    with pytest.raises(ValueError, match="mass"):
        dataclasses.replace(OBJECTS["ball"], mass=0.0)
    with pytest.raises(ValueError, match="principal_inertia"):
        dataclasses.replace(OBJECTS["ball"], principal_inertia=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="drag_area"):
        dataclasses.replace(OBJECTS["ball"], drag_area=(1.0, 1.0))
    with pytest.raises(ValueError, match="omega_range"):
        dataclasses.replace(OBJECTS["ball"], omega_range=(5.0, 1.0))
    th = simulate_throws("ball", 1, duration=0.2, rate=100)[0]
    with pytest.raises(ValueError, match="quaternion"):
        dataclasses.replace(th, quaternion=th.quaternion[:-1])
    with pytest.raises(ValueError, match="position"):
        dataclasses.replace(th, position=np.full_like(th.position, np.nan))
    m = MocapSensor(rate=100).measure(th)
    with pytest.raises(ValueError, match="valid"):
        dataclasses.replace(m, valid=m.valid.astype(int))


def test_failed_measure_leaves_sensor_unchanged():
    """A sensor whose field was set to a bad value after construction refuses to measure and
    draws no random numbers: fixing the field gives the same frames as a fresh sensor."""
    th = simulate_throws("ball", 1, duration=0.2, rate=100, random_state=0)[0]
    sensor = MocapSensor(rate=100, random_state=3)
    sensor.drop_rate = 2.0
    with pytest.raises(ValueError, match="drop_rate"):
        sensor.measure(th)
    sensor.drop_rate = 0.0
    np.testing.assert_array_equal(sensor.measure(th).position, MocapSensor(rate=100, random_state=3).measure(th).position)


def test_module_imports_without_drake():
    """robots.throws is numpy only: importing it (and robots) loads no Drake module."""
    import subprocess
    import sys
    code = "import sys, robots.throws; print(any(m == 'pydrake' or m.startswith('pydrake.') for m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
