"""puma_sim's force guard (puma_sim/force_guard.py) on the real SimWorld (PyBullet): the contact
force stays below the bound when commands go stale or press too hard (issue 19 HIGH 4)."""
import numpy as np
import pytest

from puma_force_control.geometry import WALL_X, surfaces_for
from puma_force_control.robots.puma import PumaModel
from puma_force_control.rotations import rotation_error
from puma_force_control.trajectory import WALL_ORIENTATION
from puma_sim.force_guard import ENGAGE, TARGET, ForceGuard
from puma_sim.world import SimWorld

BOUND = 100.0  # N
U1 = np.eye(3)[0]


@pytest.fixture(scope="module")
def model():
    return PumaModel()


@pytest.fixture(scope="module")
def world(model):
    with SimWorld(model, surfaces=surfaces_for("planar")) as w:
        yield w


def push(model, state, force, wn=40.0):
    """Operational-space push with ``force`` along u1, the tip held along u2/u3 and the tool's
    orientation (a controller pressing on the wall)."""
    target = np.array([state.tip_position[0], 0.0, 0.0])
    error = np.where(U1 != 0.0, 0.0, target - state.tip_position)
    error = np.concatenate((error, rotation_error(WALL_ORIENTATION, state.tip_rotation)))
    J = model.jacobian(state.q)
    inertia = np.linalg.inv(J @ np.linalg.solve(model.mass_matrix(state.q), J.T))
    wrench = np.concatenate((force * U1, np.zeros(3)))
    wrench += inertia @ (wn ** 2 * error - 2.0 * wn * (J @ state.qd))
    return model.gravity_torque(state.q) + J.T @ wrench


def start(world, model):
    q = model.ik(np.array([WALL_X - 0.002, 0.0, 0.0]), WALL_ORIENTATION,
                 model.initial_joint_positions)
    return world.reset(q)


def test_a_controller_pressing_too_hard_is_held_below_the_bound(world, model):
    guard = ForceGuard(model, BOUND, world.contact, world.surfaces, world.control_period)
    state = start(world, model)
    forces = []
    for _ in range(1500):   # 1.5 s of a fresh command pushing 300 N
        state = world.step_control(guard.torque(state, push(model, state, 300.0), stale=False))
        forces.append(np.linalg.norm(state.contact_force))
    forces = np.array(forces)
    assert guard.engagements >= 1 and not guard.exceeded
    assert forces.max() <= BOUND, forces.max()
    assert forces[-500:].max() >= TARGET * BOUND * 0.9   # still pressing, not lost contact


def test_stale_commands_hold_and_back_off_along_the_normal(world, model):
    guard = ForceGuard(model, BOUND, world.contact, world.surfaces, world.control_period)
    state = start(world, model)
    for _ in range(500):    # fresh: pressing 60 N, below the guard
        state = world.step_control(guard.torque(state, push(model, state, 60.0), stale=False))
    assert guard.holding is None and 50.0 < np.linalg.norm(state.contact_force) < 70.0
    late = push(model, state, 400.0)   # then the controller falls behind on a harder command
    forces = []
    for _ in range(1000):
        state = world.step_control(guard.torque(state, late, stale=True))
        forces.append(np.linalg.norm(state.contact_force))
    assert guard.reason == "stale" and max(forces) <= ENGAGE * BOUND
    assert forces[-1] > 30.0   # held on the wall, not thrown off it
    # commands come back: the guard hands over at once (its force is below the target)
    command = push(model, state, 60.0)
    assert np.array_equal(guard.torque(state, command, stale=False), command)
    assert guard.holding is None


def test_above_the_target_a_stale_hold_backs_off_below_it(world, model):
    guard = ForceGuard(model, BOUND, world.contact, world.surfaces, world.control_period)
    state = start(world, model)
    for _ in range(600):    # 85 N: above the target (80 N), below where the guard engages
        state = world.step_control(guard.torque(state, push(model, state, 85.0), stale=False))
    assert guard.holding is None
    for _ in range(600):
        state = world.step_control(guard.torque(state, push(model, state, 85.0), stale=True))
    force = np.linalg.norm(state.contact_force)
    assert 30.0 < force <= TARGET * BOUND, force   # backed off to the target or below, on the wall
    assert not guard.exceeded


@pytest.mark.parametrize("gap, pushing", [(0.03, 1000.0), (0.1, 2000.0), (0.2, 5000.0),
                                          (0.3, 10000.0)])
def test_a_tip_arriving_fast_is_held_before_the_force_passes_the_bound(model, gap, pushing):
    """Issue 19 HIGH 4 under load: a controller that fell behind drives the tip into the wall at
    metres per second. Checked only where the tip is, the force overran the bound by a braking
    distance's penetration (240 N for a 200 N bound at 2.2 m/s, 345 N at 4.2 m/s); the guard's
    look-ahead (x + v h) holds it before it gets there. At the 2 ms period of the real-time runs."""
    bound = 2.0 * BOUND
    with SimWorld(model, surfaces=surfaces_for("planar"), control_period=0.002) as world:
        q = model.ik(np.array([WALL_X - gap, 0.0, 0.0]), WALL_ORIENTATION,
                     model.initial_joint_positions)
        state = world.reset(q)
        guard = ForceGuard(model, bound, world.contact, world.surfaces, world.control_period)
        speeds, forces = [], []
        for _ in range(500):
            state = world.step_control(guard.torque(state, push(model, state, pushing),
                                                    stale=False))
            speeds.append(state.tip_velocity[0])
            forces.append(np.linalg.norm(state.contact_force))
    assert max(speeds) > 2.0                      # it did arrive fast
    assert guard.engagements >= 1 and not guard.exceeded, max(forces)
    assert max(forces) <= ENGAGE * bound, max(forces)
    assert max(forces[-100:]) > 0.5 * bound       # and it still presses: not thrown off
