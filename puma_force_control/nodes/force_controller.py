"""force_controller: the laws of puma_force_control.control behind one rclpy node.

Each /joint_states message is answered by exactly one /effort_controller/commands message, computed
from the inputs stamped for that joint state's time (sim time): the F/T sample with the same stamp
and the reference the ReferenceBuffer has for that time. If one is still missing the answer waits
for it, at most ``input_wait_timeout`` seconds of wall time; then the node answers with a hold
command (gravity compensation and PD to the position where the hold began), warns, and treats that
input as stale: until it delivers again, joint states lacking it are answered with the hold at
once. A lockstep simulator therefore never waits in vain, and the data of a lockstep run never
depend on message timing.

Late inputs in real time: a newer joint state that comes while one waits shows that the inputs
lag the simulator (a lockstep simulator sends the next state only after the answer). The newest
state is then answered at once with what is there, and the older one dropped: the newest F/T
sample up to its stamp, and the reference held at its last sample if the horizon ran dry (its
pose at rest, the last desired force); the hold command only if an input never came at all. So
the node is never silent for longer than the simulator's state period, far below its watchdog.

A joint state whose stamp was answered already (a lockstep simulator publishes a state again when
its answer is missing: one published before its reader matched is lost) gets the same answer
again, without running the law a second time.

On start-up the node announces its topics on the latched ~/ready
(ros_common.announce_ready); a lockstep puma_sim names it in ``lockstep_wait_for``.

Parameters (all live; refused changes leave everything as it was, with the reason in the result):
``algorithm`` (switches bumplessly at the next joint state: the new law starts from the state that
reproduces the last command), ``<law>.<gain>`` for every law (control.ALGORITHMS[law].GAINS),
``inner_loop.wn``, ``inner_loop.zeta``, ``error_mapping`` (ik | jacobian_inverse),
``selected_axes`` (force-controlled world axes, e.g. "x"; empty: the non-zero axes of the desired
force), ``tool_inertia_compensation`` (F is the F/T reading minus the tool's weight and, if true,
its inertial force: see force_sensing), ``ft_lowpass_hz`` (the sensor's own low-pass, which the
compensation must match), ``max_contact_force`` (|F| above it: back off along F
until it is 10 % lower), ``ft_max_age`` (realtime: answer with a slightly older F/T sample rather
than wait for a late one), ``input_wait_timeout`` and ``stale_timeout`` (a sim-time gap between
joint states longer than this restarts the law from the current state; a sim reset, which moves
the clock by one step only, is caught as a discontinuity of the joint angles instead).
Read-only: ``thread_priority`` (SCHED_FIFO priority of the input loop and the process's other
threads, the middleware's; 0 = normal scheduling).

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

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                 SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from trajectory_msgs.msg import MultiDOFJointTrajectory

from puma_force_control.control import ALGORITHMS, ControlCycle
from puma_force_control.control.base import ERROR_MAPPINGS, INNER_LOOP_GAINS
from puma_force_control.reference_buffer import ReferenceBuffer, Waypoint
from puma_force_control.robot import PumaModel
from puma_force_control.ros_common import (CONTROL_QOS, JOINT_NAMES, LATCHED_QOS, REFERENCE_QOS,
                                           CallerPolled, SubscriptionPoller, announce_ready,
                                           fill_pose, fill_wrench, integer_overrides_as_doubles,
                                           polled_callback, run_with_spinner,
                                           set_thread_priority)
from puma_force_control.rotations import quaternion_to_matrix

WORLD = "world"
AXES = "xyz"
WATCHDOG_PERIOD = 0.02  # s of wall time: deferred answers are checked at least this often
WARN_PERIOD = 2.0
SILENCE_REPORT = 2.0  # s of wall time without a joint state before saying so

NODE_PARAMETERS = {
    # name: (default, description, (low, high) or the allowed strings)
    **{f"inner_loop.{key}": (spec.default, spec.description, (spec.low, spec.high))
       for key, spec in INNER_LOOP_GAINS.items()},
    "error_mapping": ("ik", "Cartesian reference to joint space: ik (thesis) | jacobian_inverse",
                      ERROR_MAPPINGS),
    "selected_axes": ("", "force-controlled world axes, e.g. 'x' or 'xy'; empty: the non-zero "
                      "axes of the desired force", None),
    "tool_inertia_compensation": (True, "remove the tool's inertial force m_t a_c from the F/T "
                                  "reading too, not only its weight", None),
    "max_contact_force": (100.0, "|F| above which the tool backs off along F (N)", (0.0, 1e4)),
    "ft_lowpass_hz": (0.0, "cut-off of the F/T sensor's own first-order low-pass (Hz), e.g. "
                      "puma_sim's ft_lowpass_hz: the tool compensation filters its model term "
                      "the same way; 0 = the sensor does not filter", (0.0, 1e5)),
    "ft_max_age": (0.0, "a joint state whose own F/T sample is late may be answered with the "
                   "newest earlier one at most this old (s of sim time); 0 = only the sample with "
                   "the joint state's stamp (deterministic, for lockstep)", (0.0, 1.0)),
    "input_wait_timeout": (0.5, "longest wall time an answer waits for its F/T sample and "
                           "reference (s)", (0.001, 60.0)),
    "stale_timeout": (0.1, "a sim-time gap between joint states longer than this restarts the "
                      "law (s)", (0.001, 3600.0)),
}


def _descriptor(description, bounds=None, dynamic=False):
    d = ParameterDescriptor(description=description, dynamic_typing=dynamic)
    if isinstance(bounds, tuple) and all(isinstance(b, float) for b in bounds):
        d.floating_point_range = [
            FloatingPointRange(from_value=bounds[0], to_value=bounds[1], step=0.0)]
    elif bounds:
        d.additional_constraints = "one of: " + ", ".join(bounds)
    return d


def _parse_axes(text: str):
    """'xz' -> [1, 0, 1]; '' -> None (from the desired force); ValueError otherwise."""
    text = text.strip().lower()
    if not text:
        return None
    if any(c not in AXES for c in text) or len(set(text)) != len(text):
        raise ValueError(f"selected_axes must be letters of 'xyz' (each once) or empty, "
                         f"got {text!r}")
    return np.array([1.0 if a in text else 0.0 for a in AXES])


def _gain_value(value):
    """A per-axis parameter arrives as any array type (an empty one types as bytes)."""
    return list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else value


class ForceController(Node):
    def __init__(self, algorithm="admittance"):
        super().__init__("force_controller")
        integer_overrides_as_doubles(self, {
            **{name: spec[0] for name, spec in NODE_PARAMETERS.items()},
            **{f"{law}.{key}": float(spec.default) for law, cls in ALGORITHMS.items()
               for key, spec in cls.GAINS.items() if not spec.per_axis}})
        self._declare_parameters(algorithm)
        self._thread_priority = self.declare_parameter("thread_priority", 0, ParameterDescriptor(
            description="SCHED_FIFO priority of the input loop and the process's other threads, "
            "the middleware's (1-99, needs CAP_SYS_NICE or an rtprio limit); 0 = normal "
            "scheduling", read_only=True,
            integer_range=[IntegerRange(from_value=0, to_value=99)])).value
        values = {name: self.get_parameter(name).value for name in self._parameter_names}
        reason = self._validate(values)
        if reason:
            raise ValueError(f"invalid parameters: {reason}")

        self.cycle = ControlCycle(
            PumaModel(), values["algorithm"],
            law_gains={name: self._gains_of(name, values) for name in ALGORITHMS},
            wn=values["inner_loop.wn"], zeta=values["inner_loop.zeta"],
            error_mapping=values["error_mapping"],
            tool_inertia_compensation=values["tool_inertia_compensation"],
            max_contact_force=values["max_contact_force"], stale_timeout=values["stale_timeout"],
            ft_lowpass_hz=values["ft_lowpass_hz"], logger=self.get_logger())
        self.model, self.inner, self.laws = self.cycle.model, self.cycle.inner, self.cycle.laws
        self._selection = _parse_axes(values["selected_axes"])
        self._wait_timeout = values["input_wait_timeout"]
        self._ft_max_age_ns = round(values["ft_max_age"] * 1e9)
        self._published_algorithm = None
        self._reported = {}            # problem -> wall time of its last error message
        self.buffer = ReferenceBuffer()

        self._joint_names = None
        self._joint_index = None
        self._pending = None           # (t_ns, q, qd), the latest unanswered joint state
        self._pending_since = None     # wall time the oldest unanswered joint state arrived
        self._superseded = False       # a newer joint state came while one waited (real time)
        self._answered = None          # (t_ns, command data) of the last answer
        self._ft = {}                  # stamp ns -> F/T force reading (sensor frame)
        self._stale = set()            # inputs that timed out and have not delivered since
        self._last_state_wall = None
        self._silence_reported = False
        self._ik_failures = 0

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
        self.add_pre_set_parameters_callback(self._integers_as_doubles)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._publish_algorithm()
        self._ready_pub = announce_ready(self)
        self.get_logger().info(f"force_controller ready, algorithm {self.cycle.algorithm}")

    # -- parameters ------------------------------------------------------------------------------
    def _declare_parameters(self, algorithm):
        names = ["algorithm"]
        self.declare_parameter("algorithm", algorithm, _descriptor(
            "active control law, switched bumplessly", tuple(ALGORITHMS)))
        for name, (default, description, bounds) in NODE_PARAMETERS.items():
            self.declare_parameter(name, default, _descriptor(description, bounds))
            names.append(name)
        for law_name, cls in ALGORITHMS.items():
            for key, spec in cls.GAINS.items():
                name = f"{law_name}.{key}"
                if spec.per_axis:
                    # dynamic typing: an empty array has no element type ([] declares as bytes)
                    descriptor = _descriptor(
                        f"{spec.description}; each in [{spec.low}, {spec.high}]", dynamic=True)
                    self.declare_parameter(name, list(spec.default), descriptor)
                else:
                    bounds = (float(spec.low), float(spec.high))
                    self.declare_parameter(name, float(spec.default),
                                           _descriptor(spec.description, bounds))
                names.append(name)
        self._parameter_names = names

    @staticmethod
    def _gains_of(law_name, values):
        prefix = law_name + "."
        return {name[len(prefix):]: _gain_value(value) for name, value in values.items()
                if name.startswith(prefix)}

    def _validate(self, values) -> str:
        """'' if ``values`` (name -> value, a subset) can be applied together, else why not."""
        for name, value in values.items():
            if name not in self._parameter_names:
                continue
            if name == "algorithm":
                if value not in ALGORITHMS:
                    return f"unknown algorithm {value!r}: one of {', '.join(ALGORITHMS)}"
            elif name == "error_mapping":
                if value not in ERROR_MAPPINGS:
                    return f"unknown error_mapping {value!r}: one of {', '.join(ERROR_MAPPINGS)}"
            elif name == "selected_axes":
                try:
                    _parse_axes(value)
                except (ValueError, AttributeError) as exc:
                    return str(exc)
            elif name in NODE_PARAMETERS and isinstance(NODE_PARAMETERS[name][0], float):
                low, high = NODE_PARAMETERS[name][2]
                if not (isinstance(value, float) and low <= value <= high):
                    return f"{name} must be a number in [{low}, {high}], got {value!r}"
        for law_name, cls in ALGORITHMS.items():
            gains = self._gains_of(law_name, values)
            if not gains:
                continue
            law = getattr(self, "laws", {}).get(law_name)
            reason = cls.validate_gains(gains, law.gains if law else None)
            if reason:
                return reason
        return ""

    def _integers_as_doubles(self, parameters):
        """`param set ... hybrid.kp 10` sends an integer: make it the declared double (and an
        integer array a double array for the per-axis gains) before rclpy checks the type."""
        converted = []
        for p in parameters:
            if p.name in self._parameter_names:
                declared = self.get_parameter(p.name).type_
                if p.type_ == Parameter.Type.INTEGER and declared == Parameter.Type.DOUBLE:
                    p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                elif p.type_ == Parameter.Type.INTEGER_ARRAY and p.name.endswith("_axes"):
                    p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in p.value])
            converted.append(p)
        return converted

    def _on_set_parameters(self, parameters):
        with self._lock:
            return self._apply_parameters(parameters)

    def _apply_parameters(self, parameters):
        values = {p.name: p.value for p in parameters}
        reason = self._validate(values)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        for law_name, law in self.laws.items():
            gains = self._gains_of(law_name, values)
            if gains:
                law.set_gains(**gains)
        if any(k in values for k in ("inner_loop.wn", "inner_loop.zeta", "error_mapping")):
            self.inner.configure(values.get("inner_loop.wn"), values.get("inner_loop.zeta"),
                                 values.get("error_mapping"))
        if "selected_axes" in values:
            self._selection = _parse_axes(values["selected_axes"])
        cycle = self.cycle
        cycle.max_contact_force = values.get("max_contact_force", cycle.max_contact_force)
        self._wait_timeout = values.get("input_wait_timeout", self._wait_timeout)
        if "ft_max_age" in values:
            self._ft_max_age_ns = round(values["ft_max_age"] * 1e9)
        cycle.stale_timeout = values.get("stale_timeout", cycle.stale_timeout)
        if "ft_lowpass_hz" in values:
            cycle.sensing.lowpass_hz = values["ft_lowpass_hz"]
        cycle.tool_inertia_compensation = values.get("tool_inertia_compensation",
                                                     cycle.tool_inertia_compensation)
        if "algorithm" in values:
            cycle.switch(values["algorithm"])
        return SetParametersResult(successful=True)

    # -- the input loop --------------------------------------------------------------------------
    def run(self):
        """Take inputs and answer joint states until shutdown (the node's main thread)."""
        set_thread_priority(self._thread_priority, self.get_logger(), whole_process=True)
        poller = self._poller
        while rclpy.ok(context=self.context):
            # wall time on purpose: in lockstep, sim time stands still while an answer waits
            ready = poller.wait(WATCHDOG_PERIOD)
            with self._lock:
                if ready:
                    self._take(self._inputs)
                    if self._pending is not None:
                        # the F/T sample (or reference) of a joint state that came while the
                        # others were handled is often in by now: take it before deferring
                        self._take(self._inputs[:-1])
                    # once per wake-up: of joint states queued meanwhile only the newest counts
                    self._try_answer()
                self._watchdog()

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

    def _on_joint_state(self, msg: JointState):
        if msg.name != self._joint_names:
            names = list(msg.name)
            missing = [n for n in JOINT_NAMES if n not in names]
            if missing:
                self._drop("joint state", "missing joints", f": {', '.join(missing)}")
                return
            self._joint_names = names
            self._joint_index = [names.index(n) for n in JOINT_NAMES]
        n = len(self._joint_names)
        if len(msg.position) != n or len(msg.velocity) not in (0, n):
            self._drop("joint state", "array lengths", f": {n} names, {len(msg.position)} "
                       f"positions, {len(msg.velocity)} velocities")
            return
        idx = self._joint_index
        q = np.array([msg.position[i] for i in idx])
        qd = np.array([msg.velocity[i] for i in idx]) if len(msg.velocity) else np.zeros(6)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            self._drop("joint state", "non-finite position or velocity")
            return
        now = time.monotonic()
        self._last_state_wall = now
        self._silence_reported = False
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self._answered is not None and t_ns == self._answered[0]:
            # published again (its answer was missing): the same answer, the law not run twice
            self._command.data = self._answered[1]
            self.command_pub.publish(self._command)
            self.get_logger().info(f"joint state of t={t_ns * 1e-9:.3f} s again: sent the same "
                                   "answer again", throttle_duration_sec=WARN_PERIOD)
            return
        if self._pending is None:
            self._pending_since = now
        elif t_ns != self._pending[0]:
            # only in real time (a lockstep simulator waits): the newest state is answered now
            self._superseded = True
        self._pending = (t_ns, q, qd)

    def _on_ft(self, msg: WrenchStamped):
        f = msg.wrench.force
        if not all(math.isfinite(v) for v in (f.x, f.y, f.z)):
            self._drop("F/T sample", "non-finite force")
            return
        self._ft[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = (f.x, f.y, f.z)
        if len(self._ft) > 1000:  # nobody asked for these (no joint states): keep the newest
            for key in sorted(self._ft)[:-100]:
                del self._ft[key]
        self._stale.discard("F/T sample")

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
        self._stale.discard("reference")

    def _on_wrench(self, msg: WrenchStamped):
        f = msg.wrench.force
        if not all(math.isfinite(v) for v in (f.x, f.y, f.z)):
            self._drop("desired wrench", "non-finite force")
            return
        stamp = msg.header.stamp
        self.buffer.add_force(stamp.sec * 1_000_000_000 + stamp.nanosec, (f.x, f.y, f.z))
        self._stale.discard("reference")

    def _watchdog(self):
        now = time.monotonic()
        if self._pending is not None and now - self._pending_since > self._wait_timeout:
            missing = self._missing(self._pending[0])
            self._stale.update(missing)
            t = self._pending[0] * 1e-9
            what = "reference horizon ran dry" if "reference" in missing else "no F/T sample"
            if len(missing) == 2:
                what += " (and no F/T sample)"
            self.get_logger().warning(
                f"{what} at t={t:.3f} s: nothing within {self._wait_timeout} s, holding position",
                throttle_duration_sec=WARN_PERIOD)
            self._answer(hold=True)
        elif (self._last_state_wall is not None and not self._silence_reported
              and now - self._last_state_wall > SILENCE_REPORT):
            self._silence_reported = True
            self.get_logger().info(
                f"no joint state for {SILENCE_REPORT} s (simulator paused or stopped?)")

    # -- the control cycle -----------------------------------------------------------------------
    def _ft_stamp(self, t_ns):
        """The stamp of the F/T sample that goes with the joint state of t_ns, or None."""
        if t_ns in self._ft:
            return t_ns
        if self._ft_max_age_ns > 0:
            earlier = [s for s in self._ft if t_ns - self._ft_max_age_ns <= s < t_ns]
            if earlier:
                return max(earlier)
        return None

    def _missing(self, t_ns):
        missing = []
        if self._ft_stamp(t_ns) is None:
            missing.append("F/T sample")
        if not self.buffer.covers(t_ns * 1e-9):
            missing.append("reference")
        return missing

    def _try_answer(self):
        if self._pending is None:
            return
        missing = self._missing(self._pending[0])
        if not missing:
            self._answer(hold=False)
        elif self._stale.issuperset(missing):
            self._answer(hold=True)
        elif self._superseded:
            self._answer_late(missing)

    def _answer_late(self, missing):
        """Real time, inputs behind the joint states: answer the newest state now with the newest
        F/T sample and the reference held (module docstring); the hold if one never came."""
        t_ns = self._pending[0]
        ft_stamp = max((s for s in self._ft if s <= t_ns), default=None)
        if ft_stamp is None or not self.buffer.has_reference():
            self._answer(hold=True)
            return
        what = []
        if "F/T sample" in missing:
            what.append(f"an F/T sample {(t_ns - ft_stamp) * 1e-6:.1f} ms old")
        if "reference" in missing:
            what.append(f"the reference held at {self.buffer.end_time():.3f} s")
        self.get_logger().warning(
            f"inputs late at t={t_ns * 1e-9:.3f} s (joint states come faster): answering with "
            + " and ".join(what), throttle_duration_sec=WARN_PERIOD)
        self._answer(hold=False, ft_stamp=ft_stamp,
                     reference=self.buffer.sample_held(t_ns * 1e-9, self._selection))

    def _answer(self, hold, ft_stamp=None, reference=None):
        t_ns, q, qd = self._pending
        self._pending = None
        self._superseded = False
        t = t_ns * 1e-9
        if hold:
            torque = self.cycle.hold(t, q, qd)
        else:
            if reference is None:
                reference = self.buffer.sample(t, self._selection)
            ft = self._ft[self._ft_stamp(t_ns) if ft_stamp is None else ft_stamp]
            torque = self.cycle.step(t, q, qd, ft, reference)
        self._command.data = torque.tolist()
        self._answered = (t_ns, self._command.data)
        self.command_pub.publish(self._command)
        if self.cycle.algorithm != self._published_algorithm:
            self._publish_algorithm()
        if not hold:
            self._publish_diagnostics(t_ns, reference)
        if self.inner.failures != self._ik_failures:
            self._ik_failures = self.inner.failures
            self.get_logger().warning(
                f"modified reference unreachable at t={t:.3f} s ({self._ik_failures} cycles so "
                "far): keeping the last valid joint target", throttle_duration_sec=WARN_PERIOD)
        # the newest sample up to t_ns stays: with ft_max_age it may serve the next joint state
        used = [s for s in self._ft if s <= t_ns]
        for stamp in sorted(used)[:-1]:
            del self._ft[stamp]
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
    rclpy.init(args=args)
    try:
        node = ForceController(algorithm)
    except (ValueError, InvalidParameterValueException, InvalidParameterTypeException) as exc:
        print(f"force_controller: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    return run_with_spinner(node, node.run)


# one console script per law: the same node, starting with that law
main_stiffness = partial(main, algorithm="stiffness")
main_impedance = partial(main, algorithm="impedance")
main_admittance = partial(main, algorithm="admittance")
main_hybrid = partial(main, algorithm="hybrid")
main_hybrid_impedance = partial(main, algorithm="hybrid_impedance")
main_explicit_force = partial(main, algorithm="explicit_force")
main_implicit_force = partial(main, algorithm="implicit_force")
main_first_order_impedance = partial(main, algorithm="first_order_impedance")
