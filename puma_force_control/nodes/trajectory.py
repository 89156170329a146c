"""Trajectory node: streams a task's reference (puma_force_control.trajectory) in sim time.

Publishes /reference/wrench (one sample per new point time, before the horizon of the same tick),
/reference/trajectory (horizons of time-stamped points, docs/architecture.md) and, when the task
ends, a single hold point (sent right after the horizon that reaches the end) and, once sim time
gets there, ~/done = True (latched). Publishing is driven by /clock only: the
data at a given sim time never depend on when a message arrived, which keeps lockstep runs
reproducible. The horizon for t = 0 goes out at start-up, and the latest horizon is sent again
whenever a subscriber joins (identical data), so a controller that starts later is never left
without a reference. The node keeps running after done; the launcher stops it. Its latched
~/ready names its subscriptions (/clock twice: its own and its time source's), for a lockstep
puma_sim that waits for it (lockstep_wait_for).

Parameters: trajectory_config.TRAJECTORY_PARAMETERS (``trajectory --help``): the robot, the
fields of trajectory.TaskParameters and trajectory.StreamSettings (publish_period, point_spacing,
horizon); the task placement and the start pose default to the robot's model file. use_sim_time is
true: the node lives in sim time.
"""
import rclpy
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Transform, Twist, WrenchStamped
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from puma_force_control.ros_common import (
    LATCHED_QOS,
    REFERENCE_HISTORY_QOS,
    announce_ready,
    declare_robot_parameters,
    main_with_help,
    make_wrench_stamped,
    seconds_to_stamp,
    spin_until_shutdown,
)
from puma_force_control.rotations import matrix_to_quaternion
from puma_force_control.trajectory_config import SUMMARY, TRAJECTORY_PARAMETERS, make_stream

WORLD = "world"
TIP_JOINT = "tool_tip"
# Only the latest sim time matters here; best effort also matches a reliable /clock publisher.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class TrajectoryNode(Node):
    def __init__(self):
        super().__init__("trajectory", parameter_overrides=[Parameter("use_sim_time", value=True)])
        config, model = declare_robot_parameters(self, TRAJECTORY_PARAMETERS)
        self.stream = make_stream(config, model)
        replay_on_match = PublisherEventCallbacks(matched=self._on_subscriber_matched)
        self.wrench_pub = self.create_publisher(
            WrenchStamped, "/reference/wrench", REFERENCE_HISTORY_QOS,
            event_callbacks=replay_on_match)
        self.trajectory_pub = self.create_publisher(
            MultiDOFJointTrajectory, "/reference/trajectory", REFERENCE_HISTORY_QOS,
            event_callbacks=replay_on_match)
        self.done_pub = self.create_publisher(Bool, "~/done", LATCHED_QOS)
        self.done_pub.publish(Bool(data=False))
        self.create_subscription(Clock, "/clock", self._on_clock, CLOCK_QOS)
        self._ready_pub = announce_ready(self)  # a lockstep puma_sim may wait for it
        self.get_logger().info(
            f"task {config['task']} for {model.name}: path until {self.stream.task.path_end_time:.3f} s, "
            f"end at {self.stream.task.end_time:.3f} s")
        self._publish(self.stream.tick(0))

    def _on_clock(self, msg: Clock):
        now_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        batch = self.stream.tick(now_ns)
        self._publish(batch)
        if batch is not None and batch.done:
            self.get_logger().info(f"task done at {self.stream.task.end_time:.3f} s")

    def _on_subscriber_matched(self, info):
        if info.current_count_change > 0:
            self._publish(self.stream.replay())

    def _publish(self, batch):
        if batch is None:
            return
        for t_ns, force in batch.forces:
            self.wrench_pub.publish(make_wrench_stamped(t_ns * 1e-9, WORLD, force))
        for points in batch.horizons():
            self.trajectory_pub.publish(_trajectory_message(points))
        if batch.done:
            self.done_pub.publish(Bool(data=True))


def _trajectory_message(points) -> MultiDOFJointTrajectory:
    first_ns = points[0][0]
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = seconds_to_stamp(first_ns * 1e-9)
    msg.header.frame_id = WORLD
    msg.joint_names = [TIP_JOINT]
    msg.points = [_trajectory_point(t_ns - first_ns, point) for t_ns, point in points]
    return msg


def _trajectory_point(offset_ns: int, point) -> MultiDOFJointTrajectoryPoint:
    transform = Transform()
    _fill_xyz(transform.translation, point.position)
    q = transform.rotation
    q.x, q.y, q.z, q.w = (float(v) for v in matrix_to_quaternion(point.rotation))
    return MultiDOFJointTrajectoryPoint(
        transforms=[transform],
        velocities=[_twist(point.linear_velocity, point.angular_velocity)],
        accelerations=[_twist(point.linear_acceleration, point.angular_acceleration)],
        time_from_start=Duration(sec=offset_ns // 1_000_000_000, nanosec=offset_ns % 1_000_000_000))


def _twist(linear, angular) -> Twist:
    twist = Twist()
    _fill_xyz(twist.linear, linear)
    _fill_xyz(twist.angular, angular)
    return twist


def _fill_xyz(msg, values):
    msg.x, msg.y, msg.z = (float(v) for v in values)


def main(args=None):
    if main_with_help(args, "trajectory", SUMMARY, TRAJECTORY_PARAMETERS):
        return 0
    rclpy.init(args=args)
    try:
        node = TrajectoryNode()
    except ValueError as exc:   # a bad task parameter: say which, without a traceback
        rclpy.logging.get_logger("trajectory").fatal(str(exc))
        rclpy.try_shutdown()
        return 1
    return spin_until_shutdown(node)
