"""QoS profiles and message <-> numpy conversions shared by every node (the only ROS in here).

QoS choice (see docs/architecture.md): one reliable profile for all loop topics, in both sim modes.
"""
import contextlib
import json
import os
import signal
import sys
import threading

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, Transform, Wrench, WrenchStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.callback_groups import CallbackGroup
from rclpy.context import Context
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from puma_force_control.parameters import ParameterError, help_text, wants_help
from puma_force_control.rotations import matrix_to_quaternion, quaternion_to_matrix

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
# The trajectory's publishers of them also keep their history for a reader that asks for it (the
# recorder subscribes with the offered QoS): under load a writer may match the recorder's reader
# a second after the reader matched it, and a volatile writer would have dropped what came
# before (the run then has no result). 1000: the first 13 s of wrench samples at least. A reader
# with REFERENCE_QOS (volatile: the controller) takes only what comes after it matched.
REFERENCE_HISTORY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1000,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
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


def hold_trajectory(position, rotation, t: float = 0.0) -> MultiDOFJointTrajectory:
    """A /reference/trajectory message of a single point: hold this tip pose from t on."""
    transform = Transform()
    transform.translation.x, transform.translation.y, transform.translation.z = (
        float(v) for v in position)
    o = transform.rotation
    o.x, o.y, o.z, o.w = (float(v) for v in matrix_to_quaternion(rotation))
    msg = MultiDOFJointTrajectory(joint_names=["tool_tip"],
                                  points=[MultiDOFJointTrajectoryPoint(transforms=[transform])])
    msg.header.stamp = seconds_to_stamp(t)
    msg.header.frame_id = "world"
    return msg


def pose_to_arrays(msg: Pose):
    o = msg.orientation
    return (np.array([msg.position.x, msg.position.y, msg.position.z]),
            quaternion_to_matrix((o.x, o.y, o.z, o.w)))


class CallerPolled(CallbackGroup):
    """A callback group no executor may serve: its subscriptions are read by a SubscriptionPoller.
    """

    def can_execute(self, entity):
        return False

    def beginning_execution(self, entity):
        return False

    def ending_execution(self, entity):
        pass


def polled_callback(msg):
    """The callback of a CallerPolled subscription: never called (a SubscriptionPoller takes the
    messages), but rclpy wants one."""


class SubscriptionPoller:
    """Waits on a few subscriptions (created with ``callback_group=CallerPolled()``) in its own
    rcl wait set and takes their messages.

    Why: an rclpy executor rebuilds its wait set over every entity of the node (parameter
    services, timers, events) for each message, 0.2-0.4 ms of CPU at 1 kHz; this wait set holds
    only the loop's inputs, so a message reaches its handler in tens of microseconds.

    Shutdown: a signal shuts the context down while the loop waits or takes; the rcl calls then
    fail (RCLError, or pybind11's "Unable to convert call argument" once the handles are gone).
    Both methods turn that into ExternalShutdownException, which run_with_spinner takes as the
    end of the loop; the same errors on a live context propagate.
    """

    def __init__(self, node, subscriptions):
        self._context = node.context
        self._subscriptions = list(subscriptions)
        self._wait_set = _rclpy.WaitSet(len(self._subscriptions), 0, 0, 0, 0, 0,
                                        node.context.handle)

    def wait(self, timeout: float) -> bool:
        """Block up to ``timeout`` s until one of the subscriptions has a message; True if so."""
        ws = self._wait_set
        try:
            ws.clear_entities()
            for sub in self._subscriptions:
                ws.add_subscription(sub.handle)
            ws.wait(int(timeout * 1e9))
            return bool(ws.get_ready_entities("subscription"))
        except (RuntimeError, TypeError, AttributeError):
            self._raise_if_shut_down()
            raise

    def take(self, sub):
        """The next message waiting on ``sub``, or None."""
        taken = self.take_with_info(sub)
        return None if taken is None else taken[0]

    def take_with_info(self, sub):
        """(message, rmw message info) of the next message waiting on ``sub``, or None; the
        info's ``publisher_gid`` names the publisher (``gid_bytes``)."""
        try:
            return sub.handle.take_message(sub.msg_type, sub.raw)
        except (RuntimeError, TypeError, AttributeError):
            self._raise_if_shut_down()
            raise

    def _raise_if_shut_down(self):
        if not self._context.ok():
            raise ExternalShutdownException()


# Fast DDS gids are 16 bytes, the DDS GUID: the participant's 12-byte prefix (one per process's
# context: every endpoint of a node shares it), then the entity id; a TopicEndpointInfo may pad
# its endpoint_gid with zeros
GID_SIZE = 16
PARTICIPANT_PREFIX = 12


def participant_of(gid):
    """The participant (GUID prefix) of a gid from gid_bytes, or None."""
    return None if gid is None else gid[:PARTICIPANT_PREFIX]


def gid_bytes(gid):
    """A publisher's gid as comparable bytes: from a message info's ``publisher_gid['data']``
    (bytes) or a TopicEndpointInfo's ``endpoint_gid`` (a list of ints); None stays None."""
    if gid is None:
        return None
    return bytes(gid)[:GID_SIZE]


def publisher_names(node, topic) -> dict:
    """{gid bytes: /namespace/name} of the publishers of ``topic`` on the graph; the name is
    None while discovery has the endpoint but not yet its node's name."""
    return {gid_bytes(i.endpoint_gid): None if "_NODE_NAME_UNKNOWN_" in i.node_name
            else f"{i.node_namespace.rstrip('/')}/{i.node_name}"
            for i in node.get_publishers_info_by_topic(topic)}


# ~/ready (std_msgs/String, latched): a node's topics, {"subscriptions": [...], "publications":
# [...]} in JSON (one entry per entity, sorted), published once they all exist. A lockstep
# puma_sim names the nodes it waits for (lockstep_wait_for) and holds state 0 until each has
# announced itself and its subscriptions to the simulator's topics are matched: no subscriber
# counts to keep in step with the nodes' code. A recorder reads the simulator's publications
# from it (BagRecorder ready_for).
READY_TOPIC = "~/ready"
# puma_launch gives each run an id in this environment variable; a node's ~/ready carries it
# ("run"), so that the launcher tells its own run's nodes from a stale run's of the same names
RUN_ID_ENV = "PUMA_RUN_ID"


def announce_ready(node, publisher=None):
    """Publish the ``~/ready`` announcement of ``node`` and return the publisher (pass it again
    to announce a change)."""
    if publisher is None:
        publisher = node.create_publisher(String, READY_TOPIC, LATCHED_QOS)
    topics = {"subscriptions": sorted(sub.topic_name for sub in node.subscriptions),
              "publications": sorted(pub.topic_name for pub in node.publishers)}
    if os.environ.get(RUN_ID_ENV):
        topics["run"] = os.environ[RUN_ID_ENV]
    publisher.publish(String(data=json.dumps(topics)))
    return publisher


def ready_topics(data: str) -> dict:
    """A ``~/ready`` announcement as {"subscriptions": [...], "publications": [...]}."""
    try:
        topics = json.loads(data)
    except ValueError:
        return {"subscriptions": [], "publications": []}
    return {key: list(topics.get(key, [])) for key in ("subscriptions", "publications")}


def integer_overrides_as_doubles(node, defaults):
    """Start-up values (``-p rate_hz:=1000``, a params file's ``6``) that are integers where the
    parameter is a double (a float default; a list of floats for an array) become doubles before
    the parameters are declared, as a set at run time does through the nodes' pre-set callbacks.
    rclpy keeps the start-up values in ``Node._parameter_overrides`` until declaration."""
    overrides = node._parameter_overrides  # noqa: SLF001 (no public hook before declaration)
    for name, default in defaults.items():
        override = overrides.get(name)
        if override is None:
            continue
        if isinstance(default, float) and override.type_ == Parameter.Type.INTEGER:
            overrides[name] = Parameter(name, Parameter.Type.DOUBLE, float(override.value))
        elif (isinstance(default, (list, tuple)) and default
              and all(isinstance(v, float) for v in default)
              and override.type_ == Parameter.Type.INTEGER_ARRAY):
            overrides[name] = Parameter(name, Parameter.Type.DOUBLE_ARRAY,
                                        [float(v) for v in override.value])


def set_thread_priority(priority: int, logger, whole_process=False) -> bool:
    """Run the calling thread under SCHED_FIFO at ``priority`` (1-99; 0 leaves it as it is), as
    ros2_control's controller_manager does with its thread_priority; without the permission
    (root, CAP_SYS_NICE or an rtprio limit) warn and carry on at normal priority.

    ``whole_process``: every thread of the process too, the middleware's receive and event
    threads above all: a loop thread at real-time priority still waits for its messages, and
    under a CPU hog those threads, at normal priority, delay each one by tens of milliseconds.
    Threads started later inherit the policy of the thread that starts them."""
    if priority <= 0:
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (OSError, AttributeError) as exc:
        logger.warning(f"thread_priority {priority}: SCHED_FIFO refused ({exc}); running at "
                       "normal priority (grant CAP_SYS_NICE or an rtprio limit to use it)")
        return False
    others = 0
    if whole_process:
        for task in os.listdir("/proc/self/task"):
            try:
                os.sched_setscheduler(int(task), os.SCHED_FIFO, os.sched_param(priority))
                others += 1
            except OSError:  # a thread that ended meanwhile
                pass
        others -= 1  # the calling thread was counted again
    suffix = f", and the process's {others} other threads" if whole_process else ""
    logger.info(f"loop thread runs SCHED_FIFO at priority {priority}{suffix}")
    return True


@contextlib.contextmanager
def interrupts_ignored():
    """SIGINT ignored inside (main thread only; the previous handler is put back after): once a
    node stops, a second SIGINT must not cut its exit work (the statistics, a bag) short. rclpy's
    handler shuts the context down, which ends the loop, and then passes the same SIGINT on to
    Python, whose KeyboardInterrupt could land in the middle of that work."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler if previous is None else previous)


def run_with_spinner(node, loop, on_exit=None) -> int:
    """Run ``loop()`` (a node's own input loop) in this thread while an executor in a second
    thread serves the node's callbacks (parameters, services); Ctrl-C or an external shutdown
    end both. Then ``on_exit()``, and the node is torn down. Returns loop()'s code, 0 if None."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    spinner = threading.Thread(target=_spin, args=(executor,), daemon=True)
    spinner.start()
    code = 0
    try:
        code = loop() or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:  # an rcl call (publish, take, wait) that raced a signal's shutdown
        if node.context.ok():
            raise
    finally:
        with interrupts_ignored():
            if on_exit is not None:
                on_exit()
            executor.shutdown(timeout_sec=1.0)
            spinner.join(timeout=2.0)
            node.destroy_node()
            rclpy.try_shutdown()
    return code


def _spin(executor):
    try:
        executor.spin()
    except ExternalShutdownException:
        pass
    except (RuntimeError, TypeError, AttributeError):
        if executor.context.ok():  # a failure of its own, not the shutdown racing the spin
            raise


class BackgroundNode:
    """An rclpy node on a context (and domain) of its own, spun by a daemon thread: for a tool or
    a test that listens while its own thread does something else (the launcher's done listener,
    the benchmark's statistics, the tests' probes). It installs no signal handlers: the owner
    keeps Ctrl-C. ``node_options`` go to rclpy.create_node."""

    def __init__(self, name, domain_id=None, spin_period=0.1, **node_options):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context, **node_options)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spin_period = spin_period
        self._running = True
        self._thread = threading.Thread(target=self._spin_loop, daemon=True)
        self._thread.start()

    def _spin_loop(self):
        while self._running and self.context.ok():
            self.executor.spin_once(timeout_sec=self._spin_period)

    def close(self):
        self._running = False
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def spin_until_shutdown(node) -> int:
    """Spin ``node`` until Ctrl-C or an external shutdown, then tear it down; returns 0."""
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # a take the SIGINT handler's shutdown interrupted fails in pybind11 ("Unable to convert
        # call argument '0' to Python object", seen under load at a launcher's stop): a shutdown,
        # not an error; any other RuntimeError is one
        if node.context.ok():
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


_ROS_TYPES = {"bool": Parameter.Type.BOOL, "int": Parameter.Type.INTEGER,
              "float": Parameter.Type.DOUBLE, "str": Parameter.Type.STRING,
              "float_list": Parameter.Type.DOUBLE_ARRAY, "str_list": Parameter.Type.STRING_ARRAY}


def parameter_descriptor(spec) -> ParameterDescriptor:
    """The ROS descriptor of a parameters.ParameterSpec: description, read-only, the range of a
    bounded number (what `ros2 param describe` and the view's sliders show), the rest in words."""
    descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only,
                                     additional_constraints=spec.constraints())
    if spec.low is not None and spec.high is not None:
        if spec.type == "float":
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
        elif spec.type == "int":
            descriptor.integer_range = [IntegerRange(
                from_value=int(spec.low), to_value=int(spec.high), step=1)]
    return descriptor


def declare_parameters(node, specs, defaults=None, dof=None) -> dict:
    """Declare ``specs`` on ``node`` and return every value, checked against its spec.

    ``defaults``: {name: value} over the specs' own (the robot's values for FromRobot defaults and
    its gains). Start-up values that are integers where the spec says double become doubles
    (`-p rate_hz:=1000`, a params file's ``6``); an empty list default is declared with dynamic
    typing (an empty array has no element type in ROS). ParameterError names a bad value."""
    defaults = defaults or {}
    overrides = node._parameter_overrides  # noqa: SLF001 (no public hook before declaration)
    values = {}
    for spec in specs:
        default = spec.coerce(defaults[spec.name]) if spec.name in defaults \
            else spec.resolved_default()
        override = overrides.get(spec.name)
        if override is not None:
            coerced = spec.coerce(override.value)
            if coerced is not override.value and spec.type in ("float", "float_list"):
                overrides[spec.name] = Parameter(spec.name, _ROS_TYPES[spec.type], coerced)
        descriptor = parameter_descriptor(spec)
        if isinstance(default, list) and not default:
            descriptor.dynamic_typing = True
        try:
            value = node.declare_parameter(spec.name, default, descriptor).value
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            given = overrides.get(spec.name)
            reason = spec.check(spec.coerce(given.value), dof) if given is not None else None
            raise ParameterError(f"{spec.name}: {reason or exc} ({spec.description})") from exc
        value = spec.coerce(value)
        reason = spec.check(value, dof)
        if reason:
            raise ParameterError(f"{spec.name}: {reason} ({spec.description})")
        values[spec.name] = value
    return values


def declare_robot_parameters(node, specs, defaults=None):
    """(config, robot model) of a node whose specs start with ``robot``: the robot's model file
    is loaded first, then every other parameter declared with its default from the robot (and
    ``defaults(model)``, e.g. the robot's gains, over them). ParameterError names a bad value."""
    from puma_force_control.robots import load_robot

    robot = declare_parameters(node, specs[:1])["robot"]
    try:
        model = load_robot(robot)
    except (FileNotFoundError, ValueError) as exc:
        raise ParameterError(f"robot: {exc}") from exc
    resolved = {spec.name: spec.resolved_default(model) for spec in specs[1:]}
    resolved.update(defaults(model) if defaults else {})
    return {"robot": robot, **declare_parameters(node, specs[1:], resolved, dof=model.dof)}, model


class LiveParameters:
    """Live changes of declared specs: integers become doubles where the spec says double
    (`param set hybrid.kp 10`), each value is checked against its spec, then ``validate(values)``
    (the node's checks across parameters: a reason or '') and ``apply(values)``; a refused change
    leaves everything as it was and says why."""

    def __init__(self, node, specs, validate, apply, dof=None, lock=None):
        self._specs = {spec.name: spec for spec in specs}
        self._validate, self._apply, self._dof = validate, apply, dof
        self._lock = lock or threading.Lock()
        node.add_pre_set_parameters_callback(self._as_declared)
        node.add_on_set_parameters_callback(self._on_set)

    def _as_declared(self, parameters):
        out = []
        for p in parameters:
            spec = self._specs.get(p.name)
            if spec is not None and spec.type in ("float", "float_list"):
                value = spec.coerce(p.value)
                if value is not p.value:
                    p = Parameter(p.name, _ROS_TYPES[spec.type], value)
            out.append(p)
        return out

    def _on_set(self, parameters):
        values = {}
        for p in parameters:
            spec = self._specs.get(p.name)
            if spec is None:
                continue
            value = spec.coerce(p.value)
            reason = spec.check(value, self._dof)
            if reason:
                return SetParametersResult(successful=False, reason=f"{p.name}: {reason}")
            values[p.name] = value
        with self._lock:
            reason = self._validate(values) if values else ""
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            if values:
                self._apply(values)
        return SetParametersResult(successful=True)


def main_with_help(argv, executable, summary, specs) -> bool:
    """Print ``--help`` (the node's parameters) and return True if it was asked for."""
    if not wants_help(argv if argv is not None else sys.argv):
        return False
    print(help_text(executable, summary, specs))
    return True
