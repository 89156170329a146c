"""ReferenceBuffer: merging horizons and force samples, coverage, interpolation (no ROS)."""
import math

import numpy as np
import pytest

from puma_force_control.reference_buffer import NS, ReferenceBuffer, Waypoint, to_ns
from puma_force_control.rotations import matrix_exp, rot_y
from puma_force_control.trajectory import ReferenceStream, TaskParameters, task_from_parameters

R0 = rot_y(math.pi / 2)


def quintic(t):
    """A degree-5 position, exactly representable by the buffer's interpolation."""
    c = np.array([[0.5, -0.1, 0.2], [0.3, 0.2, -0.1], [-0.4, 0.1, 0.3], [0.2, -0.3, 0.1],
                  [0.5, 0.2, -0.2], [-0.3, 0.1, 0.4]])
    powers = np.array([t ** k for k in range(6)])
    rates = np.array([k * t ** (k - 1) if k else 0.0 for k in range(6)])
    accels = np.array([k * (k - 1) * t ** (k - 2) if k > 1 else 0.0 for k in range(6)])
    return powers @ c, rates @ c, accels @ c


AXIS = np.array([1.0, 2.0, 2.0]) / 3.0


def spin(t):
    """Rotation about a fixed axis with angle phi(t) = 0.3 t + 0.2 t^3 (quintic-exact)."""
    return 0.3 * t + 0.2 * t ** 3, 0.3 + 0.6 * t ** 2, 1.2 * t


def waypoint(t):
    p, v, a = quintic(t)
    phi, w, alpha = spin(t)
    return Waypoint(to_ns(t), p, matrix_exp(phi * AXIS) @ R0, v, w * AXIS, a, alpha * AXIS)


def horizon(t0, t1, spacing=0.01):
    first, last = int(round(t0 / spacing)), int(round(t1 / spacing))
    return [waypoint(k * spacing) for k in range(first, last + 1)]


def filled(t0=0.0, t1=0.2):
    buffer = ReferenceBuffer()
    buffer.add_trajectory(horizon(t0, t1))
    buffer.add_force(to_ns(t0), [15.0, 0.0, 0.0])
    buffer.add_force(to_ns(t1), [15.0, 0.0, 0.0])
    return buffer


def test_interpolation_is_exact_for_a_quintic_and_a_fixed_axis_rotation():
    buffer = filled()
    for t in np.linspace(0.0, 0.2, 37):
        ref = buffer.sample(t)
        p, v, a = quintic(t)
        phi, w, alpha = spin(t)
        np.testing.assert_allclose(ref.position, p, atol=1e-12)
        np.testing.assert_allclose(ref.velocity, v, atol=1e-8)
        np.testing.assert_allclose(ref.acceleration, a, atol=1e-6)
        np.testing.assert_allclose(ref.rotation, matrix_exp(phi * AXIS) @ R0, atol=1e-12)
        np.testing.assert_allclose(ref.angular_velocity, w * AXIS, atol=1e-8)
        np.testing.assert_allclose(ref.angular_acceleration, alpha * AXIS, atol=1e-6)


def test_coverage_needs_both_trajectory_and_force():
    buffer = ReferenceBuffer()
    assert not buffer.covers(0.0)
    buffer.add_trajectory(horizon(0.0, 0.2))
    assert buffer.covers_trajectory(0.2) and not buffer.covers_trajectory(0.2 + 1e-9)
    assert not buffer.covers(0.1)  # no desired force yet
    buffer.add_force(to_ns(0.1), [15.0, 0.0, 0.0])
    assert buffer.covers(0.1) and not buffer.covers(0.1 + 1e-9)
    assert not buffer.covers(-0.001)
    with pytest.raises(ValueError):
        buffer.sample(0.15)


def test_newer_horizon_replaces_the_overlap():
    buffer = filled(0.0, 0.2)
    moved = [Waypoint(w.t_ns, w.position + 1.0, w.rotation) for w in horizon(0.1, 0.3)]
    buffer.add_trajectory(moved)
    buffer.add_force(to_ns(0.3), [15.0, 0.0, 0.0])
    assert buffer.covers(0.3)
    np.testing.assert_allclose(buffer.sample(0.05).position, quintic(0.05)[0], atol=1e-12)
    np.testing.assert_allclose(buffer.sample(0.2).position, quintic(0.2)[0] + 1.0, atol=1e-12)


def test_single_point_holds_from_its_stamp_on():
    buffer = filled(0.0, 0.1)
    hold = waypoint(0.1)
    buffer.add_trajectory([Waypoint(hold.t_ns, hold.position, hold.rotation)])
    assert buffer.covers(0.1) and buffer.covers(100.0)  # the force holds with it
    ref = buffer.sample(50.0)
    np.testing.assert_allclose(ref.position, hold.position)
    np.testing.assert_allclose(ref.velocity, 0.0)
    np.testing.assert_allclose(ref.force, [15.0, 0.0, 0.0])
    np.testing.assert_allclose(buffer.sample(0.05).position, quintic(0.05)[0], atol=1e-12)


def test_force_is_a_zero_order_hold_and_the_last_sample_holds():
    buffer = ReferenceBuffer()
    buffer.add_trajectory([waypoint(0.0)])
    buffer.add_force(to_ns(1.0), [10.0, 0.0, 0.0])
    buffer.add_force(to_ns(2.0), [0.0, 20.0, 0.0])
    np.testing.assert_allclose(buffer.sample(1.25).force, [10.0, 0.0, 0.0])
    np.testing.assert_allclose(buffer.sample(2.0 - 1e-9).force, [10.0, 0.0, 0.0])
    np.testing.assert_allclose(buffer.sample(2.0).force, [0.0, 20.0, 0.0])
    np.testing.assert_allclose(buffer.sample(5.0).force, [0.0, 20.0, 0.0])
    np.testing.assert_allclose(buffer.sample(0.5).force, [10.0, 0.0, 0.0])


def test_axis_switch_is_sharp():
    """u1 -> u2 at 3 s (the line task): one axis force-controlled on each side, never both."""
    buffer = ReferenceBuffer()
    buffer.add_trajectory(horizon(2.95, 3.05))
    for k in range(295, 306):
        t = k * 0.01
        buffer.add_force(to_ns(t), [15.0, 0.0, 0.0] if t < 3.0 - 1e-9 else [0.0, 15.0, 0.0])
    assert np.array_equal(buffer.sample(3.0 - 1e-9).force_axes(), [1.0, 0.0, 0.0])
    assert np.array_equal(buffer.sample(3.0).force_axes(), [0.0, 1.0, 0.0])
    for t in np.arange(2.95, 3.05, 0.001):
        assert buffer.sample(t).force_axes().sum() == 1.0


def test_zero_stamp_force_applies_from_now_on():
    buffer = ReferenceBuffer()
    buffer.add_trajectory(horizon(0.0, 0.2))
    buffer.add_force(0, [0.0, 0.0, -5.0])
    assert buffer.covers(0.2)
    np.testing.assert_allclose(buffer.sample(0.1).force, [0.0, 0.0, -5.0])


def test_a_stamped_sample_ends_from_now_on():
    """The trajectory node stamps its first sample 0: later ones must be waited for again."""
    buffer = ReferenceBuffer()
    buffer.add_trajectory(horizon(0.0, 0.2))
    buffer.add_force(0, [15.0, 0.0, 0.0])
    buffer.add_force(to_ns(0.01), [16.0, 0.0, 0.0])
    assert buffer.covers(0.01) and not buffer.covers(0.011)
    np.testing.assert_allclose(buffer.sample(0.005).force, [15.0, 0.0, 0.0])
    np.testing.assert_allclose(buffer.sample(0.01).force, [16.0, 0.0, 0.0])
    buffer.add_force(to_ns(0.02), [17.0, 0.0, 0.0])
    assert buffer.covers(0.02) and not buffer.covers(0.021)
    np.testing.assert_allclose(buffer.sample(0.015).force, [16.0, 0.0, 0.0])
    buffer.add_force(0, [1.0, 0.0, 0.0])  # a manual "from now on" again
    assert buffer.covers(0.2)
    np.testing.assert_allclose(buffer.sample(0.15).force, [1.0, 0.0, 0.0])


def test_refused_horizon_leaves_the_buffer_unchanged():
    buffer = filled(0.0, 0.2)
    before = [buffer.sample(t).position for t in (0.05, 0.15, 0.2)]
    bad = horizon(0.1, 0.3)
    bad[5], bad[6] = bad[6], bad[5]  # times not increasing
    with pytest.raises(ValueError):
        buffer.add_trajectory(bad)
    assert buffer.covers(0.2) and not buffer.covers_trajectory(0.21)
    after = [buffer.sample(t).position for t in (0.05, 0.15, 0.2)]
    np.testing.assert_allclose(after, before, atol=0)
    with pytest.raises(ValueError):
        buffer.add_trajectory([waypoint(0.1), waypoint(0.1)])  # equal times
    assert buffer.covers(0.2)


def test_selection_is_passed_through_and_forces_select_axes():
    buffer = filled()
    assert np.array_equal(buffer.sample(0.1).force_axes(), [1.0, 0.0, 0.0])
    override = np.array([0.0, 1.0, 1.0])
    assert np.array_equal(buffer.sample(0.1, override).force_axes(), override)


def test_prune_keeps_what_is_still_needed():
    buffer = filled(0.0, 0.2)
    buffer.prune(0.105)
    assert buffer.covers(0.105) and not buffer.covers(0.09)
    np.testing.assert_allclose(buffer.sample(0.15).position, quintic(0.15)[0], atol=1e-12)


def test_times_on_the_nanosecond_grid_compare_exactly():
    buffer = ReferenceBuffer()
    buffer.add_trajectory([waypoint(0.0), Waypoint(to_ns(0.3), np.zeros(3), R0)])
    buffer.add_force(to_ns(0.3), [1.0, 0.0, 0.0])
    t = 0.1 + 0.2  # 0.30000000000000004
    assert buffer.covers(t)
    assert to_ns(t) == 3 * NS // 10


def test_streamed_task_matches_the_task_itself():
    """Feeding the trajectory node's stream through the buffer reproduces the task's reference."""
    task = task_from_parameters(TaskParameters(task="circle"))
    stream = ReferenceStream(task)
    buffer = ReferenceBuffer()
    worst = 0.0
    for k in range(0, 2500):
        now = k * 1_000_000  # 1 ms steps
        batch = stream.tick(now)
        if batch is not None:
            for t_ns, force in batch.forces:
                buffer.add_force(t_ns, force)
            buffer.add_trajectory([Waypoint(
                t_ns, p.position, p.rotation, p.linear_velocity, p.angular_velocity,
                p.linear_acceleration, p.angular_acceleration) for t_ns, p in batch.points])
        t = now * 1e-9
        assert buffer.covers(t)
        ref, exact = buffer.sample(t), task.sample(t)
        worst = max(worst, np.abs(ref.position - exact.position).max())
        np.testing.assert_allclose(ref.rotation, exact.rotation, atol=1e-9)
        np.testing.assert_allclose(ref.force, task.force(t), atol=1e-12)
        buffer.prune(t)
    assert worst < 1e-7
