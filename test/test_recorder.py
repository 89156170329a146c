"""`puma_ros bag record/info` and BagRecorder against real processes.

The publisher (test/tool_nodes.py) streams the sim's four state topics at 1 kHz with header stamps
k * 1 ms and counts what it published; the bag must hold exactly that, in order, and read back
with rosbags and with the mcap ROS 2 reader.
"""
import os
import resource
import signal
import subprocess
import time

import yaml
from builtin_interfaces.msg import Time
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.duration import Duration
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from puma_force_control.robots import load_robot
from puma_force_control.ros_common import CONTROL_QOS
from puma_force_control.tools.recorder import BagRecorder

from ros_helpers import Probe, start_process, stop_process
from tool_nodes import PUMA_ROS, published_counts, run_cli, tool_command, tool_env, wait_for_line

JOINT_NAMES = list(load_robot().joint_names)  # the thesis PUMA's

TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/ft_sensor/wrench": "geometry_msgs/msg/WrenchStamped",
    "/contact/wrench": "geometry_msgs/msg/WrenchStamped",
    "/tip_pose": "geometry_msgs/msg/PoseStamped",
    "/trajectory/done": "std_msgs/msg/Bool",
}
STATE_TOPICS = [t for t in TYPES if t != "/trajectory/done"]
MS = 1_000_000  # ns


def read_rosbags(bag):
    """topic -> [(log time, message)] and topic -> type, through rosbags' Reader."""
    typestore = get_typestore(Stores.ROS2_KILTED)
    messages, types = {}, {}
    with Reader(bag) as reader:
        for connection in reader.connections:
            types[connection.topic] = connection.msgtype
            messages[connection.topic] = []
        for connection, stamp, data in reader.messages():
            msg = typestore.deserialize_cdr(data, connection.msgtype)
            messages[connection.topic].append((stamp, msg))
    return messages, types


def read_mcap(bag):
    """topic -> [(log time, message)] and topic -> schema name, through mcap's ROS 2 decoder."""
    messages, types = {}, {}
    with open(next(bag.glob("*.mcap")), "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            types[channel.topic] = schema.name
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
    return messages, types


def header_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def assert_contiguous_stream(messages, count):
    """Stamps 0, 1 ms, 2 ms, ... : nothing lost, duplicated or reordered."""
    assert [header_ns(m) for _, m in messages] == [k * MS for k in range(count)]


def record(env, bag, *topics):
    return start_process([*PUMA_ROS, "bag", "record", "-o", str(bag), *topics], env, "recorder")


def test_recording_holds_every_published_message(ros_env, tmp_path):
    env, bag = tool_env(ros_env), tmp_path / "bag"
    start_ns = time.time_ns()
    recorder = record(env, bag, "--all")  # topics appear later: picked up by the graph re-scan
    publisher = start_process(
        tool_command("publish", "--rate", "1000", "--duration", "3", "--wait-subscribers"),
        env, "publisher")
    try:
        counts = published_counts(publisher)
    finally:
        code, output = stop_process(recorder)  # SIGINT
        stop_process(publisher)
    end_ns = time.time_ns()
    assert code == 0, output
    assert counts == {**dict.fromkeys(STATE_TOPICS, 3000), "/trajectory/done": 1}
    assert "  /joint_states: 3000" in output

    messages, types = read_rosbags(bag)
    assert {t: types[t] for t in TYPES} == TYPES
    for topic, count in counts.items():
        assert len(messages[topic]) == count, topic
        log_times = [stamp for stamp, _ in messages[topic]]
        assert log_times == sorted(log_times)
        assert start_ns <= log_times[0] and log_times[-1] <= end_ns
    for topic in STATE_TOPICS:
        assert_contiguous_stream(messages[topic], counts[topic])
    assert list(messages["/joint_states"][0][1].name) == JOINT_NAMES
    assert messages["/trajectory/done"][0][1].data is True

    mcap_messages, schemas = read_mcap(bag)
    assert {t: schemas[t] for t in TYPES} == TYPES
    for topic in TYPES:
        assert [s for s, _ in mcap_messages[topic]] == [s for s, _ in messages[topic]], topic
    assert list(mcap_messages["/joint_states"][-1][1].name) == JOINT_NAMES

    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert (info["version"], info["storage_identifier"]) == (9, "mcap")
    offered = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]
               for t in info["topics_with_message_count"]}
    assert offered["/joint_states"]["reliability"] == "reliable"
    assert offered["/trajectory/done"]["durability"] == "transient_local"

    summary = run_cli(["bag", "info", str(bag)], env)
    assert summary.returncode == 0, summary.stderr
    assert "Storage id:        mcap" in summary.stdout
    joint_states = next(row for row in summary.stdout.splitlines() if "/joint_states " in row)
    assert "| Type: sensor_msgs/msg/JointState | Count: 3000 | Rate: " in joint_states


def test_sigterm_stopped_recording_is_complete_and_readable(ros_env, tmp_path):
    """Stopped mid-stream under a steady 1 kHz stream: on main the drain waited for a 50 ms pause
    that never came (10-18 s, or never); now it ends after DRAIN_LIMIT (0.5 s) at most."""
    env, bag = tool_env(ros_env), tmp_path / "bag"
    recorder = record(env, bag, *TYPES)
    publisher = start_process(
        tool_command("publish", "--rate", "1000", "--wait-subscribers"), env, "publisher")
    try:
        wait_for_line(publisher, "PUBLISHING")
        time.sleep(1.0)
        stop = time.monotonic()
        os.killpg(recorder.pid, signal.SIGTERM)  # mid-stream
        code = recorder.wait(15)
        stop_time = time.monotonic() - stop
    finally:
        _, output = stop_process(recorder)
        stop_process(publisher)
    assert code == 0, output
    assert stop_time < 3.0, f"the recorder took {stop_time:.1f} s to stop"

    messages, _ = read_rosbags(bag)
    mcap_messages, _ = read_mcap(bag)
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    in_metadata = {t["topic_metadata"]["name"]: t["message_count"]
                   for t in info["topics_with_message_count"]}
    for topic in STATE_TOPICS:
        count = len(messages[topic])
        assert count > 300, topic
        assert len(mcap_messages[topic]) == in_metadata[topic] == count
        assert_contiguous_stream(messages[topic], count)
        assert f"  {topic}: {count}" in output


def test_a_killed_recording_is_recovered_by_reindex(ros_env, tmp_path):
    """SIGKILL leaves no MCAP summary and no metadata.yaml: `bag reindex` rewrites both from
    the chunks on disk (the recorder puts one there every CHUNK_PERIOD)."""
    env, bag = tool_env(ros_env), tmp_path / "bag"
    recorder = record(env, bag, *TYPES)
    publisher = start_process(
        tool_command("publish", "--rate", "1000", "--wait-subscribers"), env, "publisher")
    try:
        wait_for_line(publisher, "PUBLISHING")
        time.sleep(2.0)
        os.killpg(recorder.pid, signal.SIGKILL)
        recorder.wait(5)
        os.killpg(publisher.pid, signal.SIGKILL)  # it would wait for the dead reader's acks
    finally:
        stop_process(recorder)
        stop_process(publisher)
    assert not (bag / "metadata.yaml").exists()
    fixed = run_cli(["bag", "reindex", str(bag)], env)
    assert fixed.returncode == 0, fixed.stderr
    assert "Rewrote" in fixed.stdout
    messages, types = read_rosbags(bag)
    mcap_messages, _ = read_mcap(bag)
    assert {t: types[t] for t in STATE_TOPICS} == {t: TYPES[t] for t in STATE_TOPICS}
    for topic in STATE_TOPICS:
        count = len(messages[topic])
        assert count > 500, topic   # about 1.5 s of the 2 s before the kill
        assert_contiguous_stream(messages[topic], count)
        assert len(mcap_messages[topic]) == count
        assert f"  {topic}: {count}" in fixed.stdout
    summary = run_cli(["bag", "info", str(bag)], env)
    assert summary.returncode == 0 and "Storage id:        mcap" in summary.stdout


def test_bag_recorder_api_logs_sim_time(ros_domain, tmp_path):
    probe = Probe(ros_domain)
    clock = probe.node.create_publisher(Clock, "/clock", CONTROL_QOS)
    chatter = probe.node.create_publisher(String, "/chatter", CONTROL_QOS)
    recorder = BagRecorder(tmp_path / "bag", ["/chatter"], use_sim_time=True,
                           domain_id=ros_domain, log=lambda _: None).start()
    try:
        assert probe.wait_for(lambda: chatter.get_subscription_count()
                              and clock.get_subscription_count())
        sim_time = Clock(clock=Time(sec=42, nanosec=500_000_000))
        for _ in range(5):  # let the recorder's clock take it
            clock.publish(sim_time)
            time.sleep(0.1)
        for i in range(5):
            chatter.publish(String(data=f"hello {i}"))
        assert chatter.wait_for_all_acked(Duration(seconds=5))
    finally:
        counts = recorder.stop()
        probe.close()
    assert counts == {"/chatter": 5}
    messages, types = read_rosbags(tmp_path / "bag")
    assert types == {"/chatter": "std_msgs/msg/String"}
    assert [(stamp, m.data) for stamp, m in messages["/chatter"]] == [
        (42_500_000_000, f"hello {i}") for i in range(5)]


def test_a_write_error_stops_the_recorder_which_closes_a_readable_bag(ros_env, tmp_path):
    """Issue 19 HIGH 3: under a file-size limit (ulimit -f; a full disk alike) the writer thread
    died with EFBIG, the recorder went on and nothing could be read. Now it stops at the error,
    closes what reached the disk into a readable bag, exits 3 naming the reason; the messages
    kept are the stream's first ones, none lost in between."""
    env, bag = tool_env(ros_env), tmp_path / "bag"
    limit = 200 * 1024

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    recorder = subprocess.Popen(
        [*PUMA_ROS, "bag", "record", "-o", str(bag), *TYPES], env=env, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, start_new_session=True, preexec_fn=small_files)
    publisher = start_process(
        tool_command("publish", "--rate", "1000", "--wait-subscribers"), env, "publisher")
    try:
        output, _ = recorder.communicate(timeout=120)   # it stops by itself
    finally:
        if recorder.poll() is None:
            os.killpg(recorder.pid, signal.SIGKILL)
        os.killpg(publisher.pid, signal.SIGKILL)   # it would wait for the dead reader's acks
        stop_process(publisher)
    assert recorder.returncode == 3, output
    assert "File too large (EFBIG); recording stopped" in output
    assert "closed readable with" in output and "Traceback" not in output
    messages, _ = read_rosbags(bag)
    kept = {topic: len(messages.get(topic, [])) for topic in STATE_TOPICS}
    assert kept["/joint_states"] > 50, kept
    for topic in STATE_TOPICS:
        assert_contiguous_stream(messages[topic], kept[topic])
    assert (bag / f"{bag.name}.mcap").stat().st_size <= limit
    summary = run_cli(["bag", "info", str(bag)], env)
    assert summary.returncode == 0 and f"Count: {kept['/joint_states']}" in summary.stdout


def test_reindex_keeps_every_complete_message_of_a_file_cut_short(ros_env, tmp_path):
    """A file cut anywhere (a full disk mid-chunk): reindex keeps every complete message before
    the cut, also inside the chunk cut short (before: 'no channel could be read')."""
    env = tool_env(ros_env)
    # a bag of one uncompressed chunk (as the recorder writes them): 2000 numbered messages
    typestore = get_typestore(Stores.ROS2_KILTED)
    cut_bag = tmp_path / "cut"
    with Writer(cut_bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/chatter", "std_msgs/msg/String", typestore=typestore)
        for k in range(2000):
            writer.write(connection, k, typestore.serialize_cdr(
                typestore.types["std_msgs/msg/String"](data=f"m{k:05d}"), "std_msgs/msg/String"))
    storage = cut_bag / "cut.mcap"
    data = storage.read_bytes()
    storage.write_bytes(data[:len(data) // 2])   # mid-chunk (the chunk holds all 2000)
    (cut_bag / "metadata.yaml").unlink()
    fixed = run_cli(["bag", "reindex", str(cut_bag)], env)
    assert fixed.returncode == 0, fixed.stderr
    messages, _ = read_rosbags(cut_bag)
    texts = [m.data for _, m in messages["/chatter"]]
    assert 500 < len(texts) < 2000
    assert texts == [f"m{k:05d}" for k in range(len(texts))]
