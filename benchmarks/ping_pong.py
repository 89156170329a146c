"""The floor of any lockstep loop here: a bare rclpy round trip between two processes.

`python benchmarks/ping_pong.py echo` answers every /bench/ping with /bench/pong; the other side
(`measure`) publishes a JointState-sized message, waits for its echo, and repeats. Same QoS as the
control loop (ros_common.CONTROL_QOS), same executor style as the nodes.

Variant (give it to both sides): ``--no-event-handlers`` creates the publisher and subscription
without rclpy's default QoS-event handlers (which every default subscription and publisher adds
to each wait of the executor). (rclpy.experimental's EventsExecutor was tried too: with this
rclpy wheel an echo spun by it never answered, so it is not offered.)

``--waitset`` (both sides): no executor at all; each side waits on its own rcl wait set holding
just its one subscription and takes the messages itself, the way puma_sim takes its commands.
The difference to the default is what rclpy's executor costs per message.
"""
import argparse
import json
import sys
import time

import numpy as np
import rclpy
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from sensor_msgs.msg import JointState

from puma_force_control.ros_common import CONTROL_QOS


def _events(default_handlers):
    if default_handlers:
        return {}, {}
    return ({"event_callbacks": PublisherEventCallbacks(use_default_callbacks=False)},
            {"event_callbacks": SubscriptionEventCallbacks(use_default_callbacks=False)})


class _Taker:
    """Waits on an rcl wait set with one subscription and takes its messages (no executor)."""

    def __init__(self, node, sub):
        self.sub = sub
        self.wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)

    def take(self, timeout_sec):
        ws, sub = self.wait_set, self.sub
        ws.clear_entities()
        ws.add_subscription(sub.handle)
        ws.wait(int(timeout_sec * 1e9))
        out = []
        if ws.get_ready_entities("subscription"):
            while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
                out.append(taken[0])
        return out


def echo_waitset(default_handlers=True):
    rclpy.init()
    node = rclpy.create_node("bench_echo")
    pub_kw, sub_kw = _events(default_handlers)
    pub = node.create_publisher(JointState, "/bench/pong", CONTROL_QOS, **pub_kw)
    sub = node.create_subscription(JointState, "/bench/ping", lambda _: None, CONTROL_QOS,
                                   **sub_kw)
    taker = _Taker(node, sub)
    try:
        while rclpy.ok():
            for msg in taker.take(0.1):
                pub.publish(msg)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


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


def measure(count, warmup=200, default_handlers=True, waitset=False):
    rclpy.init()
    node = rclpy.create_node("bench_ping")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    pub_kw, sub_kw = _events(default_handlers)
    pub = node.create_publisher(JointState, "/bench/ping", CONTROL_QOS, **pub_kw)
    received = []
    sub = node.create_subscription(JointState, "/bench/pong", lambda m: received.append(1),
                                   CONTROL_QOS, **sub_kw)
    taker = _Taker(node, sub) if waitset else None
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
            if taker:
                received.extend(taker.take(1.0))
            else:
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
    parser.add_argument("--waitset", action="store_true")
    args = parser.parse_args(argv)
    handlers = not args.no_event_handlers
    if args.role == "echo":
        (echo_waitset if args.waitset else echo)(handlers)
    else:
        print(json.dumps(measure(args.count, default_handlers=handlers, waitset=args.waitset)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
