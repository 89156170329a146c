"""InputMatcher: which inputs answer a joint state, and when (ROS-free, an injected clock)."""
import numpy as np

from puma_force_control.input_matching import ANSWER, HOLD, LATE, REPEAT, InputMatcher
from puma_force_control.reference_buffer import ReferenceBuffer, Waypoint

MS = 1_000_000  # ns
Q, QD = np.zeros(6), np.zeros(6)


class Clock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


def matcher(wait=0.5, ft_max_age=0.0):
    clock = Clock()
    buffer = ReferenceBuffer()
    return InputMatcher(buffer, wait, ft_max_age, clock=clock), buffer, clock


def reference_until(buffer, matcher_, end_ms):
    points = [Waypoint(t * MS, (0.5, 0.0, 0.0), np.eye(3)) for t in range(0, end_ms + 1, 10)]
    buffer.add_trajectory(points)
    buffer.add_force(0, (15.0, 0.0, 0.0))
    matcher_.reference_arrived()


def test_a_state_with_its_inputs_is_answered_from_the_sample_of_its_stamp():
    m, buffer, _ = matcher()
    reference_until(buffer, m, 100)
    m.add_ft(2 * MS, (1.0, 2.0, 3.0))
    m.add_ft(3 * MS, (9.0, 9.0, 9.0))
    assert m.add_joint_state(2 * MS, Q, QD) is None
    decision = m.decide()
    assert decision.kind == ANSWER and decision.t_ns == 2 * MS and decision.ft == (1.0, 2.0, 3.0)
    assert m.decide() is None   # answered once


def test_a_missing_input_is_waited_for_then_the_state_is_held_and_the_input_stale():
    m, buffer, clock = matcher(wait=0.5)
    reference_until(buffer, m, 100)
    m.add_joint_state(2 * MS, Q, QD)
    assert m.decide() is None               # no F/T sample yet: wait
    clock.now = 0.4
    assert m.watchdog() is None
    clock.now = 0.6
    hold = m.watchdog()
    assert hold.kind == HOLD and "no F/T sample" in hold.message
    # stale: the next state lacking its sample is held at once, without waiting
    m.add_joint_state(4 * MS, Q, QD)
    assert m.decide().kind == HOLD
    m.add_ft(6 * MS, (1.0, 0.0, 0.0))       # it delivers again: no longer stale
    m.add_joint_state(6 * MS, Q, QD)
    assert m.decide().kind == ANSWER


def test_a_reference_horizon_that_ran_dry_is_named_when_held():
    m, buffer, clock = matcher(wait=0.1)
    reference_until(buffer, m, 10)
    m.add_ft(50 * MS, (0.0, 0.0, 0.0))
    m.add_joint_state(50 * MS, Q, QD)
    assert m.decide() is None
    clock.now = 0.2
    assert "reference horizon ran dry" in m.watchdog().message


def test_a_newer_state_while_one_waits_is_answered_at_once_with_what_is_there():
    """Real time, inputs lagging: the newest state, the newest F/T sample up to it, the
    reference held; the older state is dropped."""
    m, buffer, _ = matcher()
    reference_until(buffer, m, 100)
    m.add_ft(1 * MS, (5.0, 0.0, 0.0))
    m.add_joint_state(2 * MS, Q, QD)
    assert m.decide() is None
    m.add_joint_state(3 * MS, Q, QD)        # superseded
    late = m.decide()
    assert late.kind == LATE and late.t_ns == 3 * MS and late.ft == (5.0, 0.0, 0.0)
    assert "an F/T sample 2.0 ms old" in late.message
    # without any F/T sample yet, the newest state is held instead
    m2, buffer2, _ = matcher()
    reference_until(buffer2, m2, 100)
    m2.add_joint_state(2 * MS, Q, QD)
    m2.add_joint_state(3 * MS, Q, QD)
    assert m2.decide().kind == HOLD


def test_a_repeated_stamp_gets_the_same_answer_again():
    m, buffer, _ = matcher()
    reference_until(buffer, m, 100)
    m.add_ft(2 * MS, (1.0, 0.0, 0.0))
    m.add_joint_state(2 * MS, Q, QD)
    decision = m.decide()
    m.answered(decision.t_ns, [1.0, 2.0])
    again = m.add_joint_state(2 * MS, Q, QD)
    assert again.kind == REPEAT and again.command == [1.0, 2.0]
    assert m.decide() is None               # nothing pending: the law is not run twice


def test_ft_max_age_takes_the_newest_earlier_sample_within_the_age():
    m, buffer, _ = matcher(ft_max_age=0.005)
    reference_until(buffer, m, 100)
    m.add_ft(1 * MS, (1.0, 0.0, 0.0))
    m.add_ft(3 * MS, (3.0, 0.0, 0.0))
    m.add_joint_state(6 * MS, Q, QD)
    assert m.decide().ft == (3.0, 0.0, 0.0)
    m.add_joint_state(20 * MS, Q, QD)       # 17 ms after the newest sample: too old
    assert m.decide() is None


def test_answered_samples_are_dropped_but_the_newest_and_silence_is_reported_once():
    m, buffer, clock = matcher()
    reference_until(buffer, m, 100)
    for k in range(1, 6):
        m.add_ft(k * MS, (float(k), 0.0, 0.0))
    m.add_joint_state(4 * MS, Q, QD)
    m.answered(m.decide().t_ns, [0.0])
    assert m.missing(3 * MS) == ["F/T sample"] and m.missing(4 * MS) == []
    clock.now = 3.0
    notice = m.watchdog()
    assert notice.kind == "" and "no joint state for 2.0 s" in notice.message
    assert m.watchdog() is None
