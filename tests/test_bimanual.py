"""robots.bimanual, robots.bimanual_execution: the learning phase, the separated and holistic architectures, the sequencer.

One small setup (3 demonstrations per skill, SEDS without refinement) serves every test.
"""

import numpy as np
import pytest

from robots.bimanual import PERIODIC_R, Modulation, analyse, periodicity, segments
from robots.bimanual_execution import Sequencer, blend_poses, evaluate_execution, simulate_in_plant
from robots.bimanual_experiment import TAUGHT, reachable, teach_and_learn
from robots.dual_arm import Stick

JUMP_BOUND = 0.5        # [rad/s] largest joint-velocity change per 20 ms control step


@pytest.fixture(scope="module")
def setup():
    return teach_and_learn(n_demos=3, random_state=0, refine=False)


def test_detection_is_right_on_every_taught_demonstration(setup):
    for name, demos in setup["demos"].items():
        kind, guide = TAUGHT[name]
        for d in demos:
            a = analyse(d, setup["arms"])
            assert a.guide == guide, (name, a.variance)
            assert a.periodic == (kind == "periodic"), (name, a.r_peak, a.return_ratio)
            assert len(a.segments) == {"discrete": 1, "periodic": 1, "sequence": 2}[kind], (name, a.segments)
        skill = setup["skills"][name]
        assert skill.guide == guide and skill.periodic == (kind == "periodic")
    assert len(setup["skills"]["lift_and_place"].primitives) == 2


def test_detection_is_right_on_skills_drawn_with_other_parameters(setup):
    from robots.bimanual_experiment import detection_study

    det = detection_study(setup["tutor"], n_random=3, random_state=5)
    assert [r["correct"] for r in det["random"]] == [True] * 3, det["random"]
    assert len({r["kind"] for r in det["random"]}) >= 2        # the draws cover more than one kind


def test_the_periodicity_test_separates_a_cycle_from_a_reach():
    t = np.arange(0, 6, 0.02)
    cycle = np.c_[0.03 * np.cos(4 * t), 0.03 * np.sin(4 * t), 0 * t]
    s = np.clip(t / 3, 0, 1)
    reach = np.c_[0.05 * (10 * s**3 - 15 * s**4 + 6 * s**5), 0 * t, 0 * t]
    assert periodicity(cycle, 0.02)[0] > PERIODIC_R
    assert periodicity(reach, 0.02)[0] < PERIODIC_R
    two = np.r_[reach[:200], reach[199] + np.c_[0 * t[:200], reach[:200, :1], 0 * t[:200]]]
    assert len(segments(two, 0.02)) == 2 and len(segments(reach, 0.02)) == 1


# a new placement (shifted 1.4 cm, turned 4 degrees, scaled 1.15) at twice the speed
NEW = Modulation(speed=2.0, shift=(0.006, -0.011, -0.006), angle=np.radians(4.0), scale=1.15)


@pytest.mark.parametrize("name", ["lift", "stir"])
def test_separated_keeps_the_stick_at_a_new_placement_and_beats_the_holistic(setup, name):
    seq, arms, stick = setup["sequencer"], setup["arms"], setup["tutor"].stick
    probe = seq.run([(name, NEW)], setup["open_loop"], check_reach=False)
    assert reachable(arms, probe.T_cmd)
    sep = evaluate_execution(seq.run([(name, NEW)], setup["separated"]), arms, stick)
    hol = evaluate_execution(seq.run([(name, NEW)], setup["holistic"]), arms, stick)
    assert np.median(sep["tool_error_mm"]) <= 5.0
    assert np.median(hol["tool_error_mm"]) >= 2 * np.median(sep["tool_error_mm"])
    assert np.median(sep["guide_error_mm"]) < 1.0 < np.median(hol["guide_error_mm"])
    assert sep["joint_limit_violations"] == 0


def test_speed_modulation_scales_the_duration(setup):
    seq = setup["sequencer"]
    slow = seq.run([("lift", Modulation(speed=0.5))], setup["separated"])
    fast = seq.run([("lift", Modulation(speed=2.0))], setup["separated"])
    ratio = fast.t[-1] / slow.t[-1]
    assert 0.2 < ratio < 0.4                        # 1/4 but for the fixed speed ramps and the tail


def test_two_primitives_in_sequence_and_a_mid_skill_placement_change_are_smooth(setup):
    seq, arms, stick = setup["sequencer"], setup["arms"], setup["tutor"].stick
    new = Modulation(shift=(0.008, -0.008, -0.005))
    signal = lambda t, k: new if t >= 1.0 else None          # noqa: E731
    ex = seq.run(["lift_and_place"], setup["separated"], signal=signal)
    ev = evaluate_execution(ex, arms, stick)
    assert len(ex.switches) == 2                            # the second primitive started
    skill = setup["skills"]["lift_and_place"]
    assert np.linalg.norm(ex.xi[-1] - skill.primitives[1].attractor()) <= seq.tol + 1e-9
    assert np.allclose(ex.modulation[-1, 1:4], new.shift, atol=1e-3)   # the new placement was followed
    assert ev["max_velocity_jump"] < JUMP_BOUND
    assert np.median(ev["tool_error_mm"]) < 5.0
    jump = evaluate_execution(seq.run(["lift_and_place"], setup["separated"], signal=signal,
                                      filter_modulation=False), arms, stick)
    assert jump["max_velocity_jump"] > 4 * JUMP_BOUND       # unfiltered, the same change is a jump


def test_the_executed_motion_holds_the_stick_in_the_drake_plant(setup):
    seq, arms, stick = setup["sequencer"], setup["arms"], setup["tutor"].stick
    ex = seq.run(["lift"], setup["separated"])
    sim = simulate_in_plant(ex, arms)
    ev = evaluate_execution(sim, arms, stick)
    assert max(np.abs(sim.Q[a] - ex.Q[a]).max() for a in ("right", "left")) < 0.05
    assert np.median(ev["tool_error_mm"]) < 5.0


def test_bad_input_is_refused(setup):
    seq = setup["sequencer"]
    with pytest.raises(ValueError, match="reachable"):
        seq.run([("lift", Modulation(shift=(0.0, 0.0, 0.1)))], setup["separated"])
    with pytest.raises(ValueError, match="speed"):
        seq.run([("lift", Modulation(speed=0.0))], setup["separated"])
    with pytest.raises(ValueError, match="speed"):
        Modulation(speed=-1.0)
    with pytest.raises(ValueError, match="unknown skill 'juggle'"):
        seq.run(["lift", "juggle"], setup["separated"])
    with pytest.raises(TypeError, match="skills"):
        Sequencer({"lift": 3})


def test_stick_errors_and_pose_blending(setup):
    arms, stick = setup["arms"], setup["tutor"].stick
    T = {a: arms.fk(a, setup["demos"]["lift"][0].q_right if a == "right" else setup["demos"]["lift"][0].q_left)
         for a in ("right", "left")}
    dist, ang = stick.errors(T["right"], T["left"])
    assert np.median(dist) < 1e-3 and np.median(ang) < 1e-2    # the tutor's recordings hold the stick
    moved = T["right"].copy()
    moved[:, :3, 3] += 0.01 * (T["right"][:, :3, 3] - T["left"][:, :3, 3]) / stick.length  # along the stick
    assert np.all(stick.errors(moved, T["left"])[0] > 1e-3)
    B = blend_poses(T["right"][0], T["right"], np.linspace(0, 1, len(T["right"])))
    np.testing.assert_allclose(B[0], T["right"][0], atol=1e-12)
    np.testing.assert_allclose(B[-1], T["right"][-1], atol=1e-12)
    with pytest.raises(ValueError, match="grip"):
        Stick(2 * np.eye(4))
