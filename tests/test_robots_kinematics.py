"""Robot models: URDFs from DH tables, forward kinematics, Jacobians, iCub DH frames, input checks."""

import numpy as np
import pytest

pytestmark = pytest.mark.robots

N_CONFIGS = 1000


@pytest.fixture(scope="module")
def arms():
    import robots

    return {name: robots.load(name) for name in ("kuka_lwr4", "barrett_wam")}


@pytest.fixture(scope="module")
def icub():
    import robots

    return robots.load("icub")


def test_import_robots_does_not_import_drake():
    import subprocess
    import sys

    code = "import sys, robots; assert 'pydrake' not in sys.modules, 'pydrake imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("name", ["kuka_lwr4", "barrett_wam"])
def test_urdf_files_are_generated_from_the_dh_tables(name):
    from robots.models import URDF_FILES
    from robots.models.generate import make_urdf

    assert URDF_FILES[name].read_text() == make_urdf(name), "run python -m robots.models.generate"


@pytest.mark.parametrize("name", ["kuka_lwr4", "barrett_wam"])
def test_drake_fk_equals_dh_formulas_at_1000_configurations(arms, name):
    from robots.dh import dh_fk

    robot = arms[name]
    Q = robot.random_configurations(N_CONFIGS, random_state=0)
    T_dh = dh_fk(name, Q)
    # Drake's own kinematics of the URDF
    plant, ctx = robot.plant, robot.plant.CreateDefaultContext()
    ee = plant.GetFrameByName("ee")
    T_drake = np.empty_like(T_dh)
    for i, q in enumerate(Q):
        plant.SetPositions(ctx, q)
        T_drake[i] = ee.CalcPoseInWorld(ctx).GetAsMatrix4()
    assert np.abs(T_drake[:, :3, 3] - T_dh[:, :3, 3]).max() < 1e-9
    assert np.abs(T_drake[:, :3, :3] - T_dh[:, :3, :3]).max() < 1e-9
    # and the batched numpy kinematics used by IK and babbling
    T_np = robot.fk(Q)
    assert T_np.shape == (N_CONFIGS, 4, 4)
    assert np.abs(T_np - T_dh).max() < 1e-9


@pytest.mark.parametrize("name", ["kuka_lwr4", "barrett_wam", "icub"])
def test_jacobian_matches_drake_and_finite_differences(arms, icub, name):
    from pydrake.multibody.tree import JacobianWrtVariable

    robot = icub if name == "icub" else arms[name]
    rng = np.random.default_rng(1)
    plant, ctx = robot.plant, robot.plant.CreateDefaultContext()
    frame_names = [robot.default_frame] + (["l_hand_dh_frame"] if name == "icub" else ["palm"])
    for q in robot.random_configurations(5, random_state=rng):
        plant.SetPositions(ctx, q)
        for fname in frame_names:
            frame = plant.GetFrameByName(fname)
            J_drake = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, frame, np.zeros(3),
                                                         plant.world_frame(), plant.world_frame())
            J = robot.jacobian(q, fname)
            assert J.shape == (6, robot.n_q)
            np.testing.assert_allclose(J, J_drake, atol=1e-12)
            # linear rows against central differences of fk
            eps = 1e-6
            for k in rng.choice(robot.n_q, 3, replace=False):
                dq = np.zeros(robot.n_q)
                dq[k] = eps
                dp = (robot.fk(q + dq, fname)[:3, 3] - robot.fk(q - dq, fname)[:3, 3]) / (2 * eps)
                np.testing.assert_allclose(J[3:, k], dp, atol=1e-7)
    # batched Jacobian equals the single-configuration one
    Q = robot.random_configurations(4, random_state=2)
    J_b, X_b = robot.jacobian(Q, return_pose=True)
    for i in range(4):
        np.testing.assert_allclose(J_b[i], robot.jacobian(Q[i]), atol=1e-14)
        np.testing.assert_allclose(X_b[i], robot.fk(Q[i]), atol=1e-14)


def _icub_chain_indices(robot, side):
    p = side[0]
    names = ["torso_pitch", "torso_roll", "torso_yaw"] + [
        f"{p}_{j}" for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow",
                             "wrist_prosup", "wrist_pitch", "wrist_yaw")]
    return [robot.joint_names.index(n) for n in names]


@pytest.mark.parametrize("side", ["right", "left"])
def test_icub_hand_dh_frames_match_the_urdf_derived_dh_model_to_1mm(icub, side):
    """IIT's DH tables of the iCub 2.5 arm (icub-forward-kinematics-inspection) vs our Drake model.

    The right-arm table of that study encodes wrist yaw with the opposite sign (its last twist is
    −180°), so that joint angle enters negated.
    """
    from robots.dh import ICUB_ARM_DH_URDF, dh_fk

    idx = _icub_chain_indices(icub, side)
    Q = icub.random_configurations(N_CONFIGS, random_state=3)
    Qdh = Q[:, idx].copy()
    if side == "right":
        Qdh[:, 9] *= -1.0
    T = icub.fk(Q, f"{side[0]}_hand_dh_frame")
    D = dh_fk(ICUB_ARM_DH_URDF[side], Qdh)
    assert np.linalg.norm(T[:, :3, 3] - D[:, :3, 3], axis=1).max() < 1e-3
    assert np.abs(T[:, :3, :3] - D[:, :3, :3]).max() < 1e-6


@pytest.mark.parametrize("side", ["right", "left"])
def test_icub_hand_dh_frames_against_ikin_published_table(icub, side):
    """iKin's iCubArm v2 table (icub-main): same joint conventions and orientations, lengths differ.

    The published iKin lengths differ from the iCub 2.5 URDF by a few millimetres (d6 −0.15228
    vs −0.15906 m, d4, the hand offset): the position agreement is ~9 mm, not 1 mm; the
    orientation agrees to 1e-5.
    """
    from robots.dh import ICUB_ARM_DH, dh_fk

    idx = _icub_chain_indices(icub, side)
    Q = icub.random_configurations(N_CONFIGS, random_state=4)
    T = icub.fk(Q, f"{side[0]}_hand_dh_frame")
    D = dh_fk(ICUB_ARM_DH[side], Q[:, idx])
    assert np.abs(T[:, :3, :3] - D[:, :3, :3]).max() < 1e-5
    assert np.linalg.norm(T[:, :3, 3] - D[:, :3, 3], axis=1).max() < 1.2e-2


def test_icub_model_exposes_torso_head_arms_and_is_welded(icub):
    from robots.icub import ICUB_JOINTS

    assert tuple(icub.joint_names) == ICUB_JOINTS
    assert icub.n_q == 20
    assert icub.plant.num_actuators() == 20
    assert "r_hand_dh_frame" in icub.frames and "l_hand_dh_frame" in icub.frames
    X = icub.fk(icub.home, "root_link")
    np.testing.assert_allclose(X, np.eye(4), atol=1e-12)


def test_icub_collision_geometry_is_primitive_with_adjacent_filters(icub):
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 1e-3)
    instance = icub.add_to_plant(plant)
    plant.Finalize()
    assert plant.num_collision_geometries() > 20
    n_pairs = icub.filter_adjacent_collisions(plant, scene_graph, instance)
    assert n_pairs > 10
    del Parser
    # at home the arms do not touch the torso once adjacent pairs are filtered
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    pctx = plant.GetMyContextFromRoot(ctx)
    plant.SetPositions(pctx, icub.home)
    query = plant.get_geometry_query_input_port().Eval(pctx)
    assert len(query.ComputePointPairPenetration()) == 0


@pytest.mark.parametrize("name", ["kuka_lwr4", "barrett_wam"])
def test_model_limits_actuators_and_dynamics(arms, name):
    robot = arms[name]
    assert robot.n_q == 7 and len(robot.joint_names) == 7
    assert robot.plant.num_actuators() == 7
    assert np.all(robot.lower < robot.upper)
    assert np.all(robot.velocity_limits > 0) and np.all(np.isfinite(robot.effort_limits))
    for f in ("ee", "palm", "finger_1_tip", "finger_2_tip"):
        assert f in robot.frames
    if name == "kuka_lwr4":
        np.testing.assert_allclose(np.rad2deg(robot.upper), [170, 120, 170, 120, 170, 120, 170])
    q = robot.random_configurations(1, random_state=5)[0]
    M = robot.mass_matrix(q)
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 0
    # gravity compensation holds the arm: zero acceleration at zero velocity
    g = robot.gravity_torques(q)
    vdot = robot.forward_dynamics(q, np.zeros(7), g)
    assert np.abs(vdot).max() < 1e-9
    # and without it the arm falls: forward dynamics equals M^{-1}(tau - g)
    vdot0 = robot.forward_dynamics(q, np.zeros(7), np.zeros(7))
    np.testing.assert_allclose(M @ vdot0, -g, atol=1e-8)
    assert robot.gravity_torques(np.stack([q, q])).shape == (2, 7)
    # equation of motion: M v̇ + C v − τ_g = τ − (joint damping) v
    v = np.random.default_rng(7).normal(size=7)
    tau = np.random.default_rng(8).normal(size=7)
    vdot = robot.forward_dynamics(q, v, tau)
    damping = np.array([robot.plant.get_joint(robot.plant.GetJointByName(j).index()).default_damping() for j in robot.joint_names])
    np.testing.assert_allclose(M @ vdot + robot.bias_torques(q, v), tau - damping * v, atol=1e-8)
    np.testing.assert_allclose(robot.bias_torques(q, np.zeros(7)), g, atol=1e-10)


def test_wam_total_mass_matches_barrett_spec(arms):
    plant = arms["barrett_wam"].plant
    ctx = plant.CreateDefaultContext()
    bodies = [plant.GetBodyByName(f"link_{i}") for i in range(1, 8)]
    total = sum(b.get_mass(ctx) for b in bodies)
    assert abs(total - (10.768 + 3.8749 + 1.8023 + 2.4007 + 0.12376 + 0.41797 + 0.068648)) < 1e-6


@pytest.mark.parametrize("bad, match", [
    (np.zeros(6), "shape"),
    (np.zeros((3, 8)), "shape"),
    (np.full(7, np.nan), "NaN"),
    ("abc", "numeric"),
])
def test_bad_configurations_raise(arms, bad, match):
    robot = arms["barrett_wam"]
    with pytest.raises((ValueError, TypeError), match=match):
        robot.fk(bad)
    with pytest.raises((ValueError, TypeError), match=match):
        robot.jacobian(bad)


def test_unknown_frame_and_out_of_limit_configuration_raise(arms):
    import robots

    robot = arms["kuka_lwr4"]
    with pytest.raises(ValueError, match="frame"):
        robot.fk(robot.home, "no_such_frame")
    q = robot.home.copy()
    q[1] = robot.upper[1] + 0.1
    with pytest.raises(ValueError, match="limits"):
        robot.fk(q, check_limits=True)
    robot.fk(q)  # without the check the kinematics are defined everywhere
    with pytest.raises(ValueError, match="name"):
        robots.load("puma560")


@pytest.mark.parametrize("name", ["kuka_lwr4", "barrett_wam", "icub"])
def test_unchecked_single_configuration_paths_equal_the_checked_ones(arms, icub, name):
    """jacobian_one, gravity_torques_one and kinematics_function: the numbers of
    jacobian(q, return_pose=True) and gravity_torques(q), bit for bit."""
    robot = icub if name == "icub" else arms[name]
    frames = [None, robot.frames[len(robot.frames) // 2]]
    for q in robot.random_configurations(5, random_state=11):
        for frame in frames:
            fname = robot.frame_name(frame)
            J, X = robot.jacobian(q, frame, return_pose=True)
            J1, X1 = robot.jacobian_one(q, fname)
            np.testing.assert_array_equal(J1, J)
            np.testing.assert_array_equal(X1, X)
            for spatial, expected in ((False, (J[3:], X[:3, 3])), (True, (J, X))):
                got = robot.kinematics_function(frame, spatial=spatial)(q)
                for a, b in zip(got, expected):
                    np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(robot.gravity_torques_one(q), robot.gravity_torques(q))
    assert robot.frame_name(None) == robot.default_frame
    assert robot.frame_name(robot.frames[0]) == robot.frames[0]
    with pytest.raises(ValueError, match="frame must be one of"):
        robot.frame_name("no_such_frame")
    with pytest.raises(ValueError, match="frame must be one of"):
        robot.kinematics_function("no_such_frame")
    assert "<robot" in robot.urdf and robot.urdf is robot.urdf


def test_kinematic_chain_equals_products_of_joint_transforms():
    """robots.chain on a hand-made chain: poses are the products of the transforms, the Jacobian
    columns are a_i and a_i x (p - o_i), and rotations_about_axis is Rodrigues' formula."""
    from robots.chain import KinematicChain, rotations_about_axis

    rng = np.random.default_rng(12)
    axes = [np.array([0.0, 0.0, 1.0]), rng.normal(size=3), rng.normal(size=3)]
    axes = [a / np.linalg.norm(a) for a in axes]
    consts = []
    for _ in range(4):
        C = np.eye(4)
        C[:3, :3] = rotations_about_axis(axes[1], rng.normal(size=1))[0]
        C[:3, 3] = rng.normal(size=3)
        consts.append(C)
    # q index 2, 0, 3 on a 4-joint robot (joint 1 off the chain); two consecutive constants are fused
    ops = [("const", consts[0]), ("rot", 2, axes[0]), ("const", consts[1]), ("const", consts[2]),
           ("rot", 0, axes[1]), ("rot", 3, axes[2]), ("const", consts[3])]
    chain = KinematicChain(ops)
    assert chain.q_index == [2, 0, 3] and len(chain.ops) == 6

    def rodrigues(a, t):
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K

    def hom(R):
        H = np.eye(4)
        H[:3, :3] = R
        return H

    Q = rng.uniform(-3, 3, (6, 4))
    J, T = chain.jacobian(Q, 4)
    assert J.shape == (6, 6, 4) and T.shape == (6, 4, 4)
    np.testing.assert_allclose(rotations_about_axis(axes[2], Q[:, 1]), [rodrigues(axes[2], t) for t in Q[:, 1]],
                               atol=1e-14)
    for m, q in enumerate(Q):
        H, cols = np.eye(4), {}
        for op in ops:
            if op[0] == "const":
                H = H @ op[1]
            else:
                cols[op[1]] = (H[:3, :3] @ op[2], H[:3, 3].copy())
                H = H @ hom(rodrigues(op[2], q[op[1]]))
        np.testing.assert_allclose(T[m], H, atol=1e-12)
        np.testing.assert_array_equal(chain.evaluate(Q[m:m + 1])[0], T[m])
        np.testing.assert_array_equal(J[m][:, 1], 0.0)
        for i, (a, o) in cols.items():
            np.testing.assert_allclose(J[m][:3, i], a, atol=1e-12)
            np.testing.assert_allclose(J[m][3:, i], np.cross(a, H[:3, 3] - o), atol=1e-12)


def test_render_draws_every_cylinder_and_the_frame_triads(arms, icub):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robots.render import cylinders, draw

    for robot in (arms["barrett_wam"], icub):
        fig = plt.figure()
        ax = fig.add_subplot(projection="3d")
        artists = draw(robot, robot.home, ax=ax)
        assert len(artists) == len(cylinders(robot)) + 3
        assert len(cylinders(robot)) > 10
        assert cylinders(robot) is cylinders(robot)  # read once from robot.urdf per robot
        plt.close(fig)
    with pytest.raises(ValueError, match="shape"):
        draw(arms["barrett_wam"], np.zeros(3))


def test_wam_link_com_and_inertia_in_dh_frames_match_barrett_spec(arms):
    """The generator maps Barrett's DH-frame inertials into the URDF link frames: map them back."""
    from robots.dh import DH_TABLES, dh_fk
    from robots.models.generate import ROBOTS

    robot = arms["barrett_wam"]
    spec = ROBOTS["barrett_wam"]
    plant = robot.plant
    ctx = plant.CreateDefaultContext()
    q = robot.random_configurations(1, random_state=6)[0]
    plant.SetPositions(ctx, q)
    F = dh_fk(DH_TABLES["barrett_wam"], q, all_frames=True)  # DH frames 0..7 in the world
    for i in range(7):
        body = plant.GetBodyByName(f"link_{i + 1}")
        X_WB = body.EvalPoseInWorld(ctx).GetAsMatrix4()
        com_W = X_WB[:3, :3] @ body.CalcCenterOfMassInBodyFrame(ctx) + X_WB[:3, 3]
        R_i, p_i = F[i + 1, :3, :3], F[i + 1, :3, 3]  # DH frame i+1 carries link i+1's data
        np.testing.assert_allclose(R_i.T @ (com_W - p_i), spec["com"][i], atol=1e-12)
        I_B = body.CalcSpatialInertiaInBodyFrame(ctx).Shift(body.CalcCenterOfMassInBodyFrame(ctx))
        I_B = I_B.CalcRotationalInertia().CopyToFullMatrix3() * 1.0
        I_dh = R_i.T @ X_WB[:3, :3] @ I_B @ X_WB[:3, :3].T @ R_i
        xx, xy, xz, yy, yz, zz = spec["inertia"][i]
        np.testing.assert_allclose(I_dh, [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], atol=1e-9)


# ---------------------------------------------------------------- chains between two frames, compiled kernels
_CHAIN_CASES = [("kuka_lwr4", None, None), ("barrett_wam", None, None), ("barrett_wam", "link_6", "link_2"),
                ("icub", None, None), ("icub", "r_hand_dh_frame", "root_link"), ("icub", "r_hand", "chest"),
                ("icub", "l_hand_dh_frame", "root_link")]


@pytest.mark.parametrize("name, tip, base", _CHAIN_CASES)
def test_chain_between_two_frames_equals_drakes_relative_transform_and_jacobian(arms, icub, name, tip, base):
    """robots.chain.chain_for(robot, tip, base): pose and Jacobian of the tip in the base frame equal
    Drake's CalcRelativeTransform and CalcJacobianSpatialVelocity (A = E = base) to 1e-12, from the
    compiled kernel and from the numpy reference, on random configurations within the limits."""
    from pydrake.multibody.tree import JacobianWrtVariable

    from robots.chain import chain_for

    robot = icub if name == "icub" else arms[name]
    chain = chain_for(robot, tip, base)
    assert chain_for(robot, tip, base) is chain  # read once
    plant, ctx = robot.plant, robot.plant.CreateDefaultContext()
    F_tip = plant.GetFrameByName(robot.frame_name(tip), robot.model_instance)
    F_base = plant.world_frame() if base is None else plant.GetFrameByName(base, robot.model_instance)
    Q = robot.random_configurations(300, random_state=31)
    J, T = chain.fk_jacobian(Q, robot.n_q)
    J_ref, T_ref = chain.jacobian(Q, robot.n_q)
    np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-13)  # kernel == numpy reference
    np.testing.assert_allclose(T, T_ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(chain.fk_batch(Q, robot.n_q), T, rtol=0, atol=1e-15)
    for q, Jm, Tm in zip(Q, J, T):
        plant.SetPositions(ctx, q)
        X = plant.CalcRelativeTransform(ctx, F_base, F_tip).GetAsMatrix4()
        Jd = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, F_tip, np.zeros(3), F_base, F_base)
        np.testing.assert_allclose(Tm, X, rtol=0, atol=1e-12)
        np.testing.assert_allclose(Jm, Jd, rtol=0, atol=1e-12)
    if name == "icub" and base == "root_link" and tip.startswith("r_"):
        assert sorted(chain.q_index) == [0, 1, 2, 6, 7, 8, 9, 10, 11, 12]  # torso + right arm
    if base == "link_2":
        assert sorted(chain.q_index) == [2, 3, 4, 5]


def test_compiled_kernel_equals_the_numpy_reference_on_a_random_chain():
    """The kernels on a hand-made chain with general (non-z) axes, consecutive joints and a joint
    off the chain agree with KinematicChain.evaluate / jacobian."""
    from robots.chain import KinematicChain, rotations_about_axis

    rng = np.random.default_rng(41)
    ops = []
    for i, qi in enumerate([3, 0, 4, 1]):
        C = np.eye(4)
        a = rng.normal(size=3)
        C[:3, :3] = rotations_about_axis(a / np.linalg.norm(a), rng.normal(size=1))[0]
        C[:3, 3] = rng.normal(size=3)
        if i != 2:  # joints 1 and 2 follow each other directly
            ops.append(("const", C))
        axis = np.array([0.0, 0.0, -1.0]) if i == 0 else rng.normal(size=3)
        ops.append(("rot", qi, axis / np.linalg.norm(axis)))
    ops.append(("const", np.eye(4)))
    chain = KinematicChain(ops)
    Q = rng.uniform(-4, 4, (500, 6))
    J, T = chain.fk_jacobian(Q, 6)
    J_ref, T_ref = chain.jacobian(Q, 6)
    np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(T, T_ref, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(J[:, :, [2, 5]], 0.0)
    pre, axes, qidx, post = chain.arrays()
    assert pre.shape == (4, 4) and axes.shape == (4, 3) and qidx.tolist() == [3, 0, 4, 1] and post.shape == (4, 4, 4)


def test_chain_bad_input(arms, icub):
    from robots.chain import KinematicChain, chain_for

    robot = arms["barrett_wam"]
    chain = chain_for(robot)
    for bad, match in ((np.zeros((3, 6)), "Q must have shape"), (np.full((2, 7), np.nan), "finite"),
                       (np.zeros((2, 2, 7)), "Q must have shape")):
        with pytest.raises(ValueError, match=match):
            chain.fk_jacobian(bad, 7)
        with pytest.raises(ValueError, match=match):
            chain.fk_batch(bad, 7)
    with pytest.raises(ValueError, match="frame must be one of"):
        chain_for(robot, "nose")
    with pytest.raises(ValueError, match="frame must be one of"):
        chain_for(robot, "ee", base="nose")
    with pytest.raises(ValueError, match="not on the path"):
        chain_for(robot, "link_2", base="link_6")  # the base is not an ancestor of the tip
    with pytest.raises(ValueError, match="not on the path"):
        chain_for(icub, "r_hand", base="l_hand")
    with pytest.raises(ValueError, match="tip must name a frame"):
        KinematicChain.from_plant(robot.plant, "no_such_frame")
    with pytest.raises(TypeError, match="tip must be a frame name"):
        KinematicChain.from_plant(robot.plant, 3)


def test_compiled_kinematics_on_threads_equal_the_serial_kernel(icub):
    """fk_jacobian(parallel=True) (blocks of configurations over numba's threads) gives the serial
    kernel's numbers exactly, across block boundaries (600 configurations = 3 blocks)."""
    from robots.chain import chain_for

    robot = icub
    chain = chain_for(robot)
    Q = robot.random_configurations(600, random_state=11)
    J, T = chain.fk_jacobian(Q, robot.n_q)
    Jp, Tp = chain.fk_jacobian(Q, robot.n_q, parallel=True)
    np.testing.assert_array_equal(Jp, J)
    np.testing.assert_array_equal(Tp, T)


def test_branch_free_sincos_equals_libm_and_large_angles_take_libm():
    """The kernels' polynomial sin/cos (what lets the batched kinematics vectorise) is within 2 ulp
    of 1 of libm's below SINCOS_LIMIT, every quadrant and the k·π/2 boundaries included; the FK of
    configurations beyond the limit (libm there) still equals the numpy reference."""
    import math

    from numba import njit

    from robots import _chain_kernels as kern
    from robots.chain import KinematicChain

    @njit
    def both(th, out):
        for i in range(th.shape[0]):
            out[i, 0], out[i, 1] = kern._sincos(th[i])

    rng = np.random.default_rng(3)
    k = np.arange(-40, 41)
    th = np.concatenate([rng.uniform(-10, 10, 20000), rng.uniform(-kern.SINCOS_LIMIT, kern.SINCOS_LIMIT, 2000),
                         k * (math.pi / 2), k * (math.pi / 2) + 1e-9, k * (math.pi / 4), [0.0, -0.0]])
    out = np.empty((th.size, 2))
    both(th, out)
    assert np.abs(out[:, 0] - np.sin(th)).max() <= 4.5e-16
    assert np.abs(out[:, 1] - np.cos(th)).max() <= 4.5e-16
    ops = [("rot", 0, np.array([0.0, 0.0, 1.0])), ("const", np.eye(4)), ("rot", 1, np.array([0.6, 0.0, 0.8]))]
    chain = KinematicChain(ops)
    Q = np.array([[3e5, -2e6], [1.0, 1e5 + 0.5], [-7.0, 2.0]])
    J, T = chain.fk_jacobian(Q, 2)
    J_ref, T_ref = chain.jacobian(Q, 2)
    np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(T, T_ref, rtol=0, atol=1e-12)


def test_z_form_chain_turns_every_joint_about_z(arms, icub):
    """z_arrays folds each joint's axis into the constant transforms: pre · Rz(q_0) · post_0 ⋯ equals
    the chain at random configurations (the iCub's chain has axes off ±z), and the batched
    kinematics of any number of configurations (blocks of 64 and a remainder) equal the reference."""
    from robots.chain import chain_for

    for robot in (arms["kuka_lwr4"], arms["barrett_wam"], icub):
        chain = chain_for(robot)
        pre, qidx, post = chain.z_arrays()
        assert post.shape == (len(chain.q_index), 4, 4) and qidx.tolist() == chain.q_index
        Q = robot.random_configurations(131, random_state=4)
        for q in Q[:5]:
            X = pre.copy()
            for j, i in enumerate(qidx):
                c, s = np.cos(q[i]), np.sin(q[i])
                Rz = np.eye(4)
                Rz[:2, :2] = [[c, -s], [s, c]]
                X = X @ Rz @ post[j]
            np.testing.assert_allclose(X, chain.evaluate(q[None])[0], rtol=0, atol=1e-12)
        J, T = chain.fk_jacobian(Q, robot.n_q)
        J_ref, T_ref = chain.jacobian(Q, robot.n_q)
        np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(chain.fk_batch(Q, robot.n_q), T_ref, rtol=0, atol=1e-12)
        assert chain.fk_jacobian(Q[:0], robot.n_q)[0].shape == (0, 6, robot.n_q)
