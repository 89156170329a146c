"""The floor of any lockstep loop here: a bare rclpy round trip between two processes.

`python benchmarks/ping_pong.py echo` answers every /bench/ping with /bench/pong; the other side
(`measure`) publishes a JointState-sized message, waits for its echo, and repeats. Same QoS as the
control loop (ros_common.CONTROL_QOS), same executor style as the nodes.
"""
import argparse
import json
import sys
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from puma_force_control.ros_common import CONTROL_QOS


def echo():
    rclpy.init()
    node = rclpy.create_node("bench_echo")
    pub = node.create_publisher(JointState, "/bench/pong", CONTROL_QOS)
    node.create_subscription(JointState, "/bench/ping", pub.publish, CONTROL_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


def measure(count, warmup=200):
    rclpy.init()
    node = rclpy.create_node("bench_ping")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    pub = node.create_publisher(JointState, "/bench/ping", CONTROL_QOS)
    received = []
    node.create_subscription(JointState, "/bench/pong", lambda m: received.append(1), CONTROL_QOS)
    deadline = time.monotonic() + 20.0
    while (pub.get_subscription_count() == 0 or node.count_publishers("/bench/pong") == 0) \
            and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    msg = JointState(name=[f"joint{i}" for i in range(1, 7)], position=[0.0] * 6,
                     velocity=[0.0] * 6, effort=[0.0] * 6)
    latencies = []
    for i in range(count + warmup):
        before = len(received)
        start = time.perf_counter()
        pub.publish(msg)
        while len(received) == before:
            executor.spin_once(timeout_sec=1.0)
        if i >= warmup:
            latencies.append(time.perf_counter() - start)
    rclpy.try_shutdown()
    lat = np.array(latencies)
    return {"round_trips": len(lat), "round_trips_per_s": float(len(lat) / lat.sum()),
            "p50_us": float(np.percentile(lat, 50) * 1e6), "p99_us": float(np.percentile(lat, 99) * 1e6),
            "max_us": float(lat.max() * 1e6)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("role", choices=["echo", "measure"])
    parser.add_argument("--count", type=int, default=5000)
    args = parser.parse_args(argv)
    if args.role == "echo":
        echo()
    else:
        print(json.dumps(measure(args.count)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
