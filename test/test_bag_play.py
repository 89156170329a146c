"""Bags that show the arm, `puma_ros bag play` and the settled `node list`, as real processes.

A recording of the test publisher (test/tool_nodes.py: the sim's state topics, joint positions
t + i) is read back with the mcap ROS 2 reader (independent of the recorder's rosbags writer): its
/tf composed with /tf_static puts tool_tip where the model's forward kinematics does, and its
/robot_description parses as the URDF. The bag played at twice the speed with /clock and recorded
again by the project's recorder is the same bag message by message (payload and order per topic),
in half the time.
"""
import math
import time

import numpy as np
import pinocchio as pin
import yaml
from rosbags.rosbag2 import Reader
from test_recorder import header_ns, read_mcap, record

from puma_force_control.robots import load_robot
from puma_force_control.rotations import quaternion_to_matrix

from ros_helpers import start_process, stop_process
from tool_nodes import PUMA_ROS, published_counts, run_cli, tool_command, tool_env, wait_for_line

RATE = 200  # Hz of the test publisher
SECONDS = 2.0
ROBOT_TOPICS = ("/robot_description", "/tf_static", "/tf")


def record_publisher(env, bag):
    recorder = record(env, bag, "--all")
    publisher = start_process(tool_command("publish", "--rate", str(RATE), "--duration",
                                           str(SECONDS), "--wait-subscribers"), env, "publisher")
    try:
        counts = published_counts(publisher)
    finally:
        code, output = stop_process(recorder)
        stop_process(publisher)
    assert code == 0, output
    return counts, output


def payloads(bag) -> dict:
    """topic -> [(log time, serialized message)] in log order (rosbags)."""
    out = {}
    with Reader(bag) as reader:
        for connection, stamp, data in reader.messages():
            out.setdefault(connection.topic, []).append((stamp, bytes(data)))
    return out


def offered(bag) -> dict:
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return info, {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]
                  for t in info["topics_with_message_count"]
                  if t["topic_metadata"]["offered_qos_profiles"]}


def transform(t):
    T = np.eye(4)
    r, p = t.transform.rotation, t.transform.translation
    T[:3, :3] = quaternion_to_matrix([r.x, r.y, r.z, r.w])
    T[:3, 3] = (p.x, p.y, p.z)
    return T


def tool_tip(frames):
    """tool_tip in world along the parent chain of {child: (parent, T)}."""
    T, link = np.eye(4), "tool_tip"
    while link != "world":
        parent, step = frames[link]
        T, link = step @ T, parent
    return T


def test_a_played_bag_recorded_again_is_the_same_bag(ros_env, tmp_path):
    env, source, again = tool_env(ros_env), tmp_path / "source", tmp_path / "again"
    counts, output = record_publisher(env, source)
    assert counts["/joint_states"] == RATE * SECONDS
    assert "Writing /robot_description, /tf_static and /tf of puma560_thesis" in output

    # --- the arm in the bag, through the mcap reader -------------------------------------------
    model = load_robot("puma560_thesis")
    messages, schemas = read_mcap(source)
    assert schemas["/tf"] == schemas["/tf_static"] == "tf2_msgs/msg/TFMessage"
    assert len(messages["/tf"]) == len(messages["/joint_states"]) == counts["/joint_states"]
    (_, static), = messages["/tf_static"]
    frames = {t.child_frame_id: (t.header.frame_id, transform(t)) for t in static.transforms}
    assert set(frames) == {"base_link", "ft_sensor", "tool_tip"}
    worst = 0.0
    for (t_state, state), (t_tf, tf) in zip(messages["/joint_states"], messages["/tf"]):
        assert t_tf == t_state  # written at the joint state's log time ...
        assert {header_ns(t) for t in tf.transforms} == {header_ns(state)}  # ... and stamp
        moving = {t.child_frame_id: (t.header.frame_id, transform(t)) for t in tf.transforms}
        assert [moving[f"link{i}"][0] for i in range(1, 7)] == ["base_link", "link1", "link2",
                                                                "link3", "link4", "link5"]
        p, R = model.fk(np.array(state.position))
        T = tool_tip({**frames, **moving})
        worst = max(worst, float(np.abs(T[:3, 3] - p).max()), float(np.abs(T[:3, :3] - R).max()))
    assert worst < 1e-9
    (_, description), = messages["/robot_description"]
    urdf = pin.buildModelFromXML(description.data)
    assert set(model.joint_names) <= set(urdf.names)
    assert description.data == model.urdf.read_text()
    info, qos = offered(source)
    assert info["ros_distro"] == "kilted"
    for topic in ("/robot_description", "/tf_static"):
        assert (qos[topic]["durability"], qos[topic]["reliability"]) == ("transient_local",
                                                                         "reliable")
    summary = run_cli(["bag", "info", str(source)], env)
    assert summary.returncode == 0, summary.stderr
    assert "ROS distro:        kilted" in summary.stdout
    line = next(row for row in summary.stdout.splitlines() if "Topic: /joint_states" in row)
    rate = float(line.split("Rate: ")[1].split(" Hz")[0])
    assert abs(rate - RATE) < 0.1 * RATE, line

    # --- played at rate 2 with /clock, recorded again -------------------------------------------
    recorder = record(env, again, "--all")
    player = start_process([*PUMA_ROS, "bag", "play", str(source), "--rate", "2", "--clock", "20",
                            "--wait-for-subscribers", "--timeout", "20"], env, "player")
    try:
        code = player.wait(60)
        wait_for_line(player, "Played ")
    finally:
        _, played = stop_process(player)
        code_again, output_again = stop_process(recorder)
    assert code == 0 and code_again == 0, played + output_again
    assert "Skipping /tf: message type 'tf2_msgs/msg/TFMessage' is not installed" in played
    assert "Not recording /robot_description from the graph" in output_again

    first, second = payloads(source), payloads(again)
    assert set(second) == set(first) | {"/clock"}
    for topic in first:  # the recorder's own topics computed again from the played states
        assert [m for _, m in second[topic]] == [m for _, m in first[topic]], topic
    span = {name: (bag["/joint_states"][-1][0] - bag["/joint_states"][0][0]) * 1e-9
            for name, bag in (("first", first), ("second", second))}
    assert abs(span["second"] - span["first"] / 2) < 0.25, span
    _, qos_again = offered(again)
    assert qos_again["/trajectory/done"]["durability"] == "transient_local"
    assert qos_again["/joint_states"]["reliability"] == "reliable"

    with Reader(again) as reader:  # /clock: the bag's log times, from its start to its end
        clock = [int.from_bytes(data[4:8], "little") * 1_000_000_000
                 + int.from_bytes(data[8:12], "little")
                 for c, _, data in reader.messages() if c.topic == "/clock"]
    start, end = min(t for m in first.values() for t, _ in m), \
        max(t for m in first.values() for t, _ in m)
    assert clock == sorted(clock) and clock[0] == start and clock[-1] == end
    gaps = np.diff(clock) * 1e-9
    assert math.isclose(float(np.median(gaps)), 2.0 / 20, rel_tol=0.01)  # 20 Hz wall, rate 2


def test_node_list_waits_for_discovery_to_settle(ros_env):
    env = tool_env(ros_env)
    started = time.monotonic()
    lister = start_process([*PUMA_ROS, "node", "list"], env, "node list")
    nodes = [start_process(tool_command("param"), env, "param")]
    try:
        wait_for_line(nodes[0], "READY")
        code = lister.wait(30)
        took = time.monotonic() - started
    finally:
        _, listed = stop_process(lister)
        for node in nodes:
            stop_process(node)
    assert code == 0, listed
    assert "/algo_node" in listed.split()
    assert took < 10.0
