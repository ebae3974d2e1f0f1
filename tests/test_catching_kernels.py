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
