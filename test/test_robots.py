"""The robot-model contract on every shipped robot: kinematics against the URDF (PyBullet and
finite differences), IK round trips, dynamics against PyBullet, the generated description."""
import math
import xml.etree.ElementTree as ET

import numpy as np
import pybullet
import pytest

from puma_force_control.control import ALGORITHMS
from puma_force_control.robots import ROBOTS, load_robot, load_spec
from puma_force_control.robots.urdf import robot_description
from puma_force_control.rotations import matrix_log

RNG = np.random.default_rng(7)


@pytest.fixture(scope="module", params=ROBOTS)
def model(request):
    return load_robot(request.param)


def near_start(model, spread=0.4, n=20):
    """Configurations around the start (the workspace the tasks use)."""
    return [model.initial_joint_positions + RNG.uniform(-spread, spread, model.dof)
            for _ in range(n)]


def test_the_contract_is_complete(model):
    q = model.initial_joint_positions
    assert len(model.joint_names) == model.dof == len(q) == len(model.torque_limits)
    p, R = model.fk(q)
    assert p.shape == (3,) and np.allclose(R @ R.T, np.eye(3))
    assert model.jacobian(q).shape == (6, model.dof)
    for term in (model.mass_matrix_diagonal(q), model.gravity_torque(q),
                 model.coriolis_torque(q, np.ones(model.dof)), model.nonlinear_torque(q, q)):
        assert term.shape == (model.dof,) and np.isfinite(term).all()
    sensor_p, sensor_R = model.sensor_pose(q)
    np.testing.assert_allclose(sensor_p + sensor_R @ model.tip_offset, p, atol=1e-12)
    assert model.tool_mass == 1.0 and model.tip_offset[2] == pytest.approx(0.12)
    assert model.urdf.is_file() and model.task.wall_x > p[0]  # the start is in front of the wall


def test_fk_matches_pybullet_on_the_same_urdf(model):
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(model.urdf), useFixedBase=True, physicsClientId=client)
        joints, tip = {}, None
        for i in range(pybullet.getNumJoints(body, physicsClientId=client)):
            info = pybullet.getJointInfo(body, i, physicsClientId=client)
            joints[info[1].decode()] = i
            if info[12].decode() == model.tip_link:
                tip = i
        for q in near_start(model):
            for name, angle in zip(model.joint_names, q):
                pybullet.resetJointState(body, joints[name], angle, physicsClientId=client)
            state = pybullet.getLinkState(body, tip, computeForwardKinematics=True,
                                          physicsClientId=client)
            p, R = model.fk(q)
            assert np.abs(np.array(state[4]) - p).max() < 2e-6  # PyBullet hands back float32
            R_bullet = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            assert np.abs(R_bullet - R).max() < 2e-6
    finally:
        pybullet.disconnect(client)


def test_jacobian_is_the_derivative_of_the_fk(model):
    h = 1e-6
    for q in near_start(model, n=5):
        J = model.jacobian(q)
        p0, R0 = model.fk(q)
        for k in range(model.dof):
            dq = np.zeros(model.dof)
            dq[k] = h
            p1, R1 = model.fk(q + dq)
            np.testing.assert_allclose((p1 - p0) / h, J[:3, k], atol=1e-5)
            np.testing.assert_allclose(matrix_log(R1 @ R0.T) / h, J[3:, k], atol=1e-5)


def test_ik_round_trip_near_the_seed(model):
    for q in near_start(model, spread=0.2):
        p, R = model.fk(q)
        seed = q + RNG.uniform(-0.05, 0.05, model.dof)
        solution = model.ik(p, R, seed)
        p2, R2 = model.fk(solution)
        assert np.abs(p2 - p).max() < 1e-8 and np.abs(R2 - R).max() < 1e-8
        if model.dof == 6:
            assert np.abs(solution - q).max() < 1e-6  # a 6-joint arm's nearest branch is q
    with pytest.raises(ValueError):
        model.ik(np.array([5.0, 0.0, 0.0]), np.eye(3), model.initial_joint_positions)


def test_dynamics_match_pybullet(model):
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(model.urdf), useFixedBase=True,
                                 flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        pybullet.setGravity(0.0, 0.0, -9.81, physicsClientId=client)
        for q in near_start(model, n=5):
            qd, qdd = RNG.uniform(-1, 1, model.dof), RNG.uniform(-5, 5, model.dof)
            M = np.array(pybullet.calculateMassMatrix(body, list(q), physicsClientId=client))
            np.testing.assert_allclose(M, model.mass_matrix(q), atol=1e-8)
            tau = pybullet.calculateInverseDynamics(body, list(q), list(qd), list(qdd),
                                                    physicsClientId=client)
            np.testing.assert_allclose(tau, model.inverse_dynamics(q, qd, qdd), atol=1e-8)
    finally:
        pybullet.disconnect(client)


@pytest.mark.parametrize("name", [n for n in ROBOTS if load_spec(n).kind == "urdf"])
def test_description_adds_sensor_tool_and_tip_and_keeps_only_the_arm(name):
    spec = load_spec(name)
    root = ET.fromstring(robot_description(spec))
    movable = [j.get("name") for j in root.findall("joint") if j.get("type") != "fixed"]
    assert tuple(movable) == spec.joint_names
    links = {link.get("name") for link in root.findall("link")}
    assert {"world", "ft_sensor", "tool", "tool_tip"} <= links
    assert not links & set(spec.raw["model"].get("remove_links") or [])
    tool = root.find("link[@name='tool']/inertial/mass")
    assert float(tool.get("value")) == spec.tool_mass
    assert not root.findall("joint/dynamics")  # no friction, no damping (the thesis' arm)
    for mesh in root.iter("mesh"):
        assert mesh.get("filename").startswith("/")  # loads from any directory


def test_a_redundant_arm_starts_near_its_seed_and_the_ik_commands_no_self_motion():
    panda = load_robot("panda")
    assert panda.dof == 7
    q = panda.initial_joint_positions
    p, R = panda.fk(q)
    np.testing.assert_allclose(p, load_spec("panda").start_position, atol=1e-9)
    # from the current joints, a small task step moves the joints by the least-norm step
    J = panda.jacobian(q)
    step = panda.ik(p + np.array([0.0, 1e-4, 0.0]), R, q) - q
    null = np.eye(7) - np.linalg.pinv(J) @ J
    assert np.linalg.norm(null @ step) < 1e-3 * np.linalg.norm(step)
    assert math.isfinite(float(np.linalg.norm(step))) and np.linalg.norm(step) > 0.0


@pytest.mark.parametrize("robot", ["puma560_thesis", "xarm6", "panda"])
@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_every_law_presses_the_wall_on_the_line_with_every_robot(robot, algorithm):
    """In-process (the nodes' own objects): the law runs the whole line on the robot's wall
    without a divergence or an unreachable target; the laws with a force set-point end at 15 N,
    the others touch it (their force is whatever their compliance gives; impedance with the
    thesis' unit M bounces, the thesis' own finding)."""
    from puma_force_control.tools.inprocess import load_params, run_scenario
    run = run_scenario(load_params("scenarios/line.yaml", algorithm, robot))
    assert run.divergences == 0 and run.ik_failures == 0
    tail = run.series.force[run.series.t > run.series.t[-1] - 0.5, 0]
    if ALGORITHMS[algorithm].FORCE_SET_POINT:
        assert np.abs(tail - 15.0).max() < 1.0, f"{tail.min():.2f} .. {tail.max():.2f} N"
    else:
        assert run.series.force[:, 0].max() > 1.0
