"""The shared DH builder against its definitions: DH products, finite differences, MuJoCo."""

from __future__ import annotations

import math

import casadi as ca
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from wellposed.models.scorbot.human_arm import HumanArm
from wellposed.models.scorbot.robot import Scorbot
from wellposed.models.serial_arm import DHJoint, DHTable, SerialArm, dh_transform, rod_inertia


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    return pin.exp3(rng.normal(size=3))


def random_arm(seed: int = 3) -> SerialArm:
    """A 6-joint arm with every DH parameter, offsets, a tilted base and a tool transform."""
    rng = np.random.default_rng(seed)
    joints = []
    for index in range(6):
        mass = rng.uniform(0.2, 3.0)
        inertia = rod_inertia(mass, rng.uniform(0.05, 0.4), rng.uniform(0.02, 0.06), index % 3)
        rotation = random_rotation(rng)
        joints.append(
            DHJoint(
                f"j{index}",
                a=rng.uniform(-0.3, 0.3),
                alpha=rng.uniform(-math.pi, math.pi),
                d=rng.uniform(-0.3, 0.3),
                theta_offset=rng.uniform(-1, 1),
                lower=-2.5,
                upper=2.5,
                mass=mass,
                com=rng.uniform(-0.1, 0.1, 3),
                inertia=rotation @ inertia @ rotation.T,
            )
        )
    base, tool = np.eye(4), np.eye(4)
    base[:3, :3], base[:3, 3] = random_rotation(rng), rng.uniform(-0.5, 0.5, 3)
    tool[:3, :3], tool[:3, 3] = random_rotation(rng), rng.uniform(-0.1, 0.1, 3)
    return SerialArm.from_dh(joints, base=base, tool=tool, name="random6")


ARMS = {"random6": random_arm, "scorbot": Scorbot, "human": HumanArm}


@pytest.fixture(params=sorted(ARMS), scope="module")
def arm(request) -> SerialArm:
    return ARMS[request.param]()


def samples(arm: SerialArm, count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lower = np.maximum(arm.lower, -3.0)
    upper = np.minimum(arm.upper, 3.0)
    return rng.uniform(lower, upper, size=(count, arm.dof))


def test_dh_transform_is_the_product_of_elementary_motions() -> None:
    a, alpha, d, theta = 0.3, 0.7, -0.2, 1.1
    rz, rx = np.eye(4), np.eye(4)
    rz[:2, :2] = [[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]]
    rx[1:3, 1:3] = [[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]]
    tz, tx = np.eye(4), np.eye(4)
    tz[2, 3], tx[0, 3] = d, a
    np.testing.assert_allclose(dh_transform(a, alpha, d, theta), rz @ tz @ tx @ rx, atol=1e-15)


def test_forward_kinematics_equals_the_dh_product(arm: SerialArm) -> None:
    for q in samples(arm, 20):
        frames = arm.table.frames(q)
        np.testing.assert_allclose(arm.forward_kinematics(q), frames[-1], atol=1e-12)
        for index in range(arm.dof + 1):
            np.testing.assert_allclose(
                arm.forward_kinematics(q, f"link{index}"), frames[index], atol=1e-12
            )


def test_symbolic_kinematics_equals_pinocchio(arm: SerialArm) -> None:
    q_sym = ca.SX.sym("q", arm.dof)
    function = ca.Function("fk", [q_sym], [arm.symbolic_forward_kinematics(q_sym)])
    elbow = ca.Function("fk3", [q_sym], [arm.symbolic_forward_kinematics(q_sym, "link3")])
    for q in samples(arm, 10, seed=1):
        np.testing.assert_allclose(np.asarray(function(q)), arm.forward_kinematics(q), atol=1e-12)
        np.testing.assert_allclose(
            np.asarray(elbow(q)), arm.forward_kinematics(q, "link3"), atol=1e-12
        )


def test_world_jacobian_matches_finite_differences(arm: SerialArm) -> None:
    step = 1e-6
    for q in samples(arm, 5, seed=2):
        jacobian = arm.jacobian(q, reference="world")
        pose = arm.forward_kinematics(q)
        for joint in range(arm.dof):
            dq = np.zeros(arm.dof)
            dq[joint] = step
            plus, minus = arm.forward_kinematics(q + dq), arm.forward_kinematics(q - dq)
            linear = (plus[:3, 3] - minus[:3, 3]) / (2 * step)
            angular = pin.log3(plus[:3, :3] @ minus[:3, :3].T) / (2 * step)
            np.testing.assert_allclose(jacobian[:3, joint], linear, atol=1e-7)
            np.testing.assert_allclose(jacobian[3:, joint], angular, atol=1e-7)
        local = arm.jacobian(q, reference="local")
        rotation = pose[:3, :3]
        np.testing.assert_allclose(rotation @ local[:3], jacobian[:3], atol=1e-12)
        np.testing.assert_allclose(rotation @ local[3:], jacobian[3:], atol=1e-12)
        spatial = arm.jacobian(q, reference="spatial")  # v_world_origin = v + w x (0 - p)
        shifted = spatial[:3] + np.cross(spatial[3:].T, pose[:3, 3]).T
        np.testing.assert_allclose(shifted, jacobian[:3], atol=1e-12)


def test_link_jacobian_matches_finite_differences(arm: SerialArm) -> None:
    q = samples(arm, 1, seed=4)[0]
    jacobian = arm.jacobian(q, frame="link2")
    step = 1e-6
    for joint in range(arm.dof):
        dq = np.zeros(arm.dof)
        dq[joint] = step
        linear = (arm.position(q + dq, "link2") - arm.position(q - dq, "link2")) / (2 * step)
        np.testing.assert_allclose(jacobian[:3, joint], linear, atol=1e-7)


def test_one_pass_poses_and_jacobians_equal_the_per_frame_calls(arm: SerialArm) -> None:
    frames = ("tool", "link2", "link4")
    for q in samples(arm, 3, seed=7):
        for reference in ("world", "local", "spatial"):
            poses, jacobians = arm.poses_and_jacobians(q, frames, reference)
            for frame, pose, jacobian in zip(frames, poses, jacobians, strict=True):
                np.testing.assert_allclose(pose, arm.forward_kinematics(q, frame), atol=1e-14)
                expected = arm.jacobian(q, frame, reference)
                np.testing.assert_allclose(jacobian, expected, atol=1e-14)
    with pytest.raises(ValueError, match="unknown frame 'wrist'"):
        arm.poses_and_jacobians(q, ("tool", "wrist"))


def test_rnea_equals_mujoco_inverse_dynamics(arm: SerialArm) -> None:
    model = arm.mujoco_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(5)
    for q in samples(arm, 10, seed=5):
        qd, qdd = rng.normal(size=arm.dof), rng.normal(size=arm.dof)
        data.qpos[:], data.qvel[:], data.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(model, data)
        expected = arm.rnea(q, qd, qdd)
        np.testing.assert_allclose(data.qfrc_inverse, expected, rtol=1e-9, atol=1e-9)


def test_mass_matrix_and_tool_pose_equal_mujoco(arm: SerialArm) -> None:
    model = arm.mujoco_model()
    data = mujoco.MjData(model)
    tool = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tool")
    for q in samples(arm, 5, seed=6):
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, full)
        np.testing.assert_allclose(full, arm.mass_matrix(q), atol=1e-10)
        pose = arm.forward_kinematics(q)
        np.testing.assert_allclose(data.site_xpos[tool], pose[:3, 3], atol=1e-10)
        np.testing.assert_allclose(data.site_xmat[tool].reshape(3, 3), pose[:3, :3], atol=1e-9)
        np.testing.assert_allclose(data.qfrc_bias, arm.gravity_torques(q), atol=1e-9)


def test_total_mass_matches_pinocchio_and_mujoco(arm: SerialArm) -> None:
    pinocchio_mass = sum(inertia.mass for inertia in arm.model.inertias)
    model = arm.mujoco_model()
    moving = [i for i in range(1, model.nbody)]
    assert pinocchio_mass == pytest.approx(arm.table.total_mass, abs=1e-12)
    assert float(model.body_mass[moving].sum()) == pytest.approx(arm.table.total_mass, abs=1e-6)


def test_inverse_kinematics_round_trip(arm: SerialArm) -> None:
    rng = np.random.default_rng(7)
    for q_true in samples(arm, 5, seed=7):
        target = arm.forward_kinematics(q_true)
        start = np.clip(q_true + rng.normal(scale=0.15, size=arm.dof), arm.lower, arm.upper)
        solution = arm.inverse_kinematics(target, start, position_only=arm.dof < 6)
        assert solution.success, solution
        reached = arm.forward_kinematics(solution.q)
        np.testing.assert_allclose(reached[:3, 3], target[:3, 3], atol=1e-5)
        if arm.dof >= 6:
            assert np.linalg.norm(pin.log3(reached[:3, :3].T @ target[:3, :3])) < 1e-5
        assert arm.within_limits(solution.q)


def test_inverse_kinematics_respects_limits_and_reports_unreachable() -> None:
    arm = Scorbot()
    far = np.array([2.0, 0.0, 0.3])  # 2 m away: out of reach
    solution = arm.inverse_kinematics(far, np.zeros(5), max_iterations=50)
    assert not solution.success and solution.reason == "iteration_limit"
    assert arm.within_limits(solution.q)
    assert solution.position_error > 1.0


def test_position_actuators_hold_a_pose_in_mujoco() -> None:
    arm = Scorbot()
    model = arm.mujoco_model(actuators="position", kp=2000.0, kv=50.0)
    assert model.nu == arm.dof
    np.testing.assert_allclose(model.actuator_ctrlrange[:, 0], arm.lower)
    data = mujoco.MjData(model)
    q_goal = np.array([0.3, 0.8, -0.9, -1.2, 0.5])
    data.qpos[:] = q_goal
    data.ctrl[:] = q_goal
    for _ in range(2000):
        data.qfrc_applied[:] = arm.gravity_torques(data.qpos)  # feedforward
        mujoco.mj_step(model, data)
    np.testing.assert_allclose(data.qpos, q_goal, atol=1e-4)


def test_bad_declarations_are_refused() -> None:
    with pytest.raises(ValueError, match="lower limit"):
        DHJoint("j", 0.1, 0.0, 0.0, lower=1.0, upper=0.0)
    with pytest.raises(ValueError, match="symmetric"):
        DHJoint("j", 0.1, 0.0, 0.0, inertia=np.array([[1, 2, 0], [0, 1, 0], [0, 0, 1.0]]))
    with pytest.raises(ValueError, match="unique"):
        DHTable((DHJoint("j", 0.1, 0, 0), DHJoint("j", 0.1, 0, 0)))
    with pytest.raises(ValueError, match="orthonormal"):
        SerialArm.from_dh([DHJoint("j", 0.1, 0, 0)], base=np.diag([2.0, 1, 1, 1]))
    arm = Scorbot()
    with pytest.raises(ValueError, match="expected 5 joint values"):
        arm.forward_kinematics(np.zeros(4))
    with pytest.raises(ValueError, match="unknown frame"):
        arm.forward_kinematics(np.zeros(5), frame="gripper")
    with pytest.raises(ValueError, match="reference"):
        arm.jacobian(np.zeros(5), reference="body")
