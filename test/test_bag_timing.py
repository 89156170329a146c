"""The plain functions behind `puma_ros bag play/info` and the list commands (milliseconds)."""
import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rosbags.interfaces import QosDurability, QosReliability

from puma_force_control.tools.introspection import Settling
from puma_force_control.tools.player import PLAYBACK_DEPTH, playback_qos, schedule
from puma_force_control.tools.recorder import set_ros_distro, topic_rate
from puma_force_control.tools.robot_topics import OFFERED_QOS

S = 1_000_000_000  # ns


def test_messages_keep_their_recorded_spacing_scaled_by_the_rate():
    messages = [(5 * S, "a"), (5 * S + S // 2, "b"), (7 * S, "c")]
    assert list(schedule(messages)) == [(0.0, "message", "a"), (0.5, "message", "b"),
                                        (2.0, "message", "c")]
    assert [o for o, _, _ in schedule(messages, rate=2.0)] == [0.0, 0.25, 1.0]
    assert [o for o, _, _ in schedule(messages, rate=0.5)] == [0.0, 1.0, 4.0]
    assert list(schedule([])) == []
    with pytest.raises(ValueError, match="positive"):
        list(schedule(messages, rate=0.0))
    with pytest.raises(ValueError, match="positive"):
        list(schedule(messages, clock_hz=-1.0))


def test_clock_ticks_carry_the_bag_time_between_the_messages():
    messages = [(10 * S, "a"), (11 * S, "b"), (12 * S + S // 10, "c")]
    events = list(schedule(messages, rate=2.0, clock_hz=4.0))
    ticks = [(o, t) for o, kind, t in events if kind == "clock"]
    # every 0.25 s of wall time = 0.5 s of bag time, from the first message; one at the end
    assert ticks == [(k * 0.25, 10 * S + k * S // 2) for k in range(5)] + [(1.05, 12 * S + S // 10)]
    offsets = [o for o, _, _ in events]
    assert offsets == sorted(offsets)
    assert events[0][1] == "clock" and events[1] == (0.0, "message", "a")  # the tick goes first
    assert [item for _, kind, item in events if kind == "message"] == ["a", "b", "c"]


def test_a_tick_on_the_last_message_is_not_repeated():
    events = list(schedule([(0, "a"), (S, "b")], clock_hz=2.0))
    assert [(o, kind) for o, kind, _ in events] == [
        (0.0, "clock"), (0.0, "message"), (0.5, "clock"), (1.0, "clock"), (1.0, "message")]


def test_the_schedule_reads_its_messages_lazily():
    def endless():
        t = 0
        while True:
            yield t, t
            t += S // 1000
    events = schedule(endless(), clock_hz=100.0)
    assert len([next(events) for _ in range(2000)]) == 2000


def test_playback_qos_offers_what_the_recorded_publishers_offered():
    latched = playback_qos([OFFERED_QOS["/robot_description"]])
    assert (latched.reliability, latched.durability, latched.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL, 1)
    stream = playback_qos([OFFERED_QOS["/tf"]])
    assert (stream.reliability, stream.durability, stream.depth) == (
        ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, max(100, PLAYBACK_DEPTH))
    best_effort = OFFERED_QOS["/tf"]._replace(reliability=QosReliability.BEST_EFFORT,
                                              durability=QosDurability.TRANSIENT_LOCAL)
    mixed = playback_qos([OFFERED_QOS["/robot_description"], best_effort])
    assert (mixed.reliability, mixed.durability) == (ReliabilityPolicy.BEST_EFFORT,
                                                     DurabilityPolicy.TRANSIENT_LOCAL)
    unknown = playback_qos([])
    assert (unknown.reliability, unknown.durability) == (ReliabilityPolicy.RELIABLE,
                                                         DurabilityPolicy.VOLATILE)


def test_discovery_settles_once_the_graph_stops_changing():
    settling = Settling(bound=5.0, settle=1.0)
    assert not settling.update(0.0, (), False)
    assert not settling.update(0.9, (), False)       # nothing yet: no settling on an empty graph
    assert not settling.update(1.5, ("/a",), True)
    assert not settling.update(2.2, ("/a", "/b"), True)  # a late node restarts the wait
    assert not settling.update(3.1, ("/a", "/b"), True)
    assert settling.update(3.2, ("/a", "/b"), True)
    empty = Settling(bound=2.0, settle=1.0)
    assert not empty.update(10.0, (), False) and not empty.update(11.5, (), False)
    assert empty.update(12.0, (), False)             # the bound ends an empty wait


def test_topic_rate_over_the_log_time_span():
    assert topic_rate(1001, 0, S) == pytest.approx(1000.0)
    assert topic_rate(3, 5 * S, 6 * S) == pytest.approx(2.0)
    assert topic_rate(1, S, S) is None and topic_rate(2, S, S) is None


def test_the_ros_distro_line_alone_is_rewritten(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_DISTRO", raising=False)
    text = ("rosbag2_bagfile_information:\n  custom_data: null\n  duration:\n"
            "    nanoseconds: 5\n  ros_distro: rosbags\n  version: 9\n")
    (tmp_path / "metadata.yaml").write_text(text)
    set_ros_distro(tmp_path)
    assert (tmp_path / "metadata.yaml").read_text() == text.replace("rosbags", "kilted")
    monkeypatch.setenv("ROS_DISTRO", "rolling")
    set_ros_distro(tmp_path)
    assert "  ros_distro: rolling\n" in (tmp_path / "metadata.yaml").read_text()
