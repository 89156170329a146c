"""Task reference generators (ROS-free): geometry, smoothness, force, reachability, streaming."""
import math

import numpy as np
import pytest

from puma_force_control.geometry import SEAM_Y, WALL_X
from puma_force_control.reference_buffer import ReferenceBuffer
from puma_force_control.robots import load_robot
from puma_force_control.rotations import matrix_log
from puma_force_control.tools.inprocess import feed
from puma_force_control.trajectory import (
    TASKS,
    ReferenceStream,
    TaskParameters,
    build_task,
    task_from_parameters,
)

MS = 1_000_000  # ns
MODEL = load_robot()


def make_task(name, **overrides):
    return task_from_parameters(TaskParameters(task=name, **overrides))


def smooth_task(name, **overrides):
    return make_task(name, profile="smooth", **overrides)


def boundaries(task):
    return [s.t_start for s in task.segments[1:]] + [task.path_end_time]


@pytest.mark.parametrize("profile", ["thesis", "smooth"])
@pytest.mark.parametrize("name", TASKS)
def test_velocity_and_acceleration_are_the_derivatives_everywhere(name, profile):
    task = make_task(name, profile=profile)
    h = 1e-5
    for t in np.arange(0.0, task.end_time, 0.01) + 0.003:
        before, now, after = task.sample(t - h), task.sample(t), task.sample(t + h)
        np.testing.assert_allclose(
            (after.position - before.position) / (2 * h), now.linear_velocity, atol=1e-6)
        np.testing.assert_allclose(
            (after.linear_velocity - before.linear_velocity) / (2 * h), now.linear_acceleration,
            atol=1e-4)
        omega = matrix_log(after.rotation @ before.rotation.T) / (2 * h)
        np.testing.assert_allclose(omega, now.angular_velocity, atol=1e-6)
        np.testing.assert_allclose(
            (after.angular_velocity - before.angular_velocity) / (2 * h),
            now.angular_acceleration, atol=1e-4)


@pytest.mark.parametrize("name", TASKS)
def test_smooth_pose_velocity_and_acceleration_are_continuous_at_phase_boundaries(name):
    task = smooth_task(name)
    eps = 1e-7
    for tb in boundaries(task):
        left, right = task.sample(tb - eps), task.sample(tb + eps)
        for attr in ("position", "rotation", "linear_velocity", "angular_velocity",
                     "linear_acceleration", "angular_acceleration"):
            np.testing.assert_allclose(getattr(left, attr), getattr(right, attr), atol=1e-5,
                                       err_msg=f"{attr} jumps at t = {tb} s")


@pytest.mark.parametrize("name", TASKS)
def test_smooth_starts_at_the_initial_pose_and_reaches_the_surface_after_the_approach(name):
    params = TaskParameters(task=name, profile="smooth")
    p0, R0 = MODEL.fk(MODEL.initial_joint_positions)
    task = task_from_parameters(params)
    start = task.sample(0.0)
    np.testing.assert_allclose(start.position, p0, atol=1e-12)
    np.testing.assert_allclose(start.rotation, R0, atol=1e-12)
    np.testing.assert_allclose(start.linear_velocity, 0.0, atol=1e-12)
    on_surface = task.sample(params.approach_time)
    assert on_surface.position[0] == pytest.approx(WALL_X)
    expected_axis = [1.0, 0.0, 0.0] if name != "discontinuous_circle" else [0.5 ** 0.5] * 2 + [0]
    np.testing.assert_allclose(on_surface.rotation[:, 2], expected_axis, atol=1e-12)


@pytest.mark.parametrize("name", TASKS)
def test_thesis_runs_the_path_from_t0_at_constant_rate_with_the_task_orientation(name):
    """Simulink's clock-driven reference: on the path at t = 0, whatever the robot's pose, at full
    speed from the first instant, with the task's orientation (the robot starts misoriented)."""
    task = make_task(name)
    assert task.path_start_time == 0.0
    start, later = task.sample(0.0), task.sample(0.5)
    expected_axis = [1.0, 0.0, 0.0] if name != "discontinuous_circle" else [0.5 ** 0.5] * 2 + [0]
    for point in (start, later):
        np.testing.assert_allclose(point.rotation[:, 2], expected_axis, atol=1e-12)
        np.testing.assert_allclose(point.angular_velocity, 0.0)
    speeds = [np.linalg.norm(task.sample(t).linear_velocity)
              for t in np.linspace(0.0, task.path_end_time - 1e-6, 50)]
    np.testing.assert_allclose(speeds, speeds[0], rtol=1e-9)
    assert speeds[0] > 0.05
    start_pose = MODEL.fk(MODEL.initial_joint_positions)
    assert np.linalg.norm(start.position - start_pose[0]) > 0.1  # the robot starts off the path
    end = task.sample(task.path_end_time)
    np.testing.assert_allclose(end.linear_velocity, 0.0)  # stops at the end and holds
    np.testing.assert_allclose(task.sample(task.end_time).position, end.position)


def test_thesis_circle_takes_half_a_circle_per_switch_time():
    task = make_task("circle")
    assert task.path_end_time == pytest.approx(6.0)
    np.testing.assert_allclose(task.sample(0.0).position, [WALL_X, 0.0, 0.1], atol=1e-12)
    np.testing.assert_allclose(task.sample(3.0).position, [WALL_X, 0.0, -0.1], atol=1e-12)
    np.testing.assert_allclose(task.sample(1.5).position, [WALL_X, -0.1, 0.0], atol=1e-12)
    assert task.sample(0.0).linear_velocity[1] < 0.0  # first towards -u2


def test_thesis_discontinuous_circle_turns_the_corner_at_speed():
    task = make_task("discontinuous_circle")
    before, after = task.sample(3.0 - 1e-9), task.sample(3.0)
    np.testing.assert_allclose(before.position, [WALL_X, SEAM_Y, -0.1], atol=1e-8)
    np.testing.assert_allclose(after.position, before.position, atol=1e-8)
    v_in, v_out = before.linear_velocity, after.linear_velocity
    assert np.linalg.norm(v_in) == pytest.approx(math.pi * 0.1 / 3.0)
    assert np.linalg.norm(v_out) == pytest.approx(np.linalg.norm(v_in))
    assert v_in[1] > 0.0 and v_out[0] < 0.0 and abs(v_in @ v_out) < 1e-12  # a 90 deg turn
    np.testing.assert_allclose(task.force(2.999), [15.0, 0.0, 0.0])
    np.testing.assert_allclose(task.force(3.0), [0.0, 15.0, 0.0])


def test_line_runs_the_diagonal_at_the_mean_speed():
    task = smooth_task("line")
    segment = task.segments[1]
    np.testing.assert_allclose(task.sample(segment.t_start).position, [0.6, -0.1, 0.05])
    np.testing.assert_allclose(task.sample(segment.t_end).position, [0.6, 0.15, -0.05])
    assert segment.duration == pytest.approx(math.hypot(0.25, 0.1) / TaskParameters.speed)
    short = smooth_task("line", line_length=0.1)
    assert np.linalg.norm(short.sample(short.end_time).position - [0.6, -0.1, 0.05]) == (
        pytest.approx(0.1))


@pytest.mark.parametrize("profile", ["thesis", "smooth"])
def test_circle_stays_on_the_circle_and_closes(profile):
    task = make_task("circle", radius=0.08, profile=profile)
    for t in np.linspace(task.path_start_time, task.path_end_time, 200):
        p = task.sample(t).position
        assert p[0] == pytest.approx(WALL_X)
        assert math.hypot(p[1], p[2]) == pytest.approx(0.08)
    np.testing.assert_allclose(task.sample(task.path_end_time).position, [WALL_X, 0.0, 0.08],
                               atol=1e-12)


def test_smooth_discontinuous_circle_stops_at_the_seam_and_switches_force_axis():
    task = smooth_task("discontinuous_circle")
    assert task.segments[2].t_start == pytest.approx(3.0)
    for t in np.linspace(1.0, 3.0, 50):
        p = task.sample(t).position
        assert p[0] == pytest.approx(WALL_X) and p[1] <= SEAM_Y + 1e-12
    for t in np.linspace(3.0, 5.0, 50):
        p = task.sample(t).position
        assert p[1] == pytest.approx(SEAM_Y) and p[0] <= WALL_X + 1e-12
    at_seam = task.sample(3.0)
    np.testing.assert_allclose(at_seam.position, [WALL_X, SEAM_Y, -0.1], atol=1e-12)
    np.testing.assert_allclose(at_seam.linear_velocity, 0.0, atol=1e-12)
    np.testing.assert_allclose(task.force(2.999), [15.0, 0.0, 0.0])
    np.testing.assert_allclose(task.force(3.0), [0.0, 15.0, 0.0])


@pytest.mark.parametrize("name", TASKS)
def test_force_presses_from_the_start(name):
    task = make_task(name)
    assert np.linalg.norm(task.force(0.0)) == pytest.approx(15.0)


def test_force_profiles():
    ramp = make_task("line", force_profile="ramp", force_ramp_time=2.0, desired_force=10.0)
    assert ramp.force(0.5)[0] == pytest.approx(2.5)
    assert ramp.force(3.0)[0] == pytest.approx(10.0)
    sine = make_task("line", force_profile="sine", force_amplitude=4.0, force_frequency=0.5)
    assert sine.force(1.0)[0] == pytest.approx(15.0 + 4.0 * math.sin(math.pi))
    assert sine.force(0.5)[0] == pytest.approx(19.0)
    step = make_task("line", force_profile="step", force_step_time=2.0, force_step_value=10.0)
    assert step.force(1.999)[0] == 15.0 and step.force(2.0)[0] == 10.0


def test_reference_holds_the_task_orientation_from_the_start_when_not_aligning():
    task = smooth_task("discontinuous_circle", align_during_approach=False)
    np.testing.assert_allclose(task.sample(0.0).rotation[:, 2], [0.5 ** 0.5] * 2 + [0], atol=1e-12)
    np.testing.assert_allclose(task.sample(0.5).angular_velocity, 0.0)


@pytest.mark.parametrize("profile, align", [("smooth", True), ("smooth", False), ("thesis", True)])
@pytest.mark.parametrize("name", TASKS)
def test_every_reference_pose_is_reachable_on_one_smooth_branch(name, profile, align):
    params = TaskParameters(task=name, profile=profile, align_during_approach=align)
    task = task_from_parameters(params)
    start = task.sample(0.0)   # without aligning, the reference starts off the robot's pose
    q = MODEL.ik(start.position, start.rotation, MODEL.initial_joint_positions)
    for t in np.arange(0.0, task.end_time, 0.02):
        point = task.sample(t)
        q_next = MODEL.ik(point.position, point.rotation, q)
        p, R = MODEL.fk(q_next)
        np.testing.assert_allclose(p, point.position, atol=1e-9)
        np.testing.assert_allclose(R, point.rotation, atol=1e-9)
        assert np.abs(q_next - q).max() < 0.1, f"IK branch jump at t = {t:.2f} s"
        q = q_next


@pytest.mark.parametrize("overrides, message", [
    (dict(task="square"), "unknown task"),
    (dict(force_profile="square"), "unknown force_profile"),
    (dict(profile="bang"), "unknown profile"),
    (dict(speed=0.0), "speed"),
    (dict(duration=1.0), "ends before the path"),
    (dict(task="discontinuous_circle", profile="smooth", switch_time=0.5), "switch_time"),
    (dict(task="circle", switch_time=0.0), "switch_time"),
])
def test_rejects_bad_parameters(overrides, message):
    with pytest.raises(ValueError, match=message):
        build_task(TaskParameters(**overrides), np.zeros(3), np.eye(3))


def test_default_duration_holds_after_the_path():
    task = make_task("line", hold_time=0.5)
    assert task.end_time == pytest.approx(task.path_end_time + 0.5)
    assert make_task("line", duration=7).end_time == 7.0


def test_stream_horizons_are_core_samples_on_the_sim_time_grid():
    task = make_task("line")
    stream = ReferenceStream(task)
    first = stream.tick(0)
    assert [t for t, _ in first.points] == [k * 10 * MS for k in range(21)]
    assert [t for t, _ in first.forces] == [k * 10 * MS for k in range(21)]
    for t_ns, point in first.points:
        expected = task.sample(t_ns * 1e-9)
        np.testing.assert_array_equal(point.position, expected.position)
        np.testing.assert_array_equal(point.linear_acceleration, expected.linear_acceleration)
    assert stream.tick(49 * MS) is None
    second = stream.tick(53 * MS + 7)
    assert [t for t, _ in second.points] == [50 * MS + k * 10 * MS for k in range(21)]
    assert [t for t, _ in second.forces] == [210 * MS + k * 10 * MS for k in range(5)]
    np.testing.assert_array_equal(second.forces[0][1], task.force(0.21))
    assert stream.tick(99 * MS) is None
    assert not second.done


def test_the_horizon_that_reaches_the_end_holds_it_and_done_comes_at_the_end():
    task = smooth_task("line", approach_time=0.1, line_length=0.01, duration=0.255)
    stream = ReferenceStream(task)
    stream.tick(0)
    last_horizon = stream.tick(100 * MS)
    assert last_horizon.points[-1][0] == 255 * MS  # clipped at the end
    assert last_horizon.holds_end and not last_horizon.done
    path, hold = last_horizon.horizons()
    assert path == last_horizon.points and [t for t, _ in hold] == [255 * MS]
    assert stream.tick(200 * MS) is None   # nothing new until the end
    final = stream.tick(260 * MS)
    assert final.done and final.points == [] and final.forces == [] and final.horizons() == []
    assert stream.tick(400 * MS) is None
    replay = stream.replay()
    assert replay.done and replay.holds_end and replay.forces[-1][0] == 255 * MS


def test_a_stream_started_after_the_end_sends_the_hold_and_done_at_once():
    stream = ReferenceStream(smooth_task("line", approach_time=0.1, line_length=0.01,
                                         duration=0.255))
    late = stream.tick(300 * MS)
    assert late.done and [[t for t, _ in h] for h in late.horizons()] == [[255 * MS]]
    assert [t for t, _ in late.forces] == [255 * MS]


def test_a_consumer_is_covered_past_the_end_before_the_tick_at_the_end():
    """The lockstep deadlock this prevents: /clock every 10 ms, the end between two clocks, the
    controller waiting for a reference past the end, the sim for the controller's answer."""
    task = smooth_task("line", approach_time=0.1, line_length=0.01, duration=0.2567)
    stream, buffer = ReferenceStream(task), ReferenceBuffer()
    for now in range(0, 260 * MS, 10 * MS):   # the clocks up to 0.25 s
        feed(buffer, stream.tick(now))
    assert buffer.covers(0.258) and buffer.covers(5.0)
    np.testing.assert_array_equal(buffer.sample(5.0).position, task.sample(task.end_time).position)


def test_stream_replay_resends_the_whole_last_horizon():
    stream = ReferenceStream(make_task("circle"))
    stream.tick(0)
    latest = stream.tick(50 * MS)
    replay = stream.replay()
    assert [t for t, _ in replay.points] == [t for t, _ in latest.points]
    assert [t for t, _ in replay.forces] == [t for t, _ in latest.points]


@pytest.mark.parametrize("task, normal", [("line", (1.0, 0.0, 0.0)), ("circle", (1.0, 0.0, 0.0)),
                                          ("discontinuous_circle", (1.0, 1.0, 0.0))])
def test_surface_offset_moves_the_path_behind_the_surface(task, normal):
    from puma_force_control.trajectory import TaskParameters, task_from_parameters

    on_surface = task_from_parameters(TaskParameters(task=task))
    behind = task_from_parameters(TaskParameters(task=task, surface_offset=0.005))
    for t in np.linspace(0.0, on_surface.path_end_time, 25):
        shift = behind.sample(t).position - on_surface.sample(t).position
        assert np.allclose(shift, 0.005 * np.array(normal), atol=1e-12)
    with pytest.raises(ValueError, match="surface_offset"):
        task_from_parameters(TaskParameters(task=task, surface_offset=-0.001))
