"""robots._catching_kernels.comes_into_palm against its numpy reference,
CatchJudge.comes_into_palm(compiled=False), on random flight states and hand poses."""

from types import SimpleNamespace

import numpy as np

from probmp.rotations import quat_exp, quat_to_matrix
from robots._catching_kernels import comes_into_palm
from robots.catch_judge import CatchJudge
from robots.throws import GRAVITY


def _stand_in(palm, look_back):
    """The attributes comes_into_palm's numpy path reads (no robot, planner or models to build)."""
    system = SimpleNamespace(settings=SimpleNamespace(look_back=look_back), _palm=palm)
    system._crossings = lambda O, X: CatchJudge._crossings(system, O, X)
    return system


def test_comes_into_palm_kernel_equals_its_numpy_reference():
    """The same answer for every pose, on hands placed where the flown-back object passes them (crossings
    through the palm and clear approaches both occur), with a segment (hammer-like) and a point (ball)."""
    rng = np.random.default_rng(0)
    n_hit = n_clear = 0
    for trial in range(60):
        m = 1 if trial % 4 == 0 else 9
        z = np.zeros(1) if m == 1 else np.linspace(-0.04, 0.05, 9)
        palm = (z, rng.uniform(-0.03, 0.03), rng.uniform(0.03, 0.06), rng.uniform(0.03, 0.06))
        look_back = rng.uniform(0.05, 0.15)
        q = rng.normal(size=4)
        state = np.concatenate([rng.uniform(-0.5, 0.5, 3), q / np.linalg.norm(q), rng.normal(0.0, 3.0, 3),
                                rng.normal(0.0, 5.0, 3)])
        X = np.tile(np.eye(4), (16, 1, 1))
        X[:, :3, :3] = quat_to_matrix(quat_exp(rng.normal(0.0, 2.0, (16, 3))))
        X[:, :3, 3] = state[:3] + rng.normal(0.0, 0.04, (16, 3))
        system = _stand_in(palm, look_back)
        ref = CatchJudge.comes_into_palm(system, X, state, compiled=False)
        got = comes_into_palm(state, X, look_back, GRAVITY, *palm)
        np.testing.assert_array_equal(got, ref)
        assert np.array_equal(CatchJudge.comes_into_palm(system, X, state), ref)   # the default: the kernel
        n_hit += int((~ref).sum())
        n_clear += int(ref.sum())
    assert n_hit > 50 and n_clear > 50



def test_grasp_window_kernel_equals_its_numpy_reference():
    """The same window for every pose, on hands at demonstrated grasps of the object's frame at the catch
    (perturbed), for a handle (hammer), a body with its upside-down symmetry (bottle) and the ball; hands in
    the volume for part of the window, for all of it and for none of it all occur."""
    from robots.catch_judge import object_symmetries
    from robots.workspace import grasp_demonstrations

    rng = np.random.default_rng(1)
    seen = set()
    for obj in ("hammer", "bottle_half", "ball"):
        symmetries = object_symmetries(obj)
        system = SimpleNamespace(settings=SimpleNamespace(window_span=0.02, dt=0.001), obj=obj, symmetries=symmetries)
        system._window = CatchJudge._window_constants(system)
        system._in_region = lambda rel, tol_pos, tol_deg: CatchJudge._in_region(system, rel, tol_pos, tol_deg)
        G = grasp_demonstrations(obj, 40, random_state=2)
        for trial in range(20):
            q = rng.normal(size=4)
            speed = 3.0 if trial % 3 else 0.05        # thrown, or nearly still (in the volume all the window)
            state = np.concatenate([rng.uniform(-0.5, 0.5, 3), q / np.linalg.norm(q), rng.normal(0.0, speed, 3),
                                    rng.normal(0.0, 5.0 * speed / 3.0, 3)])
            O = np.eye(4)
            O[:3, :3], O[:3, 3] = quat_to_matrix(state[3:7][None])[0], state[:3]
            F = symmetries[trial % len(symmetries)]
            X = O @ F @ G[rng.choice(len(G), 8)]
            X[:, :3, 3] += rng.normal(0.0, 0.01, (8, 3))
            ref = CatchJudge.grasp_window(system, X, state, compiled=False)
            got = CatchJudge.grasp_window(system, X, state)
            np.testing.assert_array_equal(got, ref)
            seen.update(np.where(ref == 0, "none", np.where(ref >= 0.041 - 1e-9, "all", "part")).tolist())
    assert seen == {"none", "part", "all"}


def test_control_step_kernel_equals_the_loops_separate_calls():
    """robots._catching_kernels.control_step gives the numbers of the loop's separate calls (the reach's
    remaining fraction and target, the coupling's τ, the finger rate function, Hand.step, TimedReach.step)
    bit for bit, the reach's command updated alike: timed and untimed reaches, T past, within tau_min and
    ahead, a zero relative velocity, closures and rates clipped at both ends."""
    from ds.cds import CoupledDS, reach_grasp_demonstrations
    from ds.timed import TimedReach
    from robots._catching_kernels import control_step
    from robots.hand import HANDS

    H, F = reach_grasp_demonstrations(6, random_state=0)
    cds = CoupledDS.from_demonstrations(H, F, 0.01, alpha=8.0, max_iter=30, random_state=0)
    rate = cds.finger_rate_function()
    assert rate.kernel_arguments is not None and cds.finger_rate_function(compiled=False).kernel_arguments is None
    hand = HANDS["icub"]
    rng = np.random.default_rng(2)
    dt = 0.001
    seen = set()
    for trial in range(120):
        kw = dict(exponent=rng.uniform(1.0, 3.0), max_speed=1.5, max_acceleration=25.0, timed=trial % 5 != 0,
                  gain=4.0, tau_min=rng.uniform(0.02, 0.08))
        new, ref = TimedReach(cds.master, **kw), TimedReach(cds.master, **kw)
        assert new.kernel_arguments() is None        # no target yet
        start = rng.normal(0.0, 0.3, 3)
        new.reset(start)
        ref.reset(start)
        target, tv, t0 = rng.normal(0.0, 0.3, 3), rng.normal(0.0, 1.0, 3), rng.uniform(0.0, 1.0)
        T = t0 + rng.choice([-0.05, 0.01, 0.3])
        new.set_target(target, T, t0, tv)
        ref.set_target(target, T, t0, tv)
        w = np.zeros(3) if trial % 7 == 0 else rng.normal(0.0, 3.0, 3)
        T_arr, lag, speed = T + rng.normal(0.0, 0.02), rng.uniform(0.0, 0.1), rng.uniform(0.5, 2.0)
        c = float(rng.choice([0.0, 1.0, rng.uniform(0.0, 1.0)]))
        x = target + rng.normal(0.0, 0.2, 3)
        for k in range(4):
            t = t0 + k * dt
            g = ref.remaining_fraction(T - t)
            tau = T_arr - t + g * float((x - ref.target_at(t)) @ w) / max(float(w @ w), 1e-9)
            r = rate(c, speed * max(tau - lag, 0.0))
            c_ref = hand.step(c, r, dt)
            v_ref = ref.step(x, t, dt)
            c_new, v = control_step(x, t, dt, c, T, T_arr, w, lag, speed, hand.max_rate, rate.kernel_arguments,
                                    new.kernel_arguments())
            assert c_new == c_ref
            np.testing.assert_array_equal(v, v_ref)
            np.testing.assert_array_equal(new.command_, ref.command_)
            seen.add(("clipped rate" if abs(r) > hand.max_rate else "rate", c_ref in (0.0, 1.0)))
            c = c_new
            x = x + dt * v
    assert {a for a, _ in seen} == {"rate", "clipped rate"} and {b for _, b in seen} == {True, False}, seen
