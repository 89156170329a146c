"""puma_sim: the PyBullet world (``puma_sim.world``) behind a thin rclpy node.

Topics (QoS ``ros_common.CONTROL_QOS``: reliable, keep-last 10, volatile, see docs/architecture.md;
/clock: reliable, keep-last 10, which rclpy's best-effort time-source subscription also matches):

    publishes   /joint_states (position, velocity, effort = torque applied in the step that led
                here), /ft_sensor/wrench (frame ft_sensor), /contact/wrench (ground-truth F, frame
                world, force at the tool tip, zero torque), /tip_pose (world): every step;
                /clock at ``clock_rate_hz`` (at the first control instant of each clock period,
                like gazebo's publish_rate: each /clock costs every use_sim_time node a callback);
                ~/statistics (diagnostic_msgs/DiagnosticStatus, latched, every second of wall time)
                The ground-truth topics (/contact/wrench, /tip_pose) are filled and published
                only while someone subscribes (a delivery costs ~0.1 ms of CPU here).
    subscribes  /effort_controller/commands (Float64MultiArray, one torque per joint in N m, in
                the order of the joint states)
    service     ~/reset (std_srvs/Trigger): back to the initial pose at the next step; time runs on

Every message of step k carries t_k = k / rate_hz (sim time; the sim itself never uses
use_sim_time); /joint_states is published last. The loop runs once per ``control_period`` (a
whole number of physics steps, default one): it publishes the state, takes the command and holds
it for the period (the zero-order hold of a digital servo, whose sample time is what limits the
force gains); between control instants nothing is published. A reset (service, or after a divergence) takes the
place of a step: the clock never goes back and no stamp repeats.

Modes
    lockstep  publish state k, wait for the one command that answers it, apply it for one control
              period.
              Deterministic: no timing reaches the data. State 0 goes out only once a /joint_states
              subscriber and a command publisher are matched and every node named in
              ``lockstep_wait_for`` is ready: it has announced its subscriptions on its latched
              ~/ready (ros_common.announce_ready) and those on this node's topics are matched
              (in realtime too, where it names nodes: the clock starts once they are ready).
              An answer missing for ``lockstep_timeout`` s of wall time is reported (and counted)
              and the state's F/T sample and joint state go out again, the same messages (a
              message published before its reader matched is lost; the controller answers a
              repeated stamp with its first answer); the sim keeps waiting. With ``duration`` the
              sim awaits the answer to its last state before exiting, so that none of it is
              lost.
    realtime  steps paced to the wall clock by the loop's own deadlines (rclpy timers jitter by
              tens of ms at 1 kHz): it waits for commands until each deadline minus BUSY_WAIT,
              then spins (with ``thread_priority`` it sleeps to the deadline: a real-time
              thread that spins starves the others, the recorder's). The last valid command is
              held. With no fresh command for ``command_timeout`` s of sim time the watchdog
              holds the arm where the commands stopped (q_w): tau = G(q) + K (q_w - q) - D qd,
              K = WN^2 diag M(q), D = 2 ZETA WN diag M(q), the controller's inner-loop gains, so
              a tool pressing a wall stays on it; above 80 % of ``max_contact_force`` it backs
              off along the surface normal.

Force bound (both modes, puma_sim/force_guard.py): from 90 % of ``max_contact_force``, where
the tip is or one look-ahead ahead at its velocity (a fast tip is held before it arrives), the sim
holds the arm and backs off along the surface normal to 80 %, then hands back to the commands;
the peak |F| and the steps above the bound are in the statistics (a launcher ends such a run
non-zero).

Threading: the physics loop runs in the main thread and takes the commands itself, from its own
rcl wait set (the command subscription's callback group is never served by an executor), so no
executor sits between a command's arrival and the step. An executor in a second thread serves
the reset service and the parameter services.

Bad input never stops the sim: a command with the wrong length or a NaN/inf is rejected and the
previous one held (in lockstep a rejected command does not answer the step: the sim waits on for
a valid one); finite torques beyond ``torque_limits`` are clamped, however large; a diverged
physics state is reset. Commands are taken only from the controller (puma_sim.command_owner:
its publisher gid, from the lockstep handshake or the first to send; allowed_command_publishers
and accept_any_command_publisher let others in); another publisher's are refused, named and
counted (foreign_commands), and never release a lockstep step.

Each case is logged (throttled, with counts) and counted in ~/statistics: steps, steps with a
fresh command / a held one / the watchdog's hold, rejected commands, clamped steps, missing-answer
reports and states published again (lockstep), missed deadlines and schedule restarts (realtime),
divergences, resets, and the achieved steps per second and real-time factor; in realtime also the
loop's own work per period (``loop_work_mean_us``: step, guard, publishing), and a warning each
second in which most deadlines were missed and that work took over half the period (the machine
cannot run that control period in real time, whatever the controller does). The same figures are
logged at exit.

One simulator per ROS domain: before it creates its own publishers the sim looks for
``STARTUP_DISCOVERY`` s for a /joint_states publisher (another puma_sim); if there is one it
exits with code 1, naming it. Discovery can take longer on a loaded machine, so each sim also
names itself and its start time in its latched ~/statistics (hardware_id, started_ns) and listens
to that topic: a sim that learns of one started before it stops there, exit code 1 (the older
one says that the newer one refused). Any other /joint_states publisher is reported (error, once
a second).
"""
import collections
import math
import os
import socket
import sys
import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.duration import Duration
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from puma_force_control.parameters import ParameterError
from puma_force_control.reporting import Reporter
from puma_force_control.ros_common import (
    CONTROL_QOS,
    LATCHED_QOS,
    CallerPolled,
    SubscriptionPoller,
    announce_ready,
    declare_robot_parameters,
    fill_pose,
    fill_wrench,
    gid_bytes,
    main_with_help,
    polled_callback,
    publisher_names,
    ready_topics,
    run_with_spinner,
    seconds_to_stamp,
    set_thread_priority,
)
from puma_sim import force_guard
from puma_sim.command_owner import CommandOwnership
from puma_sim.config import SIM_PARAMETERS, SUMMARY, check_config, make_world
from puma_sim.world import PhysicsDivergence

CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
BUSY_WAIT = 2.0e-4     # s: the realtime loop spins this last part of each period
MAX_LAG_PERIODS = 20   # realtime: further behind, the schedule restarts (no catch-up burst)
STATISTICS_PERIOD = 1.0
STARTUP_DISCOVERY = 0.3  # s of wall time to find another simulator before publishing
WAIT_SLICE = 0.1       # s: lockstep waits in slices, so that shutdown is noticed
RESET_WAIT = 2.0       # s: the reset service waits this long for the loop to apply the reset
LATENCY_SAMPLES = 100_000  # state -> command latencies kept for the statistics
# The command subscription's history: every publisher's messages share it (keep-last), so a
# flood from a refused publisher would push the controller's command out of a short one before
# the loop takes it; the loop takes every waiting message, so a deep one costs nothing otherwise
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10_000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

class AnotherSimulator(RuntimeError):
    """Another node publishes /joint_states on this ROS domain."""


class SimNode(Node):
    """Owns the world, the publishers and the command intake; ``run()`` is the physics loop."""

    def __init__(self):
        super().__init__("puma_sim")
        self.config, self.model = self._read_parameters()
        # puma_container: a function(timeout) that serves the controller in this thread while
        # the loop waits for commands (None: the controller is another process or thread)
        self.peer = None
        self._refuse_beside_another()
        self.world = make_world(self.config, self.model)
        self.report = Reporter(self.get_logger())
        self.counts = dict.fromkeys(
            ("steps", "fresh_command_steps", "held_command_steps", "watchdog_steps",
             "rejected_commands", "clamped_steps", "missing_answer_reports", "republished_states",
             "missed_deadlines", "schedule_restarts", "divergences", "resets",
             "published_states", "force_guard_steps", "force_bound_exceeded_steps"), 0)
        self.counts["peak_contact_force"] = 0.0
        # realtime: the loop's own work per period (step, guard, publishing), against the period
        self._work = [0.0, 0]            # s, periods: since the last statistics
        self._work_mean = None           # s, the last statistics period's mean
        self._window_missed = 0          # missed deadlines at the last statistics
        self._create_interfaces()
        self._ownership = self._command_ownership()
        self._command = np.zeros(self.model.dof)
        self._fresh = False              # a valid command arrived since the last step
        self._last_fresh_time = -math.inf
        # the hold of stale commands and the bound on the contact force (force_guard.py)
        self.guard = force_guard.ForceGuard(self.model, self.config["max_contact_force"],
                                            self.world.contact, self.world.surfaces,
                                            self.world.control_period)
        self._next_duplicate_check = 0.0
        self._instance = f"{socket.gethostname()}:{os.getpid()}"
        self._started_ns = time.time_ns()
        self._older = None               # another simulator that started before this one
        self._reset_requested = threading.Event()
        self._reset_done = threading.Event()
        self._start_wall = None
        self._next_clock_step = 0
        # state -> command latency: wall time from publishing a joint state to its first answer
        self._state_published_at = None
        self._latencies = collections.deque(maxlen=LATENCY_SAMPLES)
        self.create_subscription(DiagnosticStatus, "~/statistics", self._on_statistics,
                                 LATCHED_QOS)
        self.publish_statistics()        # latched at once: the name and start of this instance
        self._ready_pub = announce_ready(self)  # its topics, for a recorder (BagRecorder)

    # -- set-up ---------------------------------------------------------------------------------

    def _read_parameters(self):
        """(config, robot model): every SIM_PARAMETERS value, checked; ParameterError if bad."""
        config, model = declare_robot_parameters(self, SIM_PARAMETERS)
        if self.get_parameter("use_sim_time").value:
            raise ParameterError("use_sim_time must not be set on puma_sim: it is the clock")
        return check_config(config), model

    def _create_interfaces(self):
        self.clock_pub = self.create_publisher(Clock, "/clock", CLOCK_QOS)
        self.ft_pub = self.create_publisher(WrenchStamped, "/ft_sensor/wrench", CONTROL_QOS)
        self.contact_pub = self.create_publisher(WrenchStamped, "/contact/wrench", CONTROL_QOS)
        self.tip_pub = self.create_publisher(PoseStamped, "/tip_pose", CONTROL_QOS)
        self.joint_pub = self.create_publisher(JointState, "/joint_states", CONTROL_QOS)
        self.statistics_pub = self.create_publisher(DiagnosticStatus, "~/statistics", LATCHED_QOS)
        self.command_sub = self.create_subscription(
            Float64MultiArray, "/effort_controller/commands", polled_callback, COMMAND_QOS,
            callback_group=CallerPolled())
        self._poller = SubscriptionPoller(self, [self.command_sub])
        self.create_service(Trigger, "~/reset", self._on_reset)
        # pre-allocated messages, refilled every step
        self._clock_msg = Clock()
        self._ft_msg = WrenchStamped()
        self._ft_msg.header.frame_id = "ft_sensor"
        self._contact_msg = WrenchStamped()
        self._contact_msg.header.frame_id = "world"
        self._tip_msg = PoseStamped()
        self._tip_msg.header.frame_id = "world"
        self._joint_msg = JointState(name=list(self.model.joint_names))

    # -- the loop -------------------------------------------------------------------------------

    def run(self):
        """Step until shutdown or ``duration``; returns normally in both cases."""
        lockstep = self.config["mode"] == "lockstep"
        self.get_logger().info(
            f"{self.config['mode']} at {self.world.rate_hz:g} Hz, control period "
            f"{self.world.control_period * 1e3:g} ms, surface "
            f"{self.config['surface']}, k_SE = {self.world.contact.stiffness:.1f} N/m")
        set_thread_priority(self.config["thread_priority"], self.get_logger(),
                            whole_process=True)
        # lockstep; in real time too when peers are named (a recorder must not miss the start)
        if (lockstep or self.config["lockstep_wait_for"]) and not self._wait_for_peers():
            return 1 if self._older else 0
        if lockstep:
            self._ownership.handshake(self.config["lockstep_wait_for"])
        self._start_wall = time.perf_counter()
        self._next_statistics = self._start_wall + STATISTICS_PERIOD
        deadline = self._start_wall
        state = self.world.state
        woke = None
        while rclpy.ok(context=self.context):
            if self._beside_an_older_one():
                return 1
            self._publish(state)
            if self._finished(state):
                if lockstep:
                    self._await_last_answer()
                return
            if lockstep:
                if not self._wait_for_answer(state):
                    return 1 if self._beside_an_older_one() else 0
            else:
                if woke is not None:
                    self._work[0] += time.perf_counter() - woke
                    self._work[1] += 1
                deadline = self._pace(deadline)
                woke = time.perf_counter()
            state = self._advance(self._torque(state, lockstep))
            self._maybe_publish_statistics()

    def _await_last_answer(self):
        """Lockstep, before exiting: the answer to the last state shows that the controller got it
        (without it the process could exit before its last messages are delivered)."""
        self._take_commands(self.config["lockstep_timeout"])

    def _finished(self, state) -> bool:
        duration = self.config["duration"]
        return duration > 0.0 and state.time >= duration - 0.5 * self.world.dt

    def _wait_for_peers(self) -> bool:
        """Lockstep: hold state 0 until it can be answered and every node of lockstep_wait_for is
        ready (module docstring); False on shutdown or beside another simulator."""
        announced = {}  # node name -> the topics of its subscriptions
        readers = [self.create_subscription(
            String, f"{name}/ready", lambda msg, name=name: announced.__setitem__(
                name, ready_topics(msg.data)["subscriptions"]), LATCHED_QOS)
            for name in self.config["lockstep_wait_for"]]
        try:
            while rclpy.ok(context=self.context):
                self._report_another_simulator()
                if self._beside_an_older_one():
                    return False
                waiting = self._not_ready(announced)
                if not waiting:
                    return True
                self.report.info("peers", "lockstep: state 0 waits for " + "; ".join(waiting))
                time.sleep(0.01)
            return False
        finally:
            for reader in readers:
                self.destroy_subscription(reader)

    def _not_ready(self, announced) -> list:
        """What state 0 still waits for (empty: nothing)."""
        waiting = []
        if self.command_sub.get_publisher_count() == 0:
            waiting.append("an /effort_controller/commands publisher")
        if self.joint_pub.get_subscription_count() == 0:
            waiting.append("a /joint_states subscriber")
        publishers = {p.topic_name: p for p in (self.clock_pub, self.ft_pub, self.contact_pub,
                                                 self.tip_pub, self.joint_pub)}
        for name in self.config["lockstep_wait_for"]:
            if name not in announced:
                waiting.append(f"{name} (its ~/ready)")
                continue
            for topic in sorted(set(announced[name]) & set(publishers)):
                readers = [i for i in self.get_subscriptions_info_by_topic(topic)
                           if i.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL]
                mine = sum(_full_name(i) == name for i in readers)
                matched = publishers[topic].get_subscription_count()
                if mine < announced[name].count(topic) or matched < len(readers):
                    waiting.append(f"{name}'s {topic} subscription ({matched} of "
                                   f"{len(readers)} matched)")
        return waiting

    def _refuse_beside_another(self):
        """AnotherSimulator if a /joint_states publisher shows up within STARTUP_DISCOVERY (this
        node has none yet, so it is not this one)."""
        end = time.monotonic() + STARTUP_DISCOVERY
        while True:
            others = self._other_publishers()
            if others:
                raise AnotherSimulator(
                    f"another simulator publishes /joint_states on this ROS domain ({others}): "
                    "refusing to run beside it (their states would interleave); stop it or use "
                    "another ROS_DOMAIN_ID")
            if time.monotonic() >= end:
                return
            time.sleep(0.02)

    def _other_publishers(self) -> str:
        """The other nodes publishing /joint_states, or ''."""
        infos = self.get_publishers_info_by_topic("/joint_states")
        if len(infos) <= (1 if hasattr(self, "joint_pub") else 0):  # this node's, once it exists
            return ""
        names = sorted({"a node not named in the graph yet" if "_NODE_NAME_UNKNOWN_" in
                        i.node_name else _full_name(i) for i in infos})
        return ", ".join(names)

    def _report_another_simulator(self):
        """Once a second: another /joint_states publisher that appeared after the start."""
        now = time.monotonic()
        if now < self._next_duplicate_check:
            return
        self._next_duplicate_check = now + STATISTICS_PERIOD
        others = self._other_publishers()
        if others:
            self.report.error("duplicate", f"another /joint_states publisher on this ROS domain "
                              f"({others}): two simulators? The newer one should have refused")

    def _wait_for_answer(self, state) -> bool:
        """Lockstep: block until a command arrives (True); False on shutdown."""
        # wall time, not slices: a flood of refused commands wakes the wait far more often
        since = time.monotonic()
        while rclpy.ok(context=self.context):
            if self._take_commands(WAIT_SLICE):
                return True
            self._report_another_simulator()
            if self._older is not None:
                return False
            waited = time.monotonic() - since
            if waited >= self.config["lockstep_timeout"]:
                self.counts["missing_answer_reports"] += 1
                self.counts["republished_states"] += 1
                # lost if published before a reader matched: the same messages once more
                self.ft_pub.publish(self._ft_msg)
                self.joint_pub.publish(self._joint_msg)
                self.report.warning(
                    "missing", f"lockstep: no command answers the joint state of "
                    f"t = {state.time:.3f} s after {waited:.1f} s; published it again, waiting "
                    f"({self.counts['missing_answer_reports']} reports so far)")
                since = time.monotonic()
        return False

    def _pace(self, deadline) -> float:
        """Realtime: take commands until the next deadline, then return it."""
        deadline += self.world.control_period
        now = time.perf_counter()
        if now > deadline:
            self.counts["missed_deadlines"] += 1
            if now - deadline > MAX_LAG_PERIODS * self.world.control_period:
                self.counts["schedule_restarts"] += 1
                self.report.warning("lag", f"realtime: {now - deadline:.3f} s behind the wall "
                                    "clock; restarting the schedule")
                deadline = now
        # at real-time priority a wake-up is prompt, and a spinning thread would starve the
        # others of its core (the recorder's): it sleeps until the deadline
        busy_wait = 0.0 if self.config["thread_priority"] > 0 else BUSY_WAIT
        while (remaining := deadline - time.perf_counter() - busy_wait) > 0.0:
            self._take_commands(remaining)
        # the last part spins, and still takes a command that comes in it
        while time.perf_counter() < deadline:
            self._take_commands(0.0)
        return deadline

    def _take_commands(self, timeout) -> bool:
        """Wait up to ``timeout`` s for commands; take every one waiting. True if one was valid
        (it becomes the held command); a rejected one (NaN, wrong length: the held command stays)
        does not count, so in lockstep only a valid command releases a step.

        With a ``peer`` (puma_container: the controller in this process and thread), the peer
        serves its inputs first, for that time at most: once it answered, its command is on its
        way here (the middleware delivers it in tens of microseconds)."""
        if self.peer is not None:
            started = time.perf_counter()
            answered = self.peer(timeout)
            timeout = max(0.0, timeout - (time.perf_counter() - started)) if answered else 0.0
        if not self._poller.wait(timeout):
            return False
        received = False
        while (taken := self._poller.take_with_info(self.command_sub)) is not None:
            msg, info = taken
            # only the owner's valid commands answer a step (issue 19 HIGH 5, MED 8)
            if not self._from_owner(info) or not self._accept(msg.data):
                continue
            if self._state_published_at is not None:
                self._latencies.append(time.perf_counter() - self._state_published_at)
                self._state_published_at = None
            received = True
        return received

    def _command_ownership(self) -> CommandOwnership:
        """Whose commands this sim takes (puma_sim.command_owner): the controller it handshook
        with, those of allowed_command_publishers, or anyone with
        accept_any_command_publisher."""
        self.counts["foreign_commands"] = 0
        return CommandOwnership(
            lambda: publisher_names(self, "/effort_controller/commands"), self.report,
            self.get_logger(), self.config["allowed_command_publishers"],
            self.config["accept_any_command_publisher"])

    def _from_owner(self, info) -> bool:
        """Is this command from a publisher the sim takes commands from? (refused ones named)"""
        if self._ownership.accepts(gid_bytes((info.get("publisher_gid") or {}).get("data"))):
            return True
        self.counts["foreign_commands"] += 1
        return False

    def _accept(self, data) -> bool:
        """True if ``data`` became the held command; False if it was rejected (and said so)."""
        problem = _command_problem(data, self.model.joint_names)
        if problem:
            self.counts["rejected_commands"] += 1
            # throttled per problem, so that a different problem is always named
            self.report.error(f"rejected: {problem}",
                              f"command rejected ({problem}); holding the previous one")
            return False
        self._command = np.array(data, float)
        self._fresh = True
        return True

    def _torque(self, state, lockstep):
        """The torque for the next step: the held command, or the force guard's hold (stale
        commands: the watchdog; or the contact force near max_contact_force), force_guard.py."""
        if self._fresh:
            self._fresh = False
            self.counts["fresh_command_steps"] += 1
            self._last_fresh_time = state.time
        else:
            self.counts["held_command_steps"] += 1
        stale = (not lockstep
                 and state.time - self._last_fresh_time > self.config["command_timeout"])
        guard = self.guard
        was_holding = guard.holding is not None
        exceeded = guard.exceeded_steps
        tau = guard.torque(state, self._command, stale)
        self.counts["peak_contact_force"] = round(guard.peak, 3)
        if guard.exceeded_steps != exceeded:
            self.counts["force_bound_exceeded_steps"] = guard.exceeded_steps
            self.report.error("bound", f"contact force {np.linalg.norm(state.contact_force):.1f} N "
                              f"above max_contact_force {guard.bound:g} N at t = "
                              f"{state.time:.3f} s")
        if guard.holding is None:
            if was_holding:
                self.get_logger().info(f"commands are back at t = {state.time:.3f} s")
            return tau
        if stale:
            self.counts["watchdog_steps"] += 1
            self.report.warning(
                "watchdog", f"no command for {self.config['command_timeout'] * 1e3:g} ms of sim "
                "time: holding the arm where the commands stopped (gravity compensation + joint "
                f"PD), backing off above {force_guard.TARGET * guard.bound:g} N")
        if guard.reason == "force":
            self.counts["force_guard_steps"] += 1
            self.report.warning(
                "guard", f"contact force {np.linalg.norm(state.contact_force):.1f} N near "
                f"max_contact_force {guard.bound:g} N at t = {state.time:.3f} s: holding and "
                "backing off along the surface normal")
        return tau

    def _advance(self, tau):
        """One step, or a reset in its place (requested, or because the physics diverged)."""
        self.counts["steps"] += 1
        if self._reset_requested.is_set():
            return self._reset("reset requested")
        try:
            state = self.world.step_control(tau)
        except PhysicsDivergence as exc:
            self.counts["divergences"] += 1
            self.report.error("diverged", f"physics diverged ({exc}); resetting")
            return self._reset(None)
        if self.world.saturated.any():
            self.counts["clamped_steps"] += 1
            joints = [self.model.joint_names[i] for i in np.flatnonzero(self.world.saturated)]
            commanded = ", ".join(f"{v:.4g}" for v in tau)
            self.report.warning("clamped", f"torque clamped to torque_limits on {joints}: "
                                f"commanded [{commanded}] N m")
        return state

    def _reset(self, reason):
        """The initial pose, in place of the next step (the clock runs on)."""
        state = self.world.reset(next_step=True)
        self._command = self.model.gravity_torque(state.q)
        self._last_fresh_time = state.time
        self.guard.holding = None
        self.counts["resets"] += 1
        if reason:
            self.get_logger().info(f"{reason}: back to the initial pose at t = {state.time:.3f} s")
        self._reset_requested.clear()
        self._reset_done.set()
        return state

    def _on_reset(self, request, response):
        self._reset_done.clear()
        self._reset_requested.set()
        response.success = self._reset_done.wait(RESET_WAIT)
        response.message = ("back at the initial pose" if response.success else
                            f"the loop did not get to it within {RESET_WAIT} s (lockstep waiting "
                            "for an answer?); it resets at its next step")
        return response

    # -- output ---------------------------------------------------------------------------------

    def _publish(self, state):
        """All topics of one step, one stamp. /joint_states (which triggers the controller) goes
        right after the F/T reading it pairs with; the ground-truth topics, which no controller
        needs, follow while the controller computes (15-30 % more lockstep steps/s)."""
        stamp = seconds_to_stamp(state.time)
        if state.step >= self._next_clock_step:
            # the first control instant of each clock period (all of them at the default rates)
            self._next_clock_step = (state.step // self.config["clock_every"] + 1) * \
                self.config["clock_every"]
            self._clock_msg.clock = stamp
            self.clock_pub.publish(self._clock_msg)
        self._ft_msg.header.stamp = stamp
        fill_wrench(self._ft_msg.wrench, state.ft_force, state.ft_torque)
        self.ft_pub.publish(self._ft_msg)
        joints = self._joint_msg
        joints.header.stamp = stamp
        joints.position = state.q.tolist()
        joints.velocity = state.qd.tolist()
        joints.effort = state.tau.tolist()
        self.joint_pub.publish(joints)
        self.counts["published_states"] += 1
        self._state_published_at = time.perf_counter()
        if self.contact_pub.get_subscription_count():
            self._contact_msg.header.stamp = stamp
            fill_wrench(self._contact_msg.wrench, state.contact_force)
            self.contact_pub.publish(self._contact_msg)
        if self.tip_pub.get_subscription_count():
            self._tip_msg.header.stamp = stamp
            fill_pose(self._tip_msg.pose, state.tip_position, state.tip_rotation)
            self.tip_pub.publish(self._tip_msg)

    def statistics(self) -> dict:
        wall = time.perf_counter() - self._start_wall if self._start_wall else 0.0
        sim = self.world.time
        return {"mode": self.config["mode"], "sim_time": round(sim, 6), "wall_time": round(wall, 3),
                "real_time_factor": round(sim / wall, 3) if wall > 0 else 0.0,
                "steps_per_second": round(self.counts["steps"] / wall, 1) if wall > 0 else 0.0,
                **self.counts, **self._latency_statistics(),
                **({"loop_work_mean_us": round(self._work_mean * 1e6, 1)}
                   if self._work_mean is not None else {})}

    def _latency_statistics(self) -> dict:
        """p50/p99/max of the state -> command latency (us) over the last LATENCY_SAMPLES."""
        if not self._latencies:
            return {}
        lat = np.fromiter(self._latencies, float) * 1e6
        return {"latency_p50_us": round(float(np.percentile(lat, 50)), 1),
                "latency_p99_us": round(float(np.percentile(lat, 99)), 1),
                "latency_max_us": round(float(lat.max()), 1), "latency_samples": len(lat)}

    def _maybe_publish_statistics(self):
        self._report_another_simulator()
        if time.perf_counter() >= self._next_statistics:
            self._next_statistics += STATISTICS_PERIOD
            self._check_the_pace()
            self.publish_statistics()

    def _check_the_pace(self):
        """Realtime: say so when the loop's own work leaves no room in the period (no controller
        can keep up then: commands come late, the last one is held or the watchdog holds)."""
        total, periods = self._work
        self._work = [0.0, 0]
        if not periods:
            return
        self._work_mean = total / periods
        missed = self.counts["missed_deadlines"] - self._window_missed
        self._window_missed = self.counts["missed_deadlines"]
        period = self.world.control_period
        if missed > 0.5 * periods and self._work_mean > 0.5 * period:
            self.report.warning(
                "pace", f"realtime: {missed} of {periods} deadlines missed in the last "
                f"{STATISTICS_PERIOD:g} s; the simulator's own work takes {self._work_mean * 1e6:.0f} "
                f"us of each {period * 1e6:.0f} us period (step and publishing), before any "
                "controller: this machine cannot run this control_period in real time (lockstep "
                "can, or a longer control_period)")

    def publish_statistics(self):
        stats = self.statistics()
        self.statistics_pub.publish(DiagnosticStatus(
            level=DiagnosticStatus.OK, name="puma_sim", message=stats["mode"],
            hardware_id=self._instance,
            values=[KeyValue(key=k, value=str(v)) for k, v in
                    {**stats, "started_ns": self._started_ns}.items()]))

    def _on_statistics(self, msg):
        """Another simulator's statistics: the older one of the two runs on (module docstring)."""
        if msg.hardware_id == self._instance:
            return
        started = next((int(kv.value) for kv in msg.values if kv.key == "started_ns"), None)
        if started is None:
            return
        if (started, msg.hardware_id) < (self._started_ns, self._instance):
            self._older = msg.hardware_id
        else:
            self.report.error("newer", f"another simulator ({msg.hardware_id}) started on this "
                              "ROS domain after this one: it refuses to run")

    def _beside_an_older_one(self) -> bool:
        """True (after saying so) if another simulator started before this one."""
        if self._older is None:
            return False
        self.get_logger().error(
            f"another simulator ({self._older}, /puma_sim) started on this ROS domain before this "
            "one: refusing to run beside it (their states would interleave); stop it or use "
            "another ROS_DOMAIN_ID")
        return True

    def close(self):
        self.world.close()


def _full_name(info) -> str:
    """The node of a TopicEndpointInfo as /namespace/name."""
    return f"{info.node_namespace.rstrip('/')}/{info.node_name}"


def _command_problem(data, joint_names):
    """Why a torque command is unusable, or None."""
    if len(data) != len(joint_names):
        return (f"{len(data)} values, expected {len(joint_names)} ({joint_names[0]}.."
                f"{joint_names[-1]})")
    bad = [joint_names[i] for i, v in enumerate(data) if not math.isfinite(v)]
    if bad:
        return f"non-finite torque on {bad}"
    return None


def report_and_close(node):
    """At exit: the statistics latched and logged, the world closed."""
    try:
        node.publish_statistics()
        # the last figures, to the monitors too, before the writer goes away (bounded)
        node.statistics_pub.wait_for_all_acked(Duration(seconds=1.0))
    except _rclpy.RCLError:
        pass  # SIGINT shut the context down first: the log line below still tells
    stats = node.statistics()
    # not the node's logger: after SIGINT its /rosout publisher is gone
    rclpy.logging.get_logger("puma_sim.exit").info(
        "statistics: " + ", ".join(f"{k} {v}" for k, v in stats.items()))
    node.close()


def main(args=None) -> int:
    if main_with_help(args, "puma_sim", SUMMARY, SIM_PARAMETERS):
        return 0
    rclpy.init(args=args)
    try:
        node = SimNode()
    except ParameterError as exc:
        rclpy.logging.get_logger("puma_sim").error(f"bad parameter: {exc}")
        rclpy.try_shutdown()
        return 2
    except AnotherSimulator as exc:
        rclpy.logging.get_logger("puma_sim").error(str(exc))
        rclpy.try_shutdown()
        return 1

    return run_with_spinner(node, node.run, on_exit=lambda: report_and_close(node))


if __name__ == "__main__":
    sys.exit(main())
