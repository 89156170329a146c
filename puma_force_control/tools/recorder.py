"""rosbag2 recording (metadata version 9, MCAP storage) and `bag info`, on rclpy and rosbags.

Hot path: one raw (still serialized) subscription per topic, QoS matching its publishers, taken
by the recorder's own thread from its own rcl wait set (ros_common.SubscriptionPoller: no executor,
whose per-message bookkeeping cost ~0.1 ms of CPU per message), which only appends (connection,
receive time, bytes) to a deque; a writer thread empties it every WRITE_PERIOD into the rosbags
Writer (batches keep thread switches rare at kHz rates). The same thread rescans the graph every
RESCAN_PERIOD; an executor in a third thread runs only with use_sim_time (for the /clock time
source).
Log time = receive time in ns: wall time, or the node's /clock time with use_sim_time (as
`ros2 bag record` does). `stop()` takes what the middleware still holds (until DRAIN_IDLE passes
without a message, at most DRAIN_LIMIT: a steady stream never pauses), writes the rest of the
deque and closes the bag (MCAP summary + metadata.yaml), so a stopped bag is complete, and a stop
takes well under a second whatever the traffic. The writer closes an MCAP chunk (and flushes the
file) every CHUNK_PERIOD, so a SIGKILL loses at most that much besides the summary and
metadata.yaml; `reindex()` (`puma_ros bag reindex`) rewrites those from the readable messages:
every complete record, also those of a chunk cut short (an uncompressed one, as the recorder
writes them).

A write error (a full disk, a file-size limit: SIGXFSZ is ignored so that the write raises EFBIG
instead of killing the process) stops the recording at once: the error is kept in ``failure``
(and ``failed`` is set), the take loop stops, and ``stop()`` closes what reached the disk into a
readable bag with reindex() (zstd-compressed chunks if the plain copy does not fit either), saying
how many messages were lost; `puma_ros bag record` then exits 3 with the reason.

The arm in 3D: when the recorder records /joint_states (named, or with all_topics) and its
``robot`` (constructor argument, or the node parameter ``robot``: a model of robots/, default
puma560_thesis, '' for none) is set, it also writes what robot_state_publisher would publish
(tools/robot_topics.py): /robot_description and /tf_static once at the start, latched, and one /tf
message per joint state, at the joint state's log time and header stamp, computed in the writer
thread (a batch of joint states at a time). Graph publishers of those three topics are then not
recorded (the bag would hold two sources).

metadata.yaml names the ROS distro (ROS_DISTRO, else kilted: the wheels' and the type store's)
where rosbags writes its own name; the copy of the metadata inside the MCAP file keeps it.

Readiness: with ``ready_for`` (node names) the recorder reads those nodes' latched ~/ready (their
publications) and announces its own (ros_common.announce_ready) once it records every one of
those topics that it wants: subscribed, and matched to each of the topic's publishers in the
graph (a message sent between the subscription and its match is lost; a publisher that replays
on a match, like the trajectory node's first horizon, counts on it). A lockstep puma_sim naming
it in lockstep_wait_for then holds state 0 until the bag can get everything from t = 0.

    with BagRecorder("run1_bag", ["/joint_states", "/contact/wrench"]) as recorder:
        ...                      # recording in background threads
    print(recorder.counts)       # messages written per topic
"""
import errno
import math
import os
import re
import shutil
import signal
import struct
import tempfile
import threading
import time
from collections import deque
from datetime import datetime
from pathlib import Path

import rclpy
from lz4.frame import decompress as lz4_decompress
from rclpy.context import Context
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import TypesysError
from std_msgs.msg import String

from puma_force_control.robots import DEFAULT_ROBOT
from puma_force_control.ros_common import (
    LATCHED_QOS,
    CallerPolled,
    SubscriptionPoller,
    announce_ready,
    polled_callback,
    ready_topics,
    set_thread_priority,
)
from puma_force_control.tools import robot_topics
from puma_force_control.tools.introspection import import_message_type, matching_qos, offered_qos

QUEUE_DEPTH = 1000  # per subscription (KEEP_LAST): 1 s of 1 kHz joint states in the reader
RESCAN_PERIOD = 0.5  # s, graph scan for topics that appear later
DRAIN_IDLE = 0.05  # s without a message that ends the drain at stop
DRAIN_LIMIT = 0.5  # s: the drain ends then even if the traffic never pauses
WRITE_PERIOD = 0.01  # s between the writer thread's batches
CHUNK_PERIOD = 0.5  # s between two MCAP chunks on disk (what a SIGKILL can lose)
# rclpy adds QoS-event handlers to every subscription by default; each one costs on every wait
# of the executor, and the subscriptions match the offered QoS anyway.
NO_EVENT_HANDLERS = SubscriptionEventCallbacks(use_default_callbacks=False)
STORAGE_IDS = {".mcap": "mcap", ".db3": "sqlite3"}
ROS_DISTRO = "kilted"  # of the rclpy wheels and of the type store (Stores.ROS2_KILTED)


class BagRecorder:
    """Records topics into a new rosbag2 directory from its own node, context and threads."""

    def __init__(self, output, topics=(), *, all_topics=False, use_sim_time=False,
                 domain_id=None, node_name=None, ready_for=(), robot=DEFAULT_ROBOT,
                 ros_args=None, thread_priority=0, log=print):
        if not topics and not all_topics:
            raise ValueError("give topics to record or all_topics=True")
        self.output = Path(output)
        self.counts = {}  # topic -> messages written
        self._wanted = {t if t.startswith("/") else "/" + t for t in topics}
        self._all_topics = all_topics
        self._use_sim_time = use_sim_time
        self._domain_id = domain_id
        self._node_name = node_name or f"puma_recorder_{os.getpid()}"
        self._ready_for = [n if n.startswith("/") else "/" + n for n in ready_for]
        self._ready_pub = None
        self._announced = {}  # node of ready_for -> its publications (its ~/ready)
        self._log = log
        self._robot = robot or ""  # the node parameter's default
        self._ros_args = list(ros_args) if ros_args else None
        self._thread_priority = int(thread_priority)  # SCHED_FIFO of a real-time run's nodes
        self._robot_topics = None  # robot_topics.RobotTopics while they are written
        self._own = {}  # topic -> connection of the topics this recorder writes itself
        self._tf_failed = False
        self._typestore = get_typestore(Stores.ROS2_KILTED)
        self._pending = deque()  # (connection, log time ns, serialized message)
        self._lock = threading.Lock()  # the rosbags Writer is used from two threads
        self._handled = set()  # topics subscribed or skipped
        self._received = 0
        self._stopping = threading.Event()
        self._drained = threading.Event()  # the spin thread took its last message
        self._threads = []
        self.failure = None              # why writing stopped (a write error), or None
        self.failed = threading.Event()  # set with failure
        self._written = 0                # messages of the graph handed to the Writer

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def start(self):
        try:  # a file-size limit: the write raises EFBIG instead of the signal killing us
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        except ValueError:
            pass  # not the main thread: the caller's business
        self._context = Context()
        rclpy.init(args=self._ros_args, context=self._context, domain_id=self._domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        try:
            self._node = rclpy.create_node(
                self._node_name, context=self._context, enable_rosout=False,
                start_parameter_services=False,
                parameter_overrides=[Parameter("use_sim_time", value=self._use_sim_time)])
            robot = self._node.declare_parameter("robot", self._robot).value
            if robot and (self._all_topics or robot_topics.JOINT_STATES_TOPIC in self._wanted):
                self._robot_topics = robot_topics.RobotTopics(robot, self._typestore)
            self._writer = Writer(self.output, version=9, storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
        except BaseException:  # a bad robot name, an existing directory: nothing left running
            rclpy.shutdown(context=self._context)
            raise
        self._log(f"Recording to {self.output}")
        if self._thread_priority > 0:
            # a real-time run's loops (SCHED_FIFO) starve a normal-priority reader on a loaded
            # machine: this process (its middleware threads too; the take and writer threads
            # inherit it) runs at their priority
            set_thread_priority(self._thread_priority, _Logger(self._log), whole_process=True)
        self._now = self._sim_now if self._use_sim_time else time.time_ns
        if self._robot_topics is not None:
            self._write_robot_topics()
        self._group = CallerPolled()
        self._subscriptions = []  # (subscription, connection), in the poller's order
        self._poller = None
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._ready_readers = [(name, self._node.create_subscription(
            String, f"{name}/ready", polled_callback, LATCHED_QOS,
            callback_group=self._group)) for name in self._ready_for]
        self._ready_poller = SubscriptionPoller(self._node, [s for _, s in self._ready_readers])
        self._scan()
        self._threads = [threading.Thread(target=self._take_loop, daemon=True),
                         threading.Thread(target=self._write, daemon=True)]
        if self._use_sim_time:  # the time source's /clock subscription needs an executor
            self._threads.append(threading.Thread(target=self._spin_time_source, daemon=True))
        for thread in self._threads:
            thread.start()
        return self

    def _write_robot_topics(self):
        """The robot's connections; /robot_description and /tf_static written once, now."""
        topics = self._robot_topics
        for topic in robot_topics.TOPICS:
            self._own[topic] = self._writer.add_connection(
                topic, robot_topics.MESSAGE_TYPES[topic], typestore=self._typestore,
                offered_qos_profiles=[robot_topics.OFFERED_QOS[topic]])
            self.counts[topic] = 0
        now = self._now()
        for topic, data in ((robot_topics.DESCRIPTION_TOPIC, topics.description_message()),
                            (robot_topics.TF_STATIC_TOPIC, topics.static_message())):
            self._writer.write(self._own[topic], now, data)
            self.counts[topic] += 1
        self._log(f"Writing /robot_description, /tf_static and /tf of {topics.robot} "
                  f"(from /joint_states)")

    def stop(self) -> dict:
        """Stop, drain, close the bag; returns the messages written per topic."""
        if not self._threads:
            return self.counts
        self._stopping.set()
        for thread in self._threads:
            thread.join()
        if self.failure is None:
            try:
                self._writer.close()
                set_ros_distro(self.output)
            except OSError as exc:
                self._failed(exc)
                self._recover()
        else:
            self._recover()
        self._executor.shutdown()
        self._node.destroy_node()
        rclpy.shutdown(context=self._context)
        self._threads = []
        return self.counts

    def _failed(self, exc: OSError):
        """A write error: keep it, say it, stop taking messages."""
        if self.failure is None:
            name = errno.errorcode.get(exc.errno, "")
            self.failure = (f"writing {self.output} failed: {exc.strerror or exc}"
                            + (f" ({name})" if name else "") + "; recording stopped")
            self._log(self.failure)
            self.failed.set()
        self._stopping.set()

    def _recover(self):
        """After a write error: the file closed as it is, then rewritten from what reached the
        disk (reindex), the losses said."""
        storage = getattr(self._writer, "storage", None)
        bio = getattr(storage, "bio", None)
        if bio is not None:
            try:
                bio.close()   # flushes what it can; the file descriptor is closed either way
            except OSError:
                pass
        lost = self._received - self._written + len(self._pending)
        try:
            counts = reindex(self.output, log=self._log)
        except (OSError, ValueError) as exc:
            self._log(f"{self.output} could not be closed into a readable bag ({exc}); "
                      "`puma_ros bag reindex` it once there is room")
            return
        kept = sum(counts.get(topic, 0) for topic in self.counts if topic not in self._own)
        self.counts = {topic: counts.get(topic, 0) for topic in self.counts}
        self._log(f"{self.output} closed readable with {kept} of the {self._received} messages "
                  f"received ({self._received - kept} lost: {lost} never written, the rest in "
                  "the unfinished chunk)")

    def _sim_now(self) -> int:
        return self._node.get_clock().now().nanoseconds

    def _spin_time_source(self):
        while not self._stopping.is_set():
            self._executor.spin_once(timeout_sec=0.1)

    def _take_loop(self):
        try:
            next_scan = time.monotonic() + RESCAN_PERIOD  # steady: sim time may stand still
            while not self._stopping.is_set():
                self._take(0.1)
                if time.monotonic() >= next_scan:
                    next_scan += RESCAN_PERIOD
                    self._scan()
            # the drain: what the middleware already holds, until DRAIN_IDLE passes without one,
            # at most DRAIN_LIMIT (a steady stream never pauses)
            end = time.monotonic() + DRAIN_LIMIT
            while (left := end - time.monotonic()) > 0.0 and self._take(min(DRAIN_IDLE, left)):
                pass
        finally:  # the writer thread ends and the bag closes, whatever happened here
            self._drained.set()

    def _take(self, timeout) -> bool:
        """Wait up to ``timeout`` s for messages; queue every one waiting. True if any came."""
        if self._poller is None:
            time.sleep(timeout)
            return False
        if not self._poller.wait(timeout):
            return False
        take, append, now = self._poller.take, self._pending.append, self._now
        for sub, connection in self._subscriptions:
            while (data := take(sub)) is not None:
                append((connection, now(), data))
                self._received += 1
        return True

    def _write(self):
        try:
            next_chunk = time.monotonic() + CHUNK_PERIOD
            while not self._drained.wait(WRITE_PERIOD):
                self._write_pending()
                if time.monotonic() >= next_chunk:
                    next_chunk += CHUNK_PERIOD
                    with self._lock:
                        _flush_chunk(self._writer)
            self._write_pending()
        except OSError as exc:   # a full disk, a file-size limit: stop, stop() recovers
            self._failed(exc)

    def _write_pending(self):
        pending, write, counts = self._pending, self._writer.write, self.counts
        batch = [pending.popleft() for _ in range(len(pending))]  # the take thread appends
        tf = self._tf_messages(batch)
        tf_connection = self._own.get(robot_topics.TF_TOPIC)
        with self._lock:
            for k, (connection, stamp, data) in enumerate(batch):
                write(connection, stamp, data)
                counts[connection.topic] += 1
                self._written += 1
                if tf.get(k) is not None:
                    write(tf_connection, stamp, tf[k])
                    counts[robot_topics.TF_TOPIC] += 1

    def _tf_messages(self, batch) -> dict:
        """{index in batch: /tf payload} for the batch's joint states (none without a robot)."""
        if self._robot_topics is None:
            return {}
        index = [k for k, (c, _, _) in enumerate(batch)
                 if c.topic == robot_topics.JOINT_STATES_TOPIC]
        if not index:
            return {}
        try:  # a malformed state must not stop the recording
            payloads = self._robot_topics.tf_messages([bytes(batch[k][2]) for k in index])
        except Exception as exc:  # noqa: BLE001 - reported once, the bag goes on
            if not self._tf_failed:
                self._log(f"No /tf for some joint states: {exc.__class__.__name__}: {exc}")
                self._tf_failed = True
            return {}
        return dict(zip(index, payloads))

    def _scan(self):
        for topic, types in self._node.get_topic_names_and_types():
            if topic in self._handled or not self._wants(topic):
                continue
            if topic in self._own:
                self._handled.add(topic)
                self._log(f"Not recording {topic} from the graph: the recorder writes it "
                          f"for {self._robot_topics.robot}")
                continue
            offered = offered_qos(self._node, topic)
            if offered:  # the offered QoS decides how to subscribe
                self._handled.add(topic)
                self._subscribe(topic, types[0], offered)
        if self._ready_for and self._ready_pub is None and self._records_them():
            self._ready_pub = announce_ready(self._node)
            self._log(f"Recording every topic of {', '.join(self._ready_for)}")

    def _records_them(self) -> bool:
        """Whether every node of ready_for has announced its publications and each of them that
        this recorder wants is subscribed and matched to every publisher the graph shows for it
        (module docstring)."""
        for name, reader in self._ready_readers:
            while (msg := self._ready_poller.take(reader)) is not None:
                self._announced[name] = ready_topics(msg.data)["publications"]
        matched = {sub.topic_name: sub.get_publisher_count() for sub, _ in self._subscriptions}
        for name in self._ready_for:
            if name not in self._announced:
                return False
            for topic in self._announced[name]:
                if self._wants(topic) and (topic not in self._handled or matched.get(topic, 0) < len(
                        self._node.get_publishers_info_by_topic(topic))):
                    return False
        return True

    def _wants(self, topic) -> bool:
        return topic in self._wanted or (self._all_topics and not topic_or_service_is_hidden(topic))

    def _subscribe(self, topic, type_name, offered):
        try:
            msg_type = import_message_type(type_name)
            with self._lock:
                connection = self._writer.add_connection(
                    topic, type_name, typestore=self._typestore,
                    offered_qos_profiles=[bag_qos(p) for p in offered])
        except (ValueError, KeyError, TypesysError) as err:
            self._log(f"Skipping {topic}: {err}")
            return
        self.counts[topic] = 0
        sub = self._node.create_subscription(
            msg_type, topic, polled_callback, matching_qos(offered, QUEUE_DEPTH), raw=True,
            event_callbacks=NO_EVENT_HANDLERS, callback_group=self._group)
        # only this thread (start, then the take loop) touches the list and the poller
        self._subscriptions.append((sub, connection))
        self._poller = SubscriptionPoller(self._node, [s for s, _ in self._subscriptions])
        self._log(f"Subscribed to {topic} [{type_name}]")


class _Logger:
    """The logger interface set_thread_priority needs, onto the recorder's log function."""

    def __init__(self, log):
        self.info = self.warning = log


def _flush_chunk(writer):
    """Put the writer's pending MCAP chunk on disk (rosbags keeps up to 1 MiB of messages in
    memory otherwise), so that a killed recorder leaves them readable for reindex()."""
    storage = getattr(writer, "storage", None)
    chunk = getattr(storage, "chunk", None)
    if chunk is not None and hasattr(storage, "close_chunk") and chunk.bio.tell():
        storage.close_chunk()
        storage.bio.flush()


def reindex(path, log=print) -> dict:
    """Rewrite a bag whose recorder was killed or hit a write error (no MCAP summary, no
    metadata.yaml, perhaps a file cut short) from the messages that can be read: every complete
    record, also inside a chunk cut short (read_mcap_records). Returns the messages per topic.
    The bag is rewritten in place (the same layout as a stopped recording; with zstd-compressed
    chunks if the plain copy does not fit: a full disk, a file-size limit); ValueError if nothing
    can be read."""
    path = Path(path)
    source = path / f"{path.name}.mcap" if path.is_dir() else path
    if not source.is_file():
        raise FileNotFoundError(f"no MCAP storage file {source}")
    schemas, channels, messages, damage = read_mcap_records(source)
    if damage:
        log(f"{source.name}: read up to a damaged or missing end ({damage})")
    if not channels:
        raise ValueError(f"{source}: no channel could be read (killed before its first chunk?)")
    bag = source.parent
    scratch = Path(tempfile.mkdtemp(prefix=".reindex-", dir=bag.parent))
    try:
        try:
            counts = _rewrite(scratch / bag.name, schemas, channels, messages, compress=False)
        except OSError as exc:
            if exc.errno not in (errno.EFBIG, errno.ENOSPC, errno.EDQUOT):
                raise
            log(f"{bag.name}: the plain copy does not fit ({exc.strerror}): compressing its "
                "chunks (zstd)")
            shutil.rmtree(scratch / bag.name, ignore_errors=True)
            counts = _rewrite(scratch / bag.name, schemas, channels, messages, compress=True)
        # the same name: the same storage file name in metadata.yaml
        for old in bag.iterdir():
            if old.name == "metadata.yaml" or old.suffix == ".mcap":
                old.unlink()
        for new in (scratch / bag.name).iterdir():
            shutil.move(str(new), str(bag / new.name))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return counts


def _rewrite(target, schemas, channels, messages, compress) -> dict:
    """A new bag at ``target`` from parsed MCAP records; the messages per topic."""
    typestore = get_typestore(Stores.ROS2_KILTED)
    writer = Writer(target, version=9, storage_plugin=StoragePlugin.MCAP)
    if compress:
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    counts = {}
    try:
        connections = {cid: _reindexed_connection(writer, typestore, channel,
                                                  schemas.get(channel.schema_id))
                       for cid, channel in channels.items()}
        for message in messages:
            connection = connections.get(message.channel_id)
            if connection is not None:
                writer.write(connection, message.log_time, message.data)
                counts[connection.topic] = counts.get(connection.topic, 0) + 1
    finally:
        writer.close()
    set_ros_distro(target)
    return counts


class _Schema(tuple):
    id, name, encoding, data = (property(lambda r, i=i: r[i]) for i in range(4))


class _Channel(tuple):
    id, schema_id, topic, message_encoding, metadata = (property(lambda r, i=i: r[i])
                                                        for i in range(5))


class _Message(tuple):
    channel_id, log_time, data = (property(lambda r, i=i: r[i]) for i in range(3))


MCAP_MAGIC = b"\x89MCAP0\r\n"


def read_mcap_records(source):
    """(schemas {id}, channels {id}, messages [in file order], damage: '' or what ended the
    reading) of an MCAP file, keeping every complete record: the top level's, those of every
    complete chunk, and those of a chunk cut short where it is uncompressed (the writer's
    default). A record cut short, and what follows a damaged one, are left out."""
    data = Path(source).read_bytes()
    schemas, channels, messages = {}, {}, []
    if not data.startswith(MCAP_MAGIC):
        return schemas, channels, messages, "not an MCAP file"
    damage = _parse_records(data, len(MCAP_MAGIC), len(data), schemas, channels, messages,
                            top=True)
    return schemas, channels, messages, damage


def _parse_records(data, at, end, schemas, channels, messages, top) -> str:
    u16, u32, u64 = (struct.Struct(f"<{c}").unpack_from for c in "HIQ")

    def string(pos):
        n = u32(data, pos)[0]
        return data[pos + 4:pos + 4 + n].decode("utf-8"), pos + 4 + n

    while at < end:
        if at + 9 > end:
            return "a record cut short"
        opcode, length = data[at], u64(data, at + 1)[0]
        body, at_next = at + 9, at + 9 + length
        try:
            if at_next > end:
                if top and opcode == 0x06:   # a chunk cut short: its complete records
                    _chunk(data, body, end, schemas, channels, messages, truncated=True)
                return f"a record (opcode 0x{opcode:02x}) cut short"
            if opcode == 0x03:
                sid = u16(data, body)[0]
                name, pos = string(body + 2)
                encoding, pos = string(pos)
                n = u32(data, pos)[0]
                schemas[sid] = _Schema((sid, name, encoding, data[pos + 4:pos + 4 + n]))
            elif opcode == 0x04:
                cid, sid = u16(data, body)[0], u16(data, body + 2)[0]
                topic, pos = string(body + 4)
                encoding, pos = string(pos)
                size, pos = u32(data, pos)[0], pos + 4
                metadata, stop = {}, pos + size
                while pos < stop:
                    key, pos = string(pos)
                    metadata[key], pos = string(pos)
                channels[cid] = _Channel((cid, sid, topic, encoding, metadata))
            elif opcode == 0x05:
                messages.append(_Message((u16(data, body)[0], u64(data, body + 6)[0],
                                          data[body + 22:at_next])))
            elif opcode == 0x06 and top:
                _chunk(data, body, at_next, schemas, channels, messages, truncated=False)
            elif opcode == 0x02 and top:   # the footer... the data section ended with its end
                return ""
        except (struct.error, UnicodeDecodeError, ValueError, RuntimeError) as exc:
            return f"a damaged record (opcode 0x{opcode:02x}: {exc})"
        at = at_next
    return ""


def _chunk(data, body, end, schemas, channels, messages, truncated):
    u64 = struct.Struct("<Q").unpack_from
    n = struct.unpack_from("<I", data, body + 28)[0]
    compression = data[body + 32:body + 32 + n].decode("utf-8")
    start = body + 32 + n + 8
    size = u64(data, body + 32 + n)[0]
    if compression == "":
        _parse_records(data, start, min(start + size, end), schemas, channels, messages,
                       top=False)
        return
    if truncated:
        return   # compressed and cut short: nothing of it can be read
    raw = data[start:start + size]
    if compression == "zstd":
        try:
            from compression import zstd  # Python 3.14
        except ImportError:
            from backports import zstd  # rosbags' dependency before it
        inner = zstd.decompress(raw)
    elif compression == "lz4":
        inner = lz4_decompress(raw)
    else:
        raise ValueError(f"unknown chunk compression {compression!r}")
    _parse_records(inner, 0, len(inner), schemas, channels, messages, top=False)


def _reindexed_connection(writer, typestore, channel, schema):
    """The writer's connection for an MCAP channel: the type from the kilted type store (from the
    file's own definition if the store does not know it), the offered QoS from its metadata."""
    msgtype = schema.name if schema else ""
    if msgtype not in typestore.fielddefs and schema and schema.encoding == "ros2msg":
        typestore.register(get_types_from_msg(schema.data.decode(), msgtype))
    offered = channel.metadata.get("offered_qos_profiles")
    qos = parse_qos(offered) if offered else []
    return writer.add_connection(channel.topic, msgtype, typestore=typestore,
                                 serialization_format=channel.message_encoding,
                                 offered_qos_profiles=qos)


def set_ros_distro(bag, distro=None):
    """Name the ROS distro in a bag's metadata.yaml (rosbags writes 'rosbags' there and offers no
    way to set it): ROS_DISTRO, else kilted. The line is replaced in place, nothing else moves."""
    distro = distro or os.environ.get("ROS_DISTRO") or ROS_DISTRO
    path = Path(bag) / "metadata.yaml"
    text = path.read_text(encoding="utf-8")
    fixed = re.sub(r"^(\s*ros_distro:).*$", lambda m: f"{m.group(1)} {distro}", text,
                   count=1, flags=re.M)
    if fixed != text:
        path.write_text(fixed, encoding="utf-8")


def bag_qos(profile) -> Qos:
    """An rclpy QoSProfile as rosbags' Qos (what rosbag2 stores as offered_qos_profiles)."""
    return Qos(
        history=QosHistory[profile.history.name], depth=profile.depth,
        reliability=QosReliability[profile.reliability.name],
        durability=QosDurability[profile.durability.name],
        deadline=_qos_time(profile.deadline), lifespan=_qos_time(profile.lifespan),
        liveliness=QosLiveliness[profile.liveliness.name],
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


def _qos_time(duration) -> QosTime:
    return QosTime(*divmod(duration.nanoseconds, 1_000_000_000))


def default_bag_name() -> str:
    """rosbag2_YYYY_MM_DD-HH_MM_SS, the name `ros2 bag record` picks."""
    return datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


def bag_info(path) -> str:
    """A summary of a bag directory (or storage file) in the layout of `ros2 bag info`, with each
    topic's rate (``topic_rate``) after its count."""
    path = Path(path)
    files = [path]
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.name != "metadata.yaml")
    with Reader(path) as reader:
        topics = sorted(reader.topics.items())
        spans = {}  # topic -> [first, last] log time
        for connection, stamp, _ in reader.messages():
            span = spans.setdefault(connection.topic, [stamp, stamp])
            span[0], span[1] = min(span[0], stamp), max(span[1], stamp)
        lines = [
            ("Files", ", ".join(p.name for p in files)),
            ("Bag size", _size(sum(p.stat().st_size for p in files))),
            ("Storage id", STORAGE_IDS.get(files[0].suffix, "") if files else ""),
            ("ROS distro", _ros_distro(path)),
            ("Duration", f"{reader.duration * 1e-9:.9f}s"),
            ("Start", _time(reader.start_time if reader.message_count else 0)),
            ("End", _time(reader.end_time if reader.message_count else 0)),
            ("Messages", str(reader.message_count)),
        ]
    out = [f"{key + ':':<19}{value}" for key, value in lines if value is not None]
    width = max((len(t) for t, _ in topics), default=0)
    for i, (topic, info) in enumerate(topics):
        fmt = info.connections[0].ext.serialization_format
        rate = topic_rate(info.msgcount, *spans.get(topic, (0, 0)))
        out.append(f"{'Topic information:' if i == 0 else '':<19}Topic: {topic:<{width}} | "
                   f"Type: {info.msgtype} | Count: {info.msgcount} | "
                   f"Rate: {'-' if rate is None else f'{rate:.1f} Hz'} | "
                   f"Serialization Format: {fmt}")
    return "\n".join(out)


def topic_rate(count: int, first_ns: int, last_ns: int):
    """Messages per second of log time: (count - 1) over the first-to-last span; None for fewer
    than two messages or no span (one latched message)."""
    if count < 2 or last_ns <= first_ns:
        return None
    return (count - 1) / ((last_ns - first_ns) * 1e-9)


def _ros_distro(path: Path):
    metadata = path / "metadata.yaml" if path.is_dir() else path.parent / "metadata.yaml"
    if not metadata.is_file():
        return None
    match = re.search(r"^\s*ros_distro:\s*(\S+)", metadata.read_text(encoding="utf-8"), re.M)
    return match.group(1) if match else None


def _size(n: int) -> str:
    exponent = min(int(math.log(max(n, 1), 1024)), 3)
    return f"{n / 1024 ** exponent:.1f} {('B', 'KiB', 'MiB', 'GiB')[exponent]}"


def _time(ns: int) -> str:
    sec, nsec = divmod(ns, 1_000_000_000)
    return f"{datetime.fromtimestamp(sec):%b %d %Y %H:%M:%S}.{nsec:09d} ({sec}.{nsec:09d})"
