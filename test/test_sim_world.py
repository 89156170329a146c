"""SimWorld (real PyBullet, in-process): contact stiffness, the corner seam, the F/T sensor, free
dynamics against the Pinocchio model, torque limits, divergence handling and reproducibility."""
import math

import numpy as np
import pybullet as p
import pytest

from puma_force_control.geometry import SEAM_Y, WALL_X, surfaces_for
from puma_force_control.robots.puma import PumaModel
from puma_force_control.rotations import rotation_error
from puma_force_control.trajectory import WALL_ORIENTATION
from puma_sim.world import (
    ContactParameters,
    ContactTrace,
    PhysicsDivergence,
    SensorParameters,
    SimWorld,
    contact_force,
)

DEFAULT_INITIAL_JOINT_POSITIONS = PumaModel().initial_joint_positions  # the thesis start

U1, U2 = np.eye(3)[0], np.eye(3)[1]


@pytest.fixture(scope="module")
def model():
    return PumaModel()


@pytest.fixture(scope="module")
def planar_world():
    with SimWorld(surfaces=surfaces_for("planar")) as world:
        yield world


@pytest.fixture(scope="module")
def corner_world():
    with SimWorld(surfaces=surfaces_for("discontinuous")) as world:
        yield world


def pose_at(model, position):
    """Joint positions with the tip at ``position``, tool along +u1 (the task orientation)."""
    return model.ik(np.asarray(position, float), WALL_ORIENTATION,
                    DEFAULT_INITIAL_JOINT_POSITIONS)


def cartesian_push(model, state, force, target, wn=40.0):
    """Operational-space control: tau that pushes with ``force`` (tool on environment, world)
    along the world axes where it is non-zero, holds the tip on ``target`` along the others and
    the tool orientation, and damps the tip's motion at ``wn``. At rest in contact the contact
    force must balance ``force`` exactly."""
    error = np.where(np.asarray(force) != 0.0, 0.0, np.asarray(target) - state.tip_position)
    error = np.concatenate((error, rotation_error(WALL_ORIENTATION, state.tip_rotation)))
    J = model.jacobian(state.q)
    inertia = np.linalg.inv(J @ np.linalg.solve(model.mass_matrix(state.q), J.T))
    wrench = np.concatenate((force, np.zeros(3)))
    wrench += inertia @ (wn**2 * error - 2.0 * wn * (J @ state.qd))
    return model.gravity_torque(state.q) + J.T @ wrench


def settle(world, model, force, target, seconds=0.6, start=None):
    state = world.reset(pose_at(model, target if start is None else start))
    for _ in range(int(seconds * world.rate_hz)):
        state = world.step(cartesian_push(model, state, np.asarray(force, float), target))
    return state


@pytest.mark.parametrize("push", [5.0, 15.0, 30.0, 50.0])
def test_static_contact_force_is_stiffness_times_interference(planar_world, model, push):
    k = ContactParameters().stiffness
    state = settle(planar_world, model, push * U1, (WALL_X, 0.0, 0.0))
    interference = state.tip_position[0] - WALL_X
    assert np.linalg.norm(state.qd) < 1e-4  # static
    assert state.contact_force[0] == pytest.approx(k * interference, rel=5e-3)
    # and the arm really is held by it: the pushed force is balanced by the contact alone
    assert state.contact_force == pytest.approx(push * U1, rel=5e-3, abs=1e-3)
    assert interference == pytest.approx(push / k, rel=5e-3)


def test_default_stiffness_is_the_series_spring_of_eq_4_16():
    contact = ContactParameters()
    assert contact.stiffness == pytest.approx(1.0 / (1.0 / 1e6 + 1.0 / 5000.0))
    assert 2e-3 < 15.0 / contact.stiffness < 5e-3  # 15 N is a few millimetres


def test_ft_sensor_reads_contact_plus_tool_weight(planar_world, model):
    state = settle(planar_world, model, 15.0 * U1, (WALL_X, 0.0, 0.0))
    R = state.tip_rotation
    weight = model.tool_mass * model.gravity
    d = np.array([0.0, 0.0, 0.12])  # sensor origin -> tip, sensor frame
    expected_force = R.T @ (weight - state.contact_force)
    expected_torque = (np.cross(model.tool_com, R.T @ weight)
                       - np.cross(d, R.T @ state.contact_force))
    assert state.ft_force == pytest.approx(expected_force, abs=1e-3)
    assert state.ft_torque == pytest.approx(expected_torque, abs=1e-3)
    # tool along +u1: pressing the wall with 15 N compresses the sensor along its z
    assert state.ft_force[2] == pytest.approx(-15.0, rel=5e-3)


def test_ft_sensor_at_rest_in_free_space_reads_the_tool_weight(model):
    with SimWorld() as world:
        state = world.reset()
        R = state.tip_rotation
        weight = model.tool_mass * model.gravity
        assert not state.in_contact
        assert state.ft_force == pytest.approx(R.T @ weight, abs=1e-12)
        assert state.ft_torque == pytest.approx(np.cross(model.tool_com, R.T @ weight), abs=1e-12)


def test_corner_seam_is_solid_along_a_line_through_it():
    surfaces = surfaces_for("discontinuous")
    contact = ContactParameters()
    depth = 0.003
    for y in np.linspace(SEAM_Y - 0.02, SEAM_Y + 0.01, 61):
        force = contact_force(surfaces, contact, np.array([WALL_X + depth, y, 0.0]), np.zeros(3))
        assert force[0] == pytest.approx(contact.stiffness * depth)  # the wall never lets go
        assert force[1] == pytest.approx(contact.stiffness * max(0.0, y - SEAM_Y))


def test_tip_pushed_along_the_wall_into_the_corner_stops_at_the_seam(corner_world, model):
    k = ContactParameters().stiffness
    state = corner_world.reset(pose_at(model, (WALL_X, SEAM_Y - 0.03, 0.0)))
    for i in range(1200):
        # press the wall with 15 N; after 0.2 s also push 20 N along +u2, into the corner wall
        force = np.array([15.0, 20.0 if i >= 200 else 0.0, 0.0])
        state = corner_world.step(cartesian_push(model, state, force, (WALL_X, SEAM_Y - 0.03, 0.0)))
        assert state.tip_position[1] < SEAM_Y + 0.01
        assert state.tip_position[0] > WALL_X  # the wall held all along
    assert state.contact_force == pytest.approx([15.0, 20.0, 0.0], rel=5e-3, abs=1e-6)
    interference = state.tip_position[:2] - [WALL_X, SEAM_Y]
    assert interference == pytest.approx(np.array([15.0, 20.0]) / k, rel=5e-3)


def test_gravity_torques_hold_the_arm_within_a_milliradian(model):
    with SimWorld() as world:
        q0 = world.state.q
        worst = 0.0
        for _ in range(int(world.rate_hz)):
            state = world.step(model.gravity_torque(world.state.q))
            worst = max(worst, np.abs(state.q - q0).max())
        assert worst < 1e-3
        assert state.time == pytest.approx(1.0)


def test_zero_torques_fall_as_the_model_predicts(model):
    with SimWorld() as world:
        q, qd = world.state.q.copy(), np.zeros(6)
        for _ in range(300):
            state = world.step(np.zeros(6))
            # PyBullet integrates semi-implicit Euler: velocity first, then position, at each of
            # the step's physics substeps
            for _ in range(world.physics_substeps):
                qd = qd + world.physics_dt * model.forward_dynamics(q, qd, np.zeros(6))
                q = q + world.physics_dt * qd
        assert np.abs(state.q - world.initial_joint_positions).max() > 1.0  # it did fall
        assert state.q == pytest.approx(q, abs=1e-9)
        assert state.qd == pytest.approx(qd, abs=1e-8)


def test_torques_are_clamped_to_the_limits(model):
    with SimWorld() as world:
        state = world.step(np.full(6, 1e6))
        assert state.tau == pytest.approx(world.torque_limits)
        assert world.saturated.all()
        # finite values whose sum overflows are finite torques too (main raised 'tau must be
        # finite' and puma_sim died)
        state = world.step([1e308, 1e308, 0.0, 0.0, 0.0, -1e308])
        assert state.tau == pytest.approx([*world.torque_limits[:2], 0.0, 0.0, 0.0,
                                           -world.torque_limits[5]])
        state = world.step(model.gravity_torque(state.q))
        assert not world.saturated.any()


def test_malformed_torques_are_refused():
    with SimWorld() as world:
        for bad in ([np.nan] * 6, [np.inf] + [0.0] * 5, [0.0] * 5):
            with pytest.raises(ValueError):
                world.step(bad)
        assert world.state.step == 0


def test_divergence_is_detected_and_reset_recovers(model):
    stiff = ContactParameters(sensor_stiffness=1e9, environment_stiffness=1e9)
    # one substep a step: a 1e9 N/m wall blows the integration up (the default's substeps hold it)
    with SimWorld(surfaces=surfaces_for("planar"), contact=stiff, physics_substeps=1) as world:
        world.reset(pose_at(model, (WALL_X + 0.001, 0.0, 0.0)))
        with pytest.raises(PhysicsDivergence, match="joint speed"):
            for _ in range(100):
                world.step(model.gravity_torque(world.state.q))
        time_before = world.time
        state = world.reset(next_step=True)
        assert np.isfinite(state.q).all() and not state.in_contact
        assert state.q == pytest.approx(world.initial_joint_positions)
        assert state.time == pytest.approx(time_before + world.dt)  # in place of the failed step
        assert world.reset().time == state.time  # the clock is never set back


def test_ft_noise_is_seeded_and_the_lowpass_smooths_it(model):
    def readings(sensor, steps=400):
        with SimWorld(sensor=sensor) as world:
            return np.array([world.step(model.gravity_torque(world.state.q)).ft_force
                             for _ in range(steps)])

    clean = readings(SensorParameters())
    noisy = readings(SensorParameters(noise_std=0.5, seed=3))
    assert np.array_equal(noisy, readings(SensorParameters(noise_std=0.5, seed=3)))
    assert np.std(noisy - clean) == pytest.approx(0.5, rel=0.1)
    filtered = readings(SensorParameters(noise_std=0.5, lowpass_hz=20.0, seed=3))
    assert np.std((filtered - clean)[100:]) < 0.2


def test_ft_bias_and_drift_offset_the_reading_by_bias_plus_rate_times_sim_time(model):
    bias = (5.0, -1.0, 0.5, 0.1, 0.0, -0.2)
    rate = (0.2, 0.0, 0.0, 0.0, 0.01, 0.0)

    def readings(sensor, steps=300):
        with SimWorld(sensor=sensor) as world:
            out = []
            for _ in range(steps):
                state = world.step(model.gravity_torque(world.state.q))
                out.append((state.time, *state.ft_force, *state.ft_torque))
            return np.array(out)

    clean = readings(SensorParameters())
    biased = readings(SensorParameters(bias=bias, drift_rate=rate))
    times = clean[:, 0]
    expected = np.asarray(bias) + np.outer(times, rate)
    assert times[-1] > 0.25
    assert biased[:, 1:] - clean[:, 1:] == pytest.approx(expected, abs=1e-9)
    with pytest.raises(ValueError, match="bias must be 6 finite values"):
        SensorParameters(bias=(1.0, 2.0))
    with pytest.raises(ValueError, match="drift_rate must be 6 finite values"):
        SensorParameters(drift_rate=(math.nan,) * 6)


def test_same_inputs_give_bit_identical_trajectories(model):
    def run():
        with SimWorld(surfaces=surfaces_for("planar")) as world:
            state = world.reset(pose_at(model, (WALL_X - 0.002, 0.0, 0.0)))
            out = []
            for _ in range(300):
                state = world.step(cartesian_push(model, state, 10.0 * U1, (WALL_X, 0.01, 0.0)))
                out.append(np.concatenate((state.q, state.qd, state.contact_force)))
            return np.array(out)

    first, second = run(), run()
    assert np.array_equal(first, second)
    assert np.abs(first[:, 12]).max() > 1.0  # the run did touch the wall


def test_contact_damping_and_friction_act_on_the_robot():
    surfaces = surfaces_for("planar")
    inside = np.array([WALL_X + 0.002, 0.0, 0.0])
    contact = ContactParameters(damping=100.0, friction_coefficient=0.5)
    k = contact.stiffness
    pressing = contact_force(surfaces, contact, inside, np.array([0.01, 0.0, 0.0]))
    assert pressing[0] == pytest.approx(k * 0.002 + 100.0 * 0.01)
    sliding = contact_force(surfaces, contact, inside, np.array([0.0, 1.0, 0.0]))
    assert sliding[1] == pytest.approx(0.5 * k * 0.002, rel=1e-3)  # drags the surface along +u2
    receding = contact_force(surfaces, contact, inside, np.array([-1.0, 0.0, 0.0]))
    assert not receding.any()  # no adhesion


@pytest.mark.parametrize("bad", [dict(sensor_stiffness=-1.0), dict(environment_stiffness=0.0),
                                 dict(damping=-1.0), dict(friction_coefficient=float("nan"))])
def test_invalid_contact_parameters_are_refused(bad):
    with pytest.raises(ValueError):
        ContactParameters(**bad)


def test_gui_trace_boxes_and_lines_on_the_faces():
    with SimWorld(surfaces=surfaces_for("discontinuous")) as world:  # DIRECT: draws all the same
        client = world.physics_client
        bodies = p.getNumBodies(physicsClientId=client)
        trace = ContactTrace(client, world.surfaces)
        assert p.getNumBodies(physicsClientId=client) == bodies + 2  # one box per surface
        assert trace.surface_point([WALL_X + 0.003, 0.0, 0.0]) == pytest.approx(
            [WALL_X - ContactTrace.LIFT, 0.0, 0.0])
        assert trace.surface_point([WALL_X - 0.01, 0.0, 0.0]) is None
        assert trace.width(0.0) < trace.width(5.0) < trace.width(15.0) <= ContactTrace.MAX_WIDTH


def test_control_period_holds_the_torque_for_whole_physics_steps(model):
    """step_control is a zero-order hold: N physics steps with one torque, bit for bit."""
    tau = model.gravity_torque(DEFAULT_INITIAL_JOINT_POSITIONS) + np.array([2.0, -3.0, 1.0, 0.1,
                                                                             0.0, 0.05])
    with SimWorld(control_period=0.003) as held, SimWorld() as stepped:
        assert held.steps_per_control == 3 and held.control_period == pytest.approx(0.003)
        for _ in range(4):
            a = held.step_control(tau)
            for _ in range(3):
                b = stepped.step(tau)
        assert a.step == b.step == 12
        assert np.array_equal(a.q, b.q) and np.array_equal(a.qd, b.qd)
        assert held.reset(next_step=True).time == pytest.approx(0.015)  # one period, on the grid


@pytest.mark.parametrize("period", [0.0025, -0.001, float("nan")])
def test_control_period_must_be_whole_physics_steps(period):
    with pytest.raises(ValueError, match="control_period"):
        SimWorld(control_period=period)


def test_divergence_inside_a_control_period_keeps_the_clock_on_its_grid(model):
    stiff = ContactParameters(sensor_stiffness=1e9, environment_stiffness=1e9)
    with SimWorld(surfaces=surfaces_for("planar"), contact=stiff, control_period=0.004,
                  physics_substeps=1) as world:
        world.reset(pose_at(model, (WALL_X + 0.001, 0.0, 0.0)))
        with pytest.raises(PhysicsDivergence):
            for _ in range(50):
                world.step_control(model.gravity_torque(world.state.q))
        assert world.state.step % 4 == 0
        assert world.reset(next_step=True).step % 4 == 0


# -- physics substeps (issue 18: results must not depend on the integration step) -------------

def _displacement_after_one_period(substeps, tau_extra):
    """q after one 1 ms step from rest under gravity compensation plus ``tau_extra``, minus q0."""
    with SimWorld(physics_substeps=substeps) as world:
        state = world.reset()
        tau = PumaModel().gravity_torque(state.q) + tau_extra
        return world.step_control(tau).q - state.q


def test_substeps_converge_to_the_held_torque_response():
    """Semi-implicit Euler moves a body by T^2 a (N + 1) / (2 N) over N substeps under a held
    torque: twice the exact T^2 a / 2 at N = 1, 9/8 of it at N = 8. The world's substeps must
    show that ratio against a fine reference (N = 64), joint by joint where the push moves it."""
    tau = np.array([2.0, -3.0, 1.5, 0.05, 0.05, 0.02])
    fine = _displacement_after_one_period(64, tau)
    exact = fine * (2 * 64) / (64 + 1)   # the limit N -> infinity of the Euler series
    moved = np.abs(exact) > 1e-9
    for n in (1, 2, 8):
        ratio = _displacement_after_one_period(n, tau)[moved] / exact[moved]
        np.testing.assert_allclose(ratio, (n + 1) / (2 * n), rtol=2e-3)


def test_substeps_recompute_the_contact_force_within_a_period(model):
    """A tip resting on the wall and pushed harder: with substeps, the wall's reaction builds up
    inside the period, so the tip penetrates less than with the force of the period's start held
    (one substep); a finer N converges (N = 16 and 32 agree far better than 1 and 16)."""
    target = np.array([WALL_X + 0.003, 0.0, 0.0])

    def depth_after(substeps):
        with SimWorld(surfaces=surfaces_for("planar"), physics_substeps=substeps,
                      control_period=0.005) as world:
            state = world.reset(pose_at(model, target))
            push = cartesian_push(model, state, np.array([60.0, 0.0, 0.0]), target)
            return world.step_control(push).tip_position[0] - WALL_X

    d1, d16, d32 = depth_after(1), depth_after(16), depth_after(32)
    assert d16 < d1
    assert abs(d32 - d16) < 0.2 * abs(d16 - d1)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_physics_substeps_must_be_a_whole_number(bad):
    with pytest.raises(ValueError, match="physics_substeps"):
        SimWorld(physics_substeps=bad)


def test_substeps_keep_the_world_deterministic(model):
    def run():
        with SimWorld(surfaces=surfaces_for("planar"), physics_substeps=4,
                      control_period=0.002) as world:
            state = world.reset(pose_at(model, [WALL_X - 0.002, 0.0, 0.0]))
            for _ in range(100):
                state = world.step_control(cartesian_push(model, state, [15.0, 0.0, 0.0],
                                                          [WALL_X, 0.0, 0.0]))
            return np.concatenate((state.q, state.qd, state.contact_force, state.ft_force))

    assert np.array_equal(run(), run())
