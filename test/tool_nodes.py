"""Node processes for the tool tests (`python test/tool_nodes.py MODE ...`) and their helpers.

* `publish`: the sim's four state topics at a fixed rate (header stamps k * period, so a reader
  can check order and completeness), plus a latched /trajectory/done; prints PUBLISHING when the
  stream starts and the published counts as one line ``COUNTS {json}`` once every sample is
  acknowledged, then idles until SIGINT/SIGTERM.
* `param`: a node `algo_node` with an `algorithm` string parameter whose validation callback
  refuses unknown names (the contract of force_controller's `algorithm`); prints READY.
"""
import argparse
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from puma_force_control.robots import load_robot
from puma_force_control.ros_common import CONTROL_QOS, LATCHED_QOS, seconds_to_stamp

JOINT_NAMES = list(load_robot().joint_names)  # the thesis PUMA's
STATE_TOPICS = {
    "/joint_states": JointState,
    "/ft_sensor/wrench": WrenchStamped,
    "/contact/wrench": WrenchStamped,
    "/tip_pose": PoseStamped,
}
ALGORITHMS = ("stiffness", "impedance", "admittance", "hybrid")
STOP = threading.Event()
REPO = Path(__file__).resolve().parent.parent
PUMA_ROS = [sys.executable, "-m", "puma_force_control.tools.ros_cli"]


def tool_env(ros_env: dict) -> dict:
    """Child environment that finds the package even while it is being reinstalled."""
    return {**ros_env, "PYTHONPATH": str(REPO)}


def tool_command(mode: str, *args: str) -> list:
    return [sys.executable, __file__, mode, *args]


def run_cli(args, env, timeout=30.0) -> subprocess.CompletedProcess:
    return subprocess.run([*PUMA_ROS, *args], env=env, capture_output=True, text=True,
                          timeout=timeout)


def wait_for_line(proc, prefix: str, timeout: float = 30.0) -> str:
    """The first output line of a start_process() process that starts with prefix."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for line in list(proc.output_lines):
            if line.startswith(prefix):
                return line.strip()
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    raise AssertionError(f"no '{prefix}' from {proc.name}:\n{''.join(proc.output_lines)}")


def published_counts(proc, timeout: float = 30.0) -> dict:
    return json.loads(wait_for_line(proc, "COUNTS ", timeout)[len("COUNTS "):])


def _state_message(msg_type, t):
    msg = msg_type()
    msg.header.stamp = seconds_to_stamp(t)
    if msg_type is JointState:
        msg.name = JOINT_NAMES
        msg.position = [t + i for i in range(6)]
        msg.velocity = [0.0] * 6
        msg.effort = [0.0] * 6
    return msg


def _wait_for_subscribers(publishers, timeout=20.0):
    deadline = time.monotonic() + timeout
    while any(p.get_subscription_count() == 0 for p in publishers):
        if time.monotonic() > deadline:
            raise SystemExit("no subscriber appeared")
        time.sleep(0.02)


def publish(args):
    node = rclpy.create_node("tool_test_publisher")
    publishers = {topic: node.create_publisher(msg_type, topic, CONTROL_QOS)
                  for topic, msg_type in STATE_TOPICS.items()}
    done = node.create_publisher(Bool, "/trajectory/done", LATCHED_QOS)
    if args.wait_subscribers:
        _wait_for_subscribers(list(publishers.values()) + [done])
    counts = dict.fromkeys(STATE_TOPICS, 0)
    print("PUBLISHING", flush=True)
    period = 1.0 / args.rate
    start = time.monotonic()
    k = 0
    while (args.duration <= 0 or k * period < args.duration) and not STOP.is_set():
        time.sleep(max(0.0, start + k * period - time.monotonic()))
        for topic, pub in publishers.items():
            pub.publish(_state_message(STATE_TOPICS[topic], k * period))
            counts[topic] += 1
        k += 1
    done.publish(Bool(data=True))
    counts["/trajectory/done"] = 1
    for pub in [*publishers.values(), done]:
        pub.wait_for_all_acked(Duration(seconds=10))
    print("COUNTS " + json.dumps(counts), flush=True)
    while not STOP.wait(0.1):
        pass


def param(_args):
    node = rclpy.create_node("algo_node")
    node.declare_parameter("algorithm", "stiffness")
    node.declare_parameter("gain", 2.5)

    def validate(params):
        for p in params:
            if p.name == "algorithm" and p.value not in ALGORITHMS:
                return SetParametersResult(
                    successful=False,
                    reason=f"unknown algorithm '{p.value}'; choose one of {', '.join(ALGORITHMS)}")
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(validate)
    print("READY", flush=True)
    while not STOP.is_set():
        rclpy.spin_once(node, timeout_sec=0.1)


def main():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="mode", required=True)
    pub = sub.add_parser("publish")
    pub.add_argument("--rate", type=float, default=1000.0)
    pub.add_argument("--duration", type=float, default=0.0, help="0: forever")
    pub.add_argument("--wait-subscribers", action="store_true")
    sub.add_parser("param")
    args = parser.parse_args()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: STOP.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    {"publish": publish, "param": param}[args.mode](args)


if __name__ == "__main__":
    main()
