"""Load for the recorder benchmark: the sim's four state topics at a fixed rate each.

    python benchmarks/recorder_load.py --rate 2000 --duration 5

Like test/tool_nodes.py's counting publisher (same topics, types and QoS, header stamps k * period),
but with pre-built messages (only the stamp changes), so that the publisher itself reaches the
higher rates. It waits until every topic has a subscriber, prints ``PUBLISHING``, publishes,
prints ``PUBLISHED {json}`` (counts, wall time, achieved rate per topic) the moment it stops, then
waits until every sample is acknowledged and prints ``ACKED {json}`` and exits.
"""
import argparse
import json
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.duration import Duration
from sensor_msgs.msg import JointState

from puma_force_control.robots import load_robot
from puma_force_control.ros_common import CONTROL_QOS

JOINT_NAMES = list(load_robot().joint_names)  # the thesis PUMA's
STATE_TOPICS = {
    "/joint_states": JointState,
    "/ft_sensor/wrench": WrenchStamped,
    "/contact/wrench": WrenchStamped,
    "/tip_pose": PoseStamped,
}


def _message(msg_type):
    msg = msg_type()
    if msg_type is JointState:
        msg.name = list(JOINT_NAMES)
        msg.position = [0.1 * i for i in range(6)]
        msg.velocity = [0.0] * 6
        msg.effort = [0.0] * 6
    return msg


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=1000.0, help="messages/s on each topic")
    parser.add_argument("--duration", type=float, default=5.0, help="s of wall time")
    parser.add_argument("--subscriber-timeout", type=float, default=30.0)
    args = parser.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("recorder_load")
    publishers = [(topic, node.create_publisher(t, topic, CONTROL_QOS), _message(t))
                  for topic, t in STATE_TOPICS.items()]
    deadline = time.monotonic() + args.subscriber_timeout
    while any(pub.get_subscription_count() == 0 for _, pub, _ in publishers):
        if time.monotonic() > deadline:
            print("no subscriber appeared", file=sys.stderr)
            return 1
        time.sleep(0.02)
    time.sleep(0.2)  # let the matching settle on both sides
    print("PUBLISHING", flush=True)
    period_ns = int(round(1e9 / args.rate))
    total = int(round(args.duration * args.rate))
    start = time.perf_counter_ns()
    for k in range(total):
        due = start + k * period_ns
        while (wait := due - time.perf_counter_ns()) > 0:
            if wait > 200_000:
                time.sleep((wait - 100_000) * 1e-9)
        sec, nanosec = divmod(k * period_ns, 1_000_000_000)
        for _, pub, msg in publishers:
            msg.header.stamp.sec = sec
            msg.header.stamp.nanosec = nanosec
            pub.publish(msg)
    elapsed = (time.perf_counter_ns() - start) * 1e-9
    counts = {topic: total for topic, _, _ in publishers}
    print("PUBLISHED " + json.dumps({"counts": counts, "seconds": elapsed,
                                     "rate_per_topic": total / elapsed}), flush=True)
    acked = all(pub.wait_for_all_acked(Duration(seconds=10)) for _, pub, _ in publishers)
    print("ACKED " + json.dumps({"acked": bool(acked)}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
