"""Tests of the embedded handwriting-like demonstrations (ds.datasets.embedded)."""

import numpy as np
import pytest

import ds.datasets.embedded as embedded
from ds.datasets import LasaShape, embedded_names, lasa_names, load_embedded


def test_names():
    single, multi, everything = embedded_names("single"), embedded_names("multi"), embedded_names()
    assert single == ["Arc", "Hook", "Wave", "Corner"] and multi == ["Fork"]
    assert everything == single + multi
    assert not set(everything) & set(lasa_names())  # never mistaken for a LASA shape
    embedded_names().append("x")  # a copy
    assert len(embedded_names()) == 5
    with pytest.raises(ValueError, match="kind"):
        embedded_names("double")
    with pytest.raises(ValueError, match="Wave"):  # lists the valid names
        load_embedded("wave")
    with pytest.raises(ValueError, match="embedded shapes"):
        load_embedded("Angle")


@pytest.mark.parametrize("name", embedded_names())
def test_every_shape_is_valid_lasa_layout(name):
    shape = load_embedded(name)
    assert isinstance(shape, LasaShape)
    assert shape.name == name and shape.source == "embedded" and shape.n_demos == 7
    np.testing.assert_array_equal(shape.target, [0.0, 0.0])
    np.testing.assert_allclose(shape.dt, np.mean(shape.demo_dts), rtol=1e-12)
    assert len(set(shape.demo_dts)) == 7  # every demonstration has its own duration
    starts = np.stack([p[0] for p in shape.positions])
    for pos, vel, acc, t, dt in zip(shape.positions, shape.velocities, shape.accelerations,
                                    shape.times, shape.demo_dts):
        assert pos.shape == vel.shape == acc.shape == (1000, 2) and t.shape == (1000,)
        assert np.all(np.isfinite(pos)) and np.all(np.isfinite(vel)) and np.all(np.isfinite(acc))
        assert t[0] == 0 and 2.5 < t[-1] < 4.5  # LASA's durations: 2.5-4.7 s
        np.testing.assert_allclose(np.diff(t), dt, rtol=1e-9)
        # LASA's conventions: the velocity is the forward difference, the last one zero
        speed = np.linalg.norm(vel, axis=1)
        np.testing.assert_allclose(vel[:-1], np.diff(pos, axis=0) / dt, rtol=0, atol=1e-9 * speed.max())
        np.testing.assert_array_equal(vel[-1], 0.0)
        np.testing.assert_allclose(acc[:-1], np.diff(vel, axis=0) / dt, rtol=0, atol=1e-9 * np.abs(acc).max())
        np.testing.assert_array_equal(acc[-1], 0.0)
        # ends exactly at the target, at rest; starts at rest; LASA-like extent and speeds
        np.testing.assert_array_equal(pos[-1], 0.0)
        assert speed[0] < 0.01 * speed.max() and speed[-2] < 0.01 * speed.max()
        span = np.ptp(pos, axis=0).max()
        assert 25 < span < 80 and 10 < speed.max() < 120
        # smooth strokes: no jumps between samples
        assert np.abs(np.diff(vel[:-1], axis=0)).max() < 0.05 * speed.max()
    # human-like variability: the starts of one pattern differ by units, not by noise or
    # by the whole shape (Fork: demonstrations 1-4 and 5-7 follow two patterns)
    for group in ([starts[:4], starts[4:]] if name == "Fork" else [starts]):
        spread = np.linalg.norm(group - group.mean(axis=0), axis=1)
        assert 0.5 < spread.max() < 15


def test_single_pattern_demos_follow_one_path():
    """The 7 demonstrations of a single-pattern shape stay close to each other (same
    pattern), while those of the multi-pattern Fork come from two different sides."""
    for name in embedded_names("single"):
        pos = load_embedded(name).positions
        mid = np.stack([p[500] for p in pos])
        assert np.linalg.norm(mid - mid.mean(axis=0), axis=1).max() < 12
    starts = np.stack([p[0] for p in load_embedded("Fork").positions])
    assert np.all(starts[:4, 0] < -10) and np.all(starts[4:, 0] > 10)


def test_deterministic_and_fresh_copies():
    first = load_embedded("Wave")
    first.positions[0][:] = 1e9
    first.velocities.clear()
    first.target[:] = 5.0
    embedded._generate.cache_clear()  # generate again from scratch
    again = load_embedded("Wave")
    np.testing.assert_array_equal(again.target, 0.0)
    assert len(again.velocities) == 7
    # the same arrays as on the machine where the module was written (round-off aside)
    np.testing.assert_allclose(again.positions[0][0], [35.14444735295428, 35.63559732373372], rtol=1e-9)
    assert again.demo_dts[0] == pytest.approx(0.002719217162339706, rel=1e-12)
    np.testing.assert_allclose(np.abs(again.velocities[3]).max(), 65.21979703456651, rtol=1e-9)
    np.testing.assert_allclose(load_embedded("Fork").positions[0][0], [-33.936174912309596, 30.758364910701754],
                               rtol=1e-9)
    twice = load_embedded("Wave")
    for a, b in zip(again.positions + again.velocities, twice.positions + twice.velocities):
        np.testing.assert_array_equal(a, b)


def test_generate_demonstration_uses_only_uniform_draws():
    """Two generators with the same seed give the same demonstration; another seed differs."""
    pattern = ((10.0, 30.0), (-5.0, 20.0), (0.0, 0.0))
    p1, dt1 = embedded.generate_demonstration(pattern, np.random.Generator(np.random.PCG64(3)))
    p2, dt2 = embedded.generate_demonstration(pattern, np.random.Generator(np.random.PCG64(3)))
    p3, dt3 = embedded.generate_demonstration(pattern, np.random.Generator(np.random.PCG64(4)))
    np.testing.assert_array_equal(p1, p2)
    assert dt1 == dt2 and dt1 != dt3 and not np.allclose(p1, p3)
    np.testing.assert_array_equal(p1[-1], 0.0)


def test_seds_learns_an_embedded_shape():
    """The set serves SEDS: a certified model whose rollouts from the test starts reach the target."""
    from ds.metrics import velocity_rmse
    from ds.seds import SEDS

    shape = load_embedded("Hook")
    X = [p[::5] for p in shape.positions]
    V = [v[::5] for v in shape.velocities]
    model = SEDS(n_components=6, random_state=0).fit(X[:4], V[:4])
    assert model.certificate() < 0
    peak = max(np.linalg.norm(v, axis=1).max() for v in V)
    assert velocity_rmse(model.predict(np.concatenate(X[4:])), np.concatenate(V[4:])) < 0.3 * peak
    paths = model.rollout(np.stack([x[0] for x in X[4:]]), dt=5 * shape.dt, n_steps=2000)
    assert np.linalg.norm(paths[:, -1], axis=1).max() < 0.5
