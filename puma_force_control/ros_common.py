"""QoS profiles and message <-> numpy conversions shared by every node (the only ROS in here).

QoS choice (see docs/architecture.md): one reliable profile for all loop topics, in both sim modes.
"""
import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, Wrench, WrenchStamped
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from puma_force_control import model
from puma_force_control.rotations import matrix_to_quaternion, quaternion_to_matrix


JOINT_NAMES = list(model.JOINT_NAMES)  # as JointState.name holds them
# State and command topics of the loop.
# Depth 100: a subscriber stalled for up to 0.1 s at 1 kHz (a recorder on a loaded machine) still
# gets every sample; the loop itself never has more than one in flight.
CONTROL_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Reference horizons and wrench samples: every one must arrive, in order.
REFERENCE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Latched status topics (active algorithm, done): late joiners get the last value.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def stamp_to_seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def seconds_to_stamp(t: float) -> Time:
    """Exact for times on a nanosecond grid (the simulator's step times)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def wrench_to_arrays(msg: Wrench):
    return (np.array([msg.force.x, msg.force.y, msg.force.z]),
            np.array([msg.torque.x, msg.torque.y, msg.torque.z]))


def fill_wrench(msg: Wrench, force, torque=(0.0, 0.0, 0.0)) -> Wrench:
    msg.force.x, msg.force.y, msg.force.z = (float(v) for v in force)
    msg.torque.x, msg.torque.y, msg.torque.z = (float(v) for v in torque)
    return msg


def make_wrench_stamped(t: float, frame_id: str, force, torque=(0.0, 0.0, 0.0)) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp = seconds_to_stamp(t)
    msg.header.frame_id = frame_id
    fill_wrench(msg.wrench, force, torque)
    return msg


def fill_pose(msg: Pose, position, rotation) -> Pose:
    msg.position.x, msg.position.y, msg.position.z = (float(v) for v in position)
    qx, qy, qz, qw = matrix_to_quaternion(rotation)
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = qx, qy, qz, qw
    return msg


def pose_to_arrays(msg: Pose):
    o = msg.orientation
    return (np.array([msg.position.x, msg.position.y, msg.position.z]),
            quaternion_to_matrix((o.x, o.y, o.z, o.w)))


def spin_until_shutdown(node) -> int:
    """Spin ``node`` until Ctrl-C or an external shutdown, then tear it down; returns 0."""
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
