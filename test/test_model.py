"""One robot model: the parameter file, the generated URDF, and the dynamics on it."""
import re

import numpy as np
import pybullet
import pytest

from puma_force_control.model import generate_urdf, link_inertials, load_robot_parameters, urdf_path
from puma_force_control.robots.puma import PumaModel

DEFAULT_INITIAL_JOINT_POSITIONS = PumaModel().initial_joint_positions  # the thesis start

PUMA = PumaModel()
RNG = np.random.default_rng(14263)


NUMBER = re.compile(r"-?\d+\.\d*(?:e-?\d+)?|-?\d+e-?\d+")


def test_checked_in_urdf_is_the_generated_one():
    """The text equal but for the numbers, each number equal to 1e-10: the principal inertias
    and axes come from LAPACK's eigh, whose last bits differ between numpy builds (the axes' angles
    by ~1e-11 rad)."""
    checked_in, generated = urdf_path().read_text(), generate_urdf()
    stale = "config/puma560.urdf is stale: run `puma_model_info --write-urdf`"
    assert NUMBER.sub("#", checked_in) == NUMBER.sub("#", generated), stale
    ours = [float(v) for v in NUMBER.findall(checked_in)]
    theirs = [float(v) for v in NUMBER.findall(generated)]
    assert np.allclose(ours, theirs, rtol=1e-10, atol=1e-10), stale


def test_thesis_mass_properties():
    params = load_robot_parameters()
    assert params.total_mass == pytest.approx(14.263, abs=1e-9)
    # q_i* + q_i chains: shoulder at the world origin, wrist centre at a2 + d4 along u1
    assert np.allclose(params.com_world[1] - np.array([-0.04, 0.142, -0.001]), 0.0)
    assert np.allclose(params.com_world[5], [0.6045 + 0.116, 0.0815, 0.0])
    for _, _, inertia in link_inertials(params):
        assert np.all(np.linalg.eigvalsh(inertia) > 0.0)


def test_link_frame_conversion_puts_com_back_in_world():
    """At the reference configuration the URDF CoMs, mapped to world, are the thesis' ones."""
    import pinocchio as pin

    params = load_robot_parameters()
    model = pin.buildModelFromUrdf(str(urdf_path()))
    data = model.createData()
    pin.forwardKinematics(model, data, params.q_reference)
    for i in range(6):
        joint = model.getJointId(f"joint{i + 1}")
        com = data.oMi[joint].act(model.inertias[joint].lever)
        assert np.abs(com - params.com_world[i]).max() < 1e-12
        R = data.oMi[joint].rotation
        assert np.abs(R @ model.inertias[joint].inertia @ R.T - params.inertia_world[i]).max() < 1e-12


@pytest.fixture(scope="module")
def bullet_arm():
    client = pybullet.connect(pybullet.DIRECT)
    body = pybullet.loadURDF(str(urdf_path()), useFixedBase=True,
                             flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
    pybullet.setGravity(0, 0, -load_robot_parameters().gravity, physicsClientId=client)
    yield client, body
    pybullet.disconnect(client)


def test_dynamics_match_pybullet(bullet_arm):
    client, body = bullet_arm
    for _ in range(200):
        q, qd, qdd = RNG.uniform(-np.pi, np.pi, 6), RNG.uniform(-3, 3, 6), RNG.uniform(-10, 10, 6)
        M_bullet = np.array(pybullet.calculateMassMatrix(body, list(q), physicsClientId=client))
        assert np.abs(M_bullet - PUMA.mass_matrix(q)).max() < 1e-8
        tau_bullet = pybullet.calculateInverseDynamics(body, list(q), list(qd), list(qdd),
                                                       physicsClientId=client)
        assert np.abs(np.array(tau_bullet) - PUMA.inverse_dynamics(q, qd, qdd)).max() < 1e-8


def test_dynamics_terms_are_consistent():
    for _ in range(50):
        q, qd, qdd = RNG.uniform(-np.pi, np.pi, 6), RNG.uniform(-3, 3, 6), RNG.uniform(-10, 10, 6)
        M = PUMA.mass_matrix(q)
        assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)
        tau = M @ qdd + PUMA.coriolis_torque(q, qd) + PUMA.gravity_torque(q)
        assert np.abs(tau - PUMA.inverse_dynamics(q, qd, qdd)).max() < 1e-10
        assert np.abs(PUMA.coriolis_torque(q, np.zeros(6))).max() < 1e-12


def test_bad_dynamics_input_is_rejected():
    with pytest.raises(ValueError, match="q must"):
        PUMA.mass_matrix(np.zeros(5))
    with pytest.raises(ValueError, match="qd must"):
        PUMA.coriolis_torque(np.zeros(6), [np.nan] * 6)


def test_default_initial_pose_faces_the_wall_misoriented():
    model = PumaModel()
    p, R = model.fk(DEFAULT_INITIAL_JOINT_POSITIONS)
    assert np.allclose(p, [0.45, 0.0, 0.0], atol=1e-12)
    # the tool axis 20 deg off the wall normal, toward -u2 (the thesis' misoriented start)
    assert np.allclose(R[:, 2], [np.cos(np.radians(20)), -np.sin(np.radians(20)), 0.0],
                       atol=1e-12)


def test_mass_matrix_diagonal_is_the_diagonal():
    model = PumaModel()
    for q in RNG.uniform(-np.pi, np.pi, size=(20, 6)):
        assert np.array_equal(model.mass_matrix_diagonal(q), np.diag(model.mass_matrix(q)))
