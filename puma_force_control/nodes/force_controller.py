"""force_controller: the laws of puma_force_control.control behind one rclpy node.

Each /joint_states message is answered by exactly one /effort_controller/commands message, from
the inputs stamped for that joint state's time (sim time): the F/T sample with the same stamp and
the reference the ReferenceBuffer has for that time. When to answer, wait, hold or answer a late
state with what is there is input_matching.InputMatcher's (ROS-free, its rules in its docstring);
the hold command is gravity compensation and PD to the position where the hold began. The data of
a lockstep run never depend on message timing.

The robot is the parameter ``robot`` (a model file, robots/): its joint names (the joint states
are matched by name), its kinematics and dynamics, its gains.

Service ``~/zero_ft_sensor`` (std_srvs/Trigger): tares the compensated F/T reading from the last
readings at rest (also while the node holds the arm, lacking a reference); refused, the reason in
the message, while in contact, moving or pressing (force_sensing.ForceTare has the rule;
``tare_at_start`` tares from the run's first readings instead).

On start-up the node announces its topics on the latched ~/ready
(ros_common.announce_ready); a lockstep puma_sim names it in ``lockstep_wait_for``.

Parameters (all live; refused changes leave everything as it was, with the reason in the result):
controller_config.controller_parameters lists them (``force_controller --help``): ``algorithm``
(switches bumplessly at the next joint state: the new law starts from the state that reproduces
the last command), ``<law>.<gain>`` for every law, the inner loop's ``wn`` and ``zeta``,
``error_mapping``, ``selected_axes``, the tool compensation, ``max_contact_force`` (|F| above it:
back off along F until it is 10 % lower; the latched ~/backoffs (std_msgs/UInt32) counts the
back-offs begun), ``ft_max_age``, ``input_wait_timeout`` and
``stale_timeout`` (a sim-time gap between joint states longer than this restarts the law from the
current state; a sim reset, which moves the clock by one step only, is caught as a discontinuity
of the joint angles instead; it is also the window of input_matching.StampGuard: a joint state
or desired wrench stamped farther from the run's clock is refused, never pruning the reference).
Read-only: ``robot``, ``thread_priority``.

The control cycle itself (sensing, over-force back-off, restart and bumpless switch) is
``control.ControlCycle``; this node adds parameters, stamp matching and deferral, message
conversion and publishing. Malformed messages (missing joints, short arrays, NaN, a trajectory
point without a transform or with a zero quaternion) are dropped with a throttled error.

Threading: ``run()`` (the main thread) takes the four input topics from its own rcl wait set
(ros_common.SubscriptionPoller) and answers; no executor sits between a joint state and its
command. An executor in a second thread serves the parameter services; a parameter change and a
control cycle exclude each other (one lock), so a cycle never sees half a change.
"""
import math
import sys
import threading
import time
from functools import partial
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String, UInt32
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

from puma_force_control.control import ALGORITHMS
from puma_force_control.controller_config import (
    SUMMARY,
    check_values,
    controller_parameters,
    gains_of,
    make_cycle,
    parse_axes,
    robot_defaults,
)
from puma_force_control.input_matching import HOLD, LATE, REPEAT, InputMatcher, StampGuard
from puma_force_control.reference_buffer import ReferenceBuffer, Waypoint
from puma_force_control.ros_common import (
    CONTROL_QOS,
    LATCHED_QOS,
    REFERENCE_QOS,
    CallerPolled,
    LiveParameters,
    SubscriptionPoller,
    announce_ready,
    declare_robot_parameters,
    fill_pose,
    fill_wrench,
    main_with_help,
    polled_callback,
    run_with_spinner,
    set_thread_priority,
)
from puma_force_control.rotations import quaternion_to_matrix

WORLD = "world"
WATCHDOG_PERIOD = 0.02  # s of wall time: deferred answers are checked at least this often
WARN_PERIOD = 2.0


class ForceController(Node):
    def __init__(self, algorithm="admittance"):
        super().__init__("force_controller")
        specs = controller_parameters(algorithm)
        values, self.model = declare_robot_parameters(self, specs, robot_defaults)
        self.cycle = make_cycle(values, self.model, logger=self.get_logger())
        self.inner, self.laws = self.cycle.inner, self.cycle.laws
        self._thread_priority = values["thread_priority"]
        self._selection = parse_axes(values["selected_axes"])
        self.buffer = ReferenceBuffer()
        self.matcher = InputMatcher(self.buffer, values["input_wait_timeout"],
                                    values["ft_max_age"])
        self.stamps = StampGuard(values["stale_timeout"])  # inputs far from the run's clock
        self._joint_names = None
        self._joint_index = None
        self._published_algorithm = None
        self._reported = {}            # problem -> wall time of its last error message
        self._ik_failures = 0
        self._sent = 0                 # commands sent (serve() returns after one)

        self._command = Float64MultiArray()
        self._pose_msg = PoseStamped()
        self._pose_msg.header.frame_id = WORLD
        self._error_msg = WrenchStamped()
        self._error_msg.header.frame_id = WORLD

        self.command_pub = self.create_publisher(
            Float64MultiArray, "/effort_controller/commands", CONTROL_QOS)
        self.algorithm_pub = self.create_publisher(String, "~/active_algorithm", LATCHED_QOS)
        self.reference_pub = self.create_publisher(PoseStamped, "~/modified_reference", CONTROL_QOS)
        self.error_pub = self.create_publisher(WrenchStamped, "~/force_error", CONTROL_QOS)
        # the count of max_contact_force back-offs, latched (a bag has the last): a run's fact
        self.backoffs_pub = self.create_publisher(UInt32, "~/backoffs", LATCHED_QOS)
        self._backoffs = 0
        self.backoffs_pub.publish(UInt32(data=0))
        # taken by run() in this order (joint states last): a joint state's other inputs first
        polled = CallerPolled()
        self._inputs = [
            (self.create_subscription(WrenchStamped, "/ft_sensor/wrench", polled_callback,
                                      CONTROL_QOS, callback_group=polled), self._on_ft),
            (self.create_subscription(WrenchStamped, "/reference/wrench", polled_callback,
                                      REFERENCE_QOS, callback_group=polled), self._on_wrench),
            (self.create_subscription(MultiDOFJointTrajectory, "/reference/trajectory",
                                      polled_callback, REFERENCE_QOS, callback_group=polled),
             self._on_trajectory),
            (self.create_subscription(JointState, "/joint_states", polled_callback, CONTROL_QOS,
                                      callback_group=polled), self._on_joint_state)]
        self._poller = SubscriptionPoller(self, [sub for sub, _ in self._inputs])
        self._lock = threading.Lock()  # a control cycle or a parameter change, never both
        LiveParameters(self, specs[1:], self._validate, self._apply, lock=self._lock)
        self.create_service(Trigger, "~/zero_ft_sensor", self._on_zero_ft_sensor)
        self._publish_algorithm()
        self._ready_pub = announce_ready(self)
        self.get_logger().info(f"force_controller ready: robot {self.model.name}, algorithm "
                               f"{self.cycle.algorithm}")

    # -- parameters ------------------------------------------------------------------------------
    def _validate(self, values) -> str:
        return check_values(values, self.laws)

    def _apply(self, values):
        """Live changes, all checked (LiveParameters holds the lock)."""
        for law_name, law in self.laws.items():
            gains = gains_of(law_name, values)
            if gains:
                law.set_gains(**gains)
        if any(k in values for k in ("inner_loop.wn", "inner_loop.zeta", "error_mapping")):
            self.inner.configure(values.get("inner_loop.wn"), values.get("inner_loop.zeta"),
                                 values.get("error_mapping"))
        if "selected_axes" in values:
            self._selection = parse_axes(values["selected_axes"])
        cycle = self.cycle
        cycle.max_contact_force = values.get("max_contact_force", cycle.max_contact_force)
        self.matcher.wait_timeout = values.get("input_wait_timeout", self.matcher.wait_timeout)
        self.matcher.ft_max_age = values.get("ft_max_age", self.matcher.ft_max_age)
        cycle.stale_timeout = values.get("stale_timeout", cycle.stale_timeout)
        self.stamps.window = cycle.stale_timeout
        if "ft_lowpass_hz" in values:
            cycle.sensing.lowpass_hz = values["ft_lowpass_hz"]
        cycle.tool_inertia_compensation = values.get("tool_inertia_compensation",
                                                     cycle.tool_inertia_compensation)
        cycle.zero.configure(values.get("tare_samples"), values.get("tare_max_force"),
                             values.get("tare_max_speed"), values.get("tare_at_start"))
        if "algorithm" in values:
            cycle.switch(values["algorithm"])

    def _on_zero_ft_sensor(self, request, response):
        """~/zero_ft_sensor: tare the compensated F/T reading (ControlCycle.tare: refused, with the
        reason in the message, while in contact, moving or pressing)."""
        with self._lock:
            response.success, response.message = self.cycle.tare()
        # rclpy refuses one call site logging at two severities: two calls
        if response.success:
            self.get_logger().info(f"zero_ft_sensor: {response.message}")
        else:
            self.get_logger().warning(f"zero_ft_sensor refused: {response.message}")
        return response

    # -- the input loop --------------------------------------------------------------------------
    def run(self):
        """Take inputs and answer joint states until shutdown (the node's main thread)."""
        set_thread_priority(self._thread_priority, self.get_logger(), whole_process=True)
        while rclpy.ok(context=self.context):
            self.serve(WATCHDOG_PERIOD)

    def serve(self, timeout: float) -> bool:
        """Take the inputs that come within ``timeout`` s (wall time) and answer; returns once a
        command went out (True) or the time is up. puma_container's simulator calls this in its
        own thread while it waits for a command."""
        deadline = time.monotonic() + timeout
        sent = self._sent
        while True:
            # wall time on purpose: in lockstep, sim time stands still while an answer waits
            ready = self._poller.wait(min(WATCHDOG_PERIOD, max(0.0, deadline - time.monotonic())))
            with self._lock:
                if ready:
                    self._take(self._inputs)
                    if self.matcher.pending:
                        # the F/T sample (or reference) of a joint state that came while the
                        # others were handled is often in by now: take it before deferring
                        self._take(self._inputs[:-1])
                    # once per wake-up: of joint states queued meanwhile only the newest counts
                    self._carry_out(self.matcher.decide())
                self._carry_out(self.matcher.watchdog())
            if self._sent != sent or time.monotonic() >= deadline:
                return self._sent != sent

    def _take(self, inputs):
        for sub, handler in inputs:
            while (msg := self._poller.take(sub)) is not None:
                handler(msg)

    # -- inputs ----------------------------------------------------------------------------------
    def _drop(self, what, problem, detail=""):
        """Refuse a malformed message: an error, at most once per WARN_PERIOD per problem."""
        now = time.monotonic()
        key = (what, problem)
        if now - self._reported.get(key, -math.inf) >= WARN_PERIOD:
            self._reported[key] = now
            self.get_logger().error(f"{what} dropped: {problem}{detail}")

    def _refuse_stamp(self, topic, t_ns, reason):
        """A message stamped far from the run's clock (StampGuard): a warning naming the topic
        and the stamp, at most once per WARN_PERIOD per topic and side (ahead, behind)."""
        now = time.monotonic()
        key = (topic, "stamp", "ahead" in reason)
        if now - self._reported.get(key, -math.inf) >= WARN_PERIOD:
            self._reported[key] = now
            self.get_logger().warning(f"{topic} stamped {t_ns * 1e-9:.6f} s: {reason}")

    def _on_joint_state(self, msg: JointState):
        if msg.name != self._joint_names:
            names = list(msg.name)
            missing = [n for n in self.model.joint_names if n not in names]
            if missing:
                self._drop("joint state", "missing joints", f": {', '.join(missing)}")
                return
            self._joint_names = names
            self._joint_index = [names.index(n) for n in self.model.joint_names]
        n = len(self._joint_names)
        if len(msg.position) != n or len(msg.velocity) not in (0, n):
            self._drop("joint state", "array lengths", f": {n} names, {len(msg.position)} "
                       f"positions, {len(msg.velocity)} velocities")
            return
        idx = self._joint_index
        q = np.array([msg.position[i] for i in idx])
        qd = (np.array([msg.velocity[i] for i in idx]) if len(msg.velocity)
              else np.zeros(self.model.dof))
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            self._drop("joint state", "non-finite position or velocity")
            return
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        reason = self.stamps.joint_state(t_ns)
        if reason:
            self._refuse_stamp("/joint_states", t_ns, reason)
            return
        self._carry_out(self.matcher.add_joint_state(t_ns, q, qd))

    def _on_ft(self, msg: WrenchStamped):
        f = msg.wrench.force
        if not all(math.isfinite(v) for v in (f.x, f.y, f.z)):
            self._drop("F/T sample", "non-finite force")
            return
        self.matcher.add_ft(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                            (f.x, f.y, f.z))
    def _on_trajectory(self, msg: MultiDOFJointTrajectory):
        if not msg.points:
            self._drop("trajectory", "no points", " (a horizon needs at least one; a single point "
                       "holds that pose)")
            return
        t0 = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        points = []
        for k, point in enumerate(msg.points):
            problem = _point_problem(point)
            if problem:
                self._drop("trajectory", problem, f" (point {k})")
                return
            tf = point.transforms[0]
            o = tf.rotation
            vel = point.velocities[0] if point.velocities else None
            acc = point.accelerations[0] if point.accelerations else None
            points.append(Waypoint(
                t0 + point.time_from_start.sec * 1_000_000_000 + point.time_from_start.nanosec,
                (tf.translation.x, tf.translation.y, tf.translation.z),
                quaternion_to_matrix((o.x, o.y, o.z, o.w)),
                *(_xyz(vel.linear), _xyz(vel.angular)) if vel else (None, None),
                *(_xyz(acc.linear), _xyz(acc.angular)) if acc else (None, None)))
        try:
            self.buffer.add_trajectory(points)
        except ValueError as exc:
            self._drop("trajectory", "refused", f": {exc}")
            return
        self.matcher.reference_arrived()

    def _on_wrench(self, msg: WrenchStamped):
        f = msg.wrench.force
        if not all(math.isfinite(v) for v in (f.x, f.y, f.z)):
            self._drop("desired wrench", "non-finite force")
            return
        stamp = msg.header.stamp
        t_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        reason = self.stamps.force(t_ns, (f.x, f.y, f.z), self.buffer)
        if reason is None:   # a replay of the force held there already
            return
        if reason:
            self._refuse_stamp("/reference/wrench", t_ns, reason)
            return
        self.buffer.add_force(t_ns, (f.x, f.y, f.z))
        self.matcher.reference_arrived()

    # -- the control cycle -----------------------------------------------------------------------
    def _carry_out(self, decision):
        """Send what the matcher decided (nothing for None; a log line for a notice)."""
        if decision is None:
            return
        if decision.kind == REPEAT:
            self._command.data = decision.command
            self.command_pub.publish(self._command)
            self._sent += 1
            self.get_logger().info(decision.message, throttle_duration_sec=WARN_PERIOD)
            return
        if not decision.kind:
            self.get_logger().info(decision.message)
            return
        if decision.message:
            self.get_logger().warning(decision.message, throttle_duration_sec=WARN_PERIOD)
        t_ns, q, qd = decision.t_ns, decision.q, decision.qd
        t = t_ns * 1e-9
        reference = None
        if decision.kind == HOLD:
            torque = self.cycle.hold(t, q, qd, ft_force=decision.ft)
        else:
            reference = (self.buffer.sample_held(t, self._selection) if decision.kind == LATE
                         else self.buffer.sample(t, self._selection))
            torque = self.cycle.step(t, q, qd, decision.ft, reference)
        self._command.data = torque.tolist()
        self.matcher.answered(t_ns, self._command.data)
        self.command_pub.publish(self._command)
        self._sent += 1
        if self.cycle.algorithm != self._published_algorithm:
            self._publish_algorithm()
        if self.cycle.backoffs != self._backoffs:
            self._backoffs = self.cycle.backoffs
            self.backoffs_pub.publish(UInt32(data=self._backoffs))
        if reference is not None:
            self._publish_diagnostics(t_ns, reference)
        if self.inner.failures != self._ik_failures:
            self._ik_failures = self.inner.failures
            self.get_logger().warning(
                f"modified reference unreachable at t={t:.3f} s ({self._ik_failures} cycles so "
                "far): keeping the last valid joint target", throttle_duration_sec=WARN_PERIOD)
        self.buffer.prune(t)

    def _publish_diagnostics(self, t_ns, reference):
        # filling and publishing them costs as much as the law: only when someone listens
        if (self.reference_pub.get_subscription_count() == 0
                and self.error_pub.get_subscription_count() == 0):
            return
        stamp = self._pose_msg.header.stamp
        stamp.sec, stamp.nanosec = divmod(t_ns, 1_000_000_000)
        fill_pose(self._pose_msg.pose, self.cycle.modified_position, reference.rotation)
        self.reference_pub.publish(self._pose_msg)
        self._error_msg.header.stamp = stamp
        fill_wrench(self._error_msg.wrench, self.cycle.force_error)
        self.error_pub.publish(self._error_msg)

    def _publish_algorithm(self):
        self._published_algorithm = self.cycle.algorithm
        self.algorithm_pub.publish(String(data=self._published_algorithm))


def _xyz(v):
    return (v.x, v.y, v.z)


def _point_problem(point) -> str:
    """'' if a MultiDOFJointTrajectoryPoint can be used, else what is wrong with it."""
    if not point.transforms:
        return "no transform"
    tf = point.transforms[0]
    o, p = tf.rotation, tf.translation
    values = [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
    for twist in (point.velocities[:1], point.accelerations[:1]):
        for v in twist:
            values += [*_xyz(v.linear), *_xyz(v.angular)]
    if not all(math.isfinite(v) for v in values):
        return "non-finite value"
    if not o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w > 1e-12:
        return "zero quaternion"
    return ""


def main(args=None, algorithm="admittance"):
    executable = Path(sys.argv[0]).name or "force_controller"
    if main_with_help(args, executable, SUMMARY, controller_parameters(algorithm)):
        return 0
    rclpy.init(args=args)
    try:
        node = ForceController(algorithm)
    except ValueError as exc:  # ParameterError, or gains the laws refuse together
        rclpy.logging.get_logger("force_controller").error(f"bad parameter: {exc}")
        rclpy.try_shutdown()
        return 2
    return run_with_spinner(node, node.run)


def __getattr__(name):
    """``main_<law>``: one console script per registered law (setup.py names them from the
    registry), the same node starting with that law."""
    law = name[len("main_"):] if name.startswith("main_") else None
    if law in ALGORITHMS:
        return partial(main, algorithm=law)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
