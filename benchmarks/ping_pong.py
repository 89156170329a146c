"""The floor of any lockstep loop here: a bare rclpy round trip between two processes.

`python benchmarks/ping_pong.py echo` answers every /bench/ping with /bench/pong; the other side
(`measure`) publishes a JointState-sized message, waits for its echo, and repeats. Same QoS as the
control loop (ros_common.CONTROL_QOS), same executor style as the nodes.

Variant (give it to both sides): ``--no-event-handlers`` creates the publisher and subscription
without rclpy's default QoS-event handlers (which every default subscription and publisher adds
to each wait of the executor). (rclpy.experimental's EventsExecutor was tried too: with this
rclpy wheel an echo spun by it never answered, so it is not offered.)
"""
import argparse
import json
import sys
import time

import numpy as np
import rclpy
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

from puma_force_control.ros_common import CONTROL_QOS


def _events(default_handlers):
    if default_handlers:
        return {}, {}
    return ({"event_callbacks": PublisherEventCallbacks(use_default_callbacks=False)},
            {"event_callbacks": SubscriptionEventCallbacks(use_default_callbacks=False)})


def echo(default_handlers=True):
    rclpy.init()
    node = rclpy.create_node("bench_echo")
    pub_kw, sub_kw = _events(default_handlers)
    pub = node.create_publisher(JointState, "/bench/pong", CONTROL_QOS, **pub_kw)
    node.create_subscription(JointState, "/bench/ping", pub.publish, CONTROL_QOS, **sub_kw)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


def measure(count, warmup=200, default_handlers=True):
    rclpy.init()
    node = rclpy.create_node("bench_ping")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    pub_kw, sub_kw = _events(default_handlers)
    pub = node.create_publisher(JointState, "/bench/ping", CONTROL_QOS, **pub_kw)
    received = []
    node.create_subscription(JointState, "/bench/pong", lambda m: received.append(1), CONTROL_QOS,
                             **sub_kw)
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
    parser.add_argument("--no-event-handlers", action="store_true")
    args = parser.parse_args(argv)
    handlers = not args.no_event_handlers
    if args.role == "echo":
        echo(handlers)
    else:
        print(json.dumps(measure(args.count, default_handlers=handlers)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
