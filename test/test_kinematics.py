"""Analytic kinematics (thesis eqs. 4.7-4.15) against the URDF and against themselves."""
import numpy as np
import pinocchio as pin
import pybullet
import pytest

from puma_force_control.model import urdf_path
from puma_force_control.robots.puma import PumaModel

KIN = PumaModel().kinematics

SEED = 20030901


def random_configurations(n):
    """The same n configurations whatever ran before (tests may run in any order, or split over
    pytest-xdist's workers)."""
    return np.random.default_rng(SEED).uniform(-np.pi, np.pi, size=(n, 6))


def test_fk_matches_urdf_in_pinocchio_to_1e9():
    """The URDF's own kinematics in double precision (Pinocchio frame placement of tool_tip)."""
    model = pin.buildModelFromUrdf(str(urdf_path()))
    data = model.createData()
    tip = model.getFrameId("tool_tip")
    for q in random_configurations(1000):
        pin.framesForwardKinematics(model, data, q)
        p, R = KIN.forward_kinematics(q)
        assert np.abs(data.oMf[tip].translation - p).max() < 1e-9
        assert np.abs(data.oMf[tip].rotation - R).max() < 1e-9


def test_fk_matches_urdf_in_pybullet():
    """PyBullet's link state of the tip frame. Its Python API hands poses back rounded to float32
    (e.g. 7.45e-9 = 2**-27 for a zero), so it is compared at that precision; the 1e-9 check is
    the Pinocchio test above, on the same URDF."""
    client = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(urdf_path()), useFixedBase=True,
                                 flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        index = {pybullet.getJointInfo(body, i, physicsClientId=client)[12].decode(): i
                 for i in range(pybullet.getNumJoints(body, physicsClientId=client))}
        joints = [index[f"link{i}"] for i in range(1, 7)]
        for q in random_configurations(1000):
            for j, angle in zip(joints, q):
                pybullet.resetJointState(body, j, angle, physicsClientId=client)
            state = pybullet.getLinkState(body, index["tool_tip"], computeForwardKinematics=True,
                                          physicsClientId=client)
            R_bullet = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            p, R = KIN.forward_kinematics(q)
            assert np.abs(np.array(state[4]) - p).max() < 2e-7
            assert np.abs(R_bullet - R).max() < 2e-6
    finally:
        pybullet.disconnect(client)


def test_ik_round_trip_every_branch():
    count = 0
    for q in random_configurations(10000):
        p, R = KIN.forward_kinematics(q)
        solutions = KIN.inverse_kinematics_all(p, R, q)
        assert len(solutions) == 8
        for sol in solutions:
            p2, R2 = KIN.forward_kinematics(sol)
            assert np.abs(p2 - p).max() < 1e-9 and np.abs(R2 - R).max() < 1e-9
            count += 1
        # the pose came from q: the nearest branch is q itself, to rounding amplified near the
        # wrist singularity (q5 = 0, where q4 and q6 are found from terms scaled by sin q5)
        tolerance = 1e-9 + 1e-10 / abs(np.sin(q[4]))
        assert np.abs(KIN.inverse_kinematics(p, R, q) - q).max() < tolerance
    assert count == 80000


def test_ik_wraps_angles_to_q_near():
    q = np.array([0.3, -0.8, 2.5, 0.4, -0.7, 0.2])
    near = q + 2 * np.pi * np.array([1, -1, 0, 2, 0, -1]) + 1e-3
    p, R = KIN.forward_kinematics(q)
    assert np.abs(KIN.inverse_kinematics(p, R, near) - (near - 1e-3)).max() < 1e-9


def test_path_through_wrist_singularity_keeps_branch():
    """q5 sweeps through 0: joints 1-3 never jump and q4 is held at the singular point."""
    q_start = np.array([0.2, -0.9, 2.4, 0.5, -0.3, 0.1])
    q_prev = q_start.copy()
    for q5 in np.linspace(-0.3, 0.3, 601):  # passes exactly through 0
        q = q_start.copy()
        q[4] = q5
        p, R = KIN.forward_kinematics(q)
        sol = KIN.inverse_kinematics(p, R, q_prev)
        assert np.abs(sol[:3] - q_prev[:3]).max() < 1e-9
        assert np.abs(sol[3] - q_prev[3]).max() < 1e-6
        p2, R2 = KIN.forward_kinematics(sol)
        assert np.abs(p2 - p).max() < 1e-9 and np.abs(R2 - R).max() < 1e-9
        q_prev = sol


def test_jacobian_matches_finite_differences_of_fk():
    h = 1e-6
    for point in ("tip", "wrist"):
        for q in random_configurations(200):
            J = KIN.jacobian(q, point=point)
            p0, R0 = KIN.forward_kinematics(q)
            for k in range(6):
                dq = np.zeros(6)
                dq[k] = h
                fk = KIN.forward_kinematics if point == "tip" else (
                    lambda x: (KIN.wrist_position(x), KIN.forward_kinematics(x)[1]))
                (pp, Rp), (pm, Rm) = fk(q + dq), fk(q - dq)
                assert np.abs((pp - pm) / (2 * h) - J[:3, k]).max() < 1e-6
                W = (Rp - Rm) / (2 * h) @ R0.T  # eq. 4.14: col[dC/dq C^t]
                omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
                assert np.abs(omega - J[3:, k]).max() < 1e-6


@pytest.mark.parametrize("bad", [np.zeros(5), np.zeros((6, 1)), [0, 0, np.nan, 0, 0, 0], [np.inf] * 6])
def test_bad_joint_vectors_are_rejected(bad):
    with pytest.raises(ValueError, match="q"):
        KIN.forward_kinematics(bad)
    with pytest.raises(ValueError):
        KIN.jacobian(bad)


def test_bad_poses_are_rejected():
    q = np.zeros(6)
    with pytest.raises(ValueError, match="out of reach"):
        KIN.inverse_kinematics(np.array([2.0, 0.0, 0.0]), np.eye(3), q)
    with pytest.raises(ValueError, match="rotation"):
        KIN.inverse_kinematics(np.array([0.4, 0.0, 0.0]), 2 * np.eye(3), q)
    with pytest.raises(ValueError, match="p must"):
        KIN.inverse_kinematics(np.array([np.nan, 0.0, 0.0]), np.eye(3), q)
    with pytest.raises(ValueError, match="point"):
        KIN.jacobian(q, point="elbow")
    # a wrist point on the joint-1 axis lies inside the shoulder-offset cylinder
    with pytest.raises(ValueError, match="shoulder offset"):
        KIN.inverse_kinematics(np.array([0.0, 0.0, 0.12 + 0.3]), np.eye(3), q)
