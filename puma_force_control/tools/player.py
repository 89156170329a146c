"""`puma_ros bag play`: republish a rosbag2 directory at its recorded timing (rclpy, rosbags).

Every message goes out as recorded (its serialized bytes, published raw) at the wall time
``start + (log time - first log time) / rate``, in log-time order; with ``clock_hz`` a /clock
(rosgraph_msgs/Clock) carries the bag time, ``first log time + (wall - start) * rate``, at that
many ticks per wall second (one at the start and one at the end too), as ``ros2 bag play --clock``
does; the bag's own /clock is then not played. Each topic's publisher offers the QoS recorded in
the bag (``playback_qos``); a topic whose message type rclpy cannot import here (tf2_msgs) is
skipped with a message. At the end the player waits (bounded) until every reliable subscriber
acknowledged what it got, so a recorder misses nothing.

The timing is plain functions (``schedule``), the rest a thin rclpy shell.
"""
import time
from pathlib import Path

from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock

from puma_force_control.tools.introspection import (
    SETTLE_TIME,
    Settling,
    import_message_type,
    matching_qos,
)

CLOCK_TOPIC = "/clock"
DEFAULT_CLOCK_HZ = 40.0  # ros2 bag play --clock's default
PLAYBACK_DEPTH = 100     # publisher depth of the volatile topics (ros_common.CONTROL_QOS's)
ACK_TIMEOUT = 5.0        # s: the end's wait for acknowledgements
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE)  # also reaches reliable readers


def schedule(messages, rate=1.0, clock_hz=None):
    """The playback of ``messages`` ((log time ns, item) in log-time order) as events
    (wall offset s, "message", item) and, with ``clock_hz``, (wall offset s, "clock", bag time
    ns), in the order to emit them: ticks every 1 / clock_hz wall seconds from the first message
    on (a tick due with a message goes first) and one at the last message's time."""
    if not rate > 0.0:
        raise ValueError(f"rate must be positive, got {rate}")
    if clock_hz is not None and not clock_hz > 0.0:
        raise ValueError(f"the clock rate must be positive, got {clock_hz}")
    period = 1.0 / clock_hz if clock_hz else None
    start = last = None
    ticks = 0
    for log_time, item in messages:
        if start is None:
            start = log_time
        offset = (log_time - start) * 1e-9 / rate
        while period is not None and ticks * period <= offset:
            yield ticks * period, "clock", start + round(ticks * period * rate * 1e9)
            ticks += 1
        yield offset, "message", item
        last = (offset, log_time)
    if period is not None and last is not None and (ticks - 1) * period < last[0]:
        yield last[0], "clock", last[1]


def playback_qos(offered) -> QoSProfile:
    """The publisher QoS for a topic recorded with the offered profiles ``offered`` (rosbags Qos):
    the subscription rule of introspection.matching_qos turned round (reliable and transient
    local only if every recorded publisher was: a late reader of a latched topic still gets it,
    and no reader is refused that the original publishers served). The depth: DDS discovery does
    not carry it (the graph reports 0 or 1), so a latched topic keeps the recorded one (its last
    message for late readers) and the others get PLAYBACK_DEPTH (a reader stalled for a moment
    misses nothing). Reliable, volatile for a topic recorded without its QoS."""
    if not offered:
        return QoSProfile(depth=PLAYBACK_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    profiles = [QoSProfile(depth=max(q.depth, 1),
                           reliability=ReliabilityPolicy[q.reliability.name],
                           durability=DurabilityPolicy[q.durability.name]) for q in offered]
    qos = matching_qos(profiles, depth=max(p.depth for p in profiles))
    if qos.durability != DurabilityPolicy.TRANSIENT_LOCAL:
        qos.depth = max(qos.depth, PLAYBACK_DEPTH)
    return qos


class BagPlayer:
    """Publishers for a bag's topics on ``node``; ``play()`` sends them at the bag's timing."""

    def __init__(self, node, path, topics=(), rate=1.0, clock_hz=None, log=print):
        if not rate > 0.0 or (clock_hz is not None and not clock_hz > 0.0):
            raise ValueError(f"--rate and --clock must be positive, got {rate} and {clock_hz}")
        self.node, self.path, self.rate, self.clock_hz = node, Path(path), rate, clock_hz
        self.log = log
        self.counts = {}
        self._publishers = {}  # topic -> publisher
        self._clock = None
        with Reader(self.path) as reader:
            available = sorted({c.topic for c in reader.connections})
            unknown = sorted(set(topics) - set(available))
            if unknown:
                raise ValueError(f"not in the bag: {', '.join(unknown)} (it has "
                                 f"{', '.join(available)})")
            counts = {t: sum(c.msgcount for c in reader.connections if c.topic == t)
                      for t in available}
            for topic in sorted(set(topics) or available):
                if not counts[topic]:
                    continue  # nothing to play (a topic recorded without a message)
                if topic == CLOCK_TOPIC and clock_hz:
                    log(f"Not playing the bag's {CLOCK_TOPIC}: --clock publishes the bag time")
                    continue
                self._add_publisher(topic, [c for c in reader.connections if c.topic == topic])
        if clock_hz:
            self._clock_msg = Clock()
            self._clock = node.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS)

    def _add_publisher(self, topic, connections):
        msgtype = connections[0].msgtype
        try:
            msg_class = import_message_type(msgtype)
        except ValueError as err:
            self.log(f"Skipping {topic}: {err}")
            return
        offered = [q for c in connections for q in c.ext.offered_qos_profiles]
        self._publishers[topic] = self.node.create_publisher(msg_class, topic,
                                                             playback_qos(offered))
        self.counts[topic] = 0

    @property
    def topics(self) -> list:
        return sorted(self._publishers)

    def wait_for_subscribers(self, timeout, settle=SETTLE_TIME, sleep=time.sleep) -> bool:
        """Wait until the played topics' subscribers have settled (introspection.Settling: at
        least one, the counts unchanged for ``settle`` s; a recorder subscribes to what it wants
        in a graph scan or a few), at most ``timeout`` s. False if none came."""
        settling = Settling(timeout, settle)
        while True:
            counts = [p.get_subscription_count() for p in self._publishers.values()]
            if settling.update(time.monotonic(), counts, any(counts)):
                return any(counts)
            sleep(0.05)

    def play(self, stop=None) -> dict:
        """Publish the bag (until ``stop``, a threading.Event, is set); messages per topic."""
        with Reader(self.path) as reader:
            connections = [c for c in reader.connections if c.topic in self._publishers]
            messages = ((t, (c.topic, data)) for c, t, data in reader.messages(connections))
            start = time.monotonic()
            for offset, kind, item in schedule(messages, self.rate, self.clock_hz):
                if stop is not None and stop.is_set():
                    break
                delay = start + offset - time.monotonic()
                if delay > 0.0 and (stop.wait(delay) if stop is not None else time.sleep(delay)):
                    break
                if kind == "clock":
                    self._clock_msg.clock.sec, self._clock_msg.clock.nanosec = divmod(
                        item, 1_000_000_000)
                    self._clock.publish(self._clock_msg)
                else:
                    topic, data = item
                    self._publishers[topic].publish(bytes(data))
                    self.counts[topic] += 1
        for publisher in self._publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
        return self.counts
