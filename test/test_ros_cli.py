"""`puma_ros` topic/node/param commands against real node processes, plus its pure helpers.

Each command is a new DDS participant, and discovering one takes 0.1 s to ~3 s on a loaded
machine; independent commands therefore run side by side.
"""
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import ByteMultiArray

from puma_force_control.robots import load_robot
from puma_force_control.tools.introspection import (
    import_message_type,
    message_to_dict,
    message_to_yaml,
)
from puma_force_control.tools.ros_cli import rate_report

from ros_helpers import start_process, stop_process
from tool_nodes import run_cli, tool_command, tool_env, wait_for_line

JOINT_NAMES = list(load_robot().joint_names)  # the thesis PUMA's


@pytest.fixture
def env(ros_env):
    return tool_env(ros_env)


@pytest.fixture
def start(env):
    """Start a node process (a command line) that is stopped after the test."""
    procs = []

    def start_node(command, ready):
        proc = start_process(command, env, command[-1])
        procs.append(proc)
        wait_for_line(proc, ready)
        return proc

    yield start_node
    for proc in procs:
        stop_process(proc)


def publisher(rate=500):
    return tool_command("publish", "--rate", str(rate))


def run_all(commands, env):
    with ThreadPoolExecutor(len(commands)) as pool:
        return list(pool.map(lambda args: run_cli(args, env), commands))


def assert_fails(result, message):
    assert result.returncode == 1, result.stdout
    assert message in result.stderr


# ---- helpers, no processes -----------------------------------------------------------------------

def test_message_types_resolve_from_graph_names():
    assert import_message_type("sensor_msgs/msg/JointState") is JointState
    assert import_message_type("geometry_msgs/WrenchStamped") is WrenchStamped
    with pytest.raises(ValueError, match="not installed"):
        import_message_type("sensor_msgs/msg/NoSuchThing")
    with pytest.raises(ValueError, match="not a message type"):
        import_message_type("JointState")


def test_messages_become_ordered_plain_yaml():
    msg = Imu()
    msg.header.frame_id = "ft_sensor"
    msg.orientation_covariance[0] = 1.5  # a fixed-size array: numpy in rclpy
    fields = message_to_dict(msg)
    assert list(fields)[:2] == ["header", "orientation"]
    assert fields["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": "ft_sensor"}
    assert fields["orientation_covariance"] == [1.5] + [0.0] * 8
    joints = JointState(name=JOINT_NAMES, position=[0.5] * 6)
    assert yaml.safe_load(message_to_yaml(joints))["position"] == [0.5] * 6
    assert message_to_dict(ByteMultiArray(data=[b"\x01", b"\x02"]))["data"] == [1, 2]


def test_rate_report_uses_receive_intervals():
    stamps = np.arange(0, 1_000_000_001, 2_000_000)  # 500 Hz for 1 s
    report = rate_report(stamps)
    assert report.startswith("average rate: 500.000") and "window: 501" in report
    assert rate_report(stamps[:1]) == "no new messages"


# ---- against nodes -------------------------------------------------------------------------------

def test_echo_once_prints_the_six_joint_names(env, start):
    start(publisher(), "PUBLISHING")
    result = run_cli(["topic", "echo", "--once", "/joint_states"], env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.endswith("---\n")
    documents = [d for d in yaml.safe_load_all(result.stdout) if d is not None]
    assert len(documents) == 1
    assert documents[0]["name"] == JOINT_NAMES
    assert set(documents[0]) == {"header", "name", "position", "velocity", "effort"}


def test_graph_listing_and_rate(env, start):
    start(publisher(rate=500), "PUBLISHING")
    topics, nodes, hz = run_all([["topic", "list", "-t", "--spin-time", "4"],
                                 ["node", "list", "--spin-time", "4"],
                                 ["topic", "hz", "/joint_states", "--duration", "3"]], env)
    assert "/joint_states [sensor_msgs/msg/JointState]" in topics.stdout.splitlines()
    assert "/tip_pose [geometry_msgs/msg/PoseStamped]" in topics.stdout.splitlines()
    assert "/tool_test_publisher" in nodes.stdout.splitlines()
    # the other commands' nodes running beside it are hidden (ros2cli's convention)
    assert not [n for n in nodes.stdout.splitlines() if "puma_ros" in n], nodes.stdout
    rates = [float(line.split()[-1]) for line in hz.stdout.splitlines()
             if line.startswith("average rate:")]
    # behaviour: a rate is reported, and never above the publisher's (500 Hz) by more than the
    # estimate's noise; what a loaded machine delivers is the benchmark's business
    assert rates and 0.0 < rates[-1] < 650, hz.stdout


def test_param_set_swaps_the_algorithm_and_reports_the_refusal(env, start):
    start(tool_command("param"), "READY")
    assert run_cli(["param", "get", "algo_node", "algorithm"], env).stdout == \
        "String value is: stiffness\n"
    swapped = run_cli(["param", "set", "/algo_node", "algorithm", "hybrid"], env)
    assert (swapped.returncode, swapped.stdout) == (0, "Set parameter successful\n")
    refused, listing = run_all([["param", "set", "algo_node", "algorithm", "magic"],
                                ["param", "list", "algo_node"]], env)
    assert_fails(refused, "Set parameter failed: unknown algorithm 'magic'; choose one of")
    assert {"algorithm", "gain"} <= set(listing.stdout.split())
    assert run_cli(["param", "get", "algo_node", "algorithm"], env).stdout == \
        "String value is: hybrid\n"


def test_param_set_refusals_name_the_types_and_how_to_write_the_value(env, start):
    """main said "Wrong parameter type, expected '3' got '4'" for all of these."""
    start(tool_command("param"), "READY")
    word, exponent, nan, inf, unknown = run_all([
        ["param", "set", "algo_node", "gain", "hello"],
        ["param", "set", "algo_node", "gain", "1e9"],
        ["param", "set", "algo_node", "gain", "nan"],
        ["param", "set", "algo_node", "gain", "inf"],
        ["param", "set", "algo_node", "gian", "1.0"]], env)
    assert_fails(word, "'gain' is a double; 'hello' reads as a string: write a number, e.g. 0.5")
    assert_fails(exponent, "'gain' is a double; '1e9' reads as a string: write it as "
                           "1000000000.0")
    assert_fails(nan, "write it as .nan")
    assert_fails(inf, "write it as .inf")
    assert_fails(unknown, "'/algo_node' has no parameter 'gian' (puma_ros param list "
                          "/algo_node lists them)")


def test_param_set_on_the_real_force_controller(env, start):
    pytest.importorskip("puma_force_control.nodes.force_controller")
    start([sys.executable, "-c", "import sys; from puma_force_control.nodes.force_controller "
           "import main; sys.exit(main())"], "[INFO]")
    swapped = run_cli(["param", "set", "force_controller", "algorithm", "stiffness"], env)
    assert (swapped.returncode, swapped.stdout) == (0, "Set parameter successful\n")
    assert run_cli(["param", "get", "force_controller", "algorithm"], env).stdout == \
        "String value is: stiffness\n"
    assert_fails(run_cli(["param", "set", "force_controller", "algorithm", "magic"], env),
                 "Set parameter failed: algorithm: 'magic' is not one of")


def test_echo_once_gets_a_latched_topic_s_one_message_every_time(env, start):
    """~/active_algorithm is published once per change, transient-local: each `echo --once`, a
    new participant, must subscribe transient-local to get it; five calls side by side all print
    the law. (The graph can list the topic before its publisher: against the composed container
    9 of 25 calls saw no publisher, subscribed volatile and hung; test_launch's composed swap
    test met it 1 in 7 runs. Against this lone node the race did not show in 2 runs without
    the fix, so this test guards the latched path, not the race itself.)"""
    start([sys.executable, "-c", "import sys; from puma_force_control.nodes.force_controller "
           "import main; sys.exit(main())"], "[INFO]")
    command = ["topic", "echo", "--once", "/force_controller/active_algorithm"]
    with ThreadPoolExecutor(5) as pool:
        results = list(pool.map(lambda _: run_cli(command, env, timeout=120.0), range(5)))
    for result in results:
        assert (result.returncode, result.stdout) == (0, "data: admittance\n---\n"), \
            result.stderr


def test_missing_targets_fail_with_a_message(env):
    topic, node = run_all([["topic", "echo", "/nowhere", "--timeout", "0.5"],
                           ["param", "get", "ghost", "x", "--timeout", "0.5"]], env)
    assert_fails(topic, "puma_ros: topic '/nowhere' not found within 0.5 s")
    assert_fails(node, "puma_ros: node '/ghost' not found within 0.5 s")
