"""force_controller through real processes.

Part 1 needs only the controller: an in-test Probe plays the simulator (lockstep: one joint state
and F/T sample per step, the next only after the command came back; the arm itself integrated
with the model's forward dynamics against a spring wall at x = 0.6 m) and, with the real
`trajectory` node driven by the Probe's /clock, the reference. Part 2 runs the full chain with
the real simulator, once `puma_sim` exists.
"""
import math
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Transform, WrenchStamped
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray, String
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from puma_force_control.geometry import DESIRED_FORCE, WALL_X
from puma_force_control.robots import load_robot
from puma_force_control.robots.puma import PumaModel
from puma_force_control.ros_common import (
    CONTROL_QOS,
    LATCHED_QOS,
    REFERENCE_QOS,
    announce_ready,
    hold_trajectory,
    make_wrench_stamped,
    seconds_to_stamp,
)
from puma_force_control.rotations import matrix_to_quaternion

from ros_helpers import Probe, node_command, start_process, stop_process

DEFAULT_INITIAL_JOINT_POSITIONS = PumaModel().initial_joint_positions  # the thesis start

JOINT_NAMES = list(load_robot().joint_names)  # the thesis PUMA's

REPO = Path(__file__).resolve().parent.parent
DT = 0.001
CONTACT_STIFFNESS = 1.0 / (1.0 / 5000.0 + 1.0 / 1e6)  # the simulator's default k_SE
HAVE_SIM = (REPO / "puma_sim" / "node.py").is_file()


class LockstepProbe(Probe):
    """Simulator stand-in: the model's dynamics, a spring wall, the sim's topics, lockstep."""

    def __init__(self, domain_id, wall_x=WALL_X):
        super().__init__(domain_id, "fake_sim")
        n = self.node
        self.model = PumaModel()
        self.wall_x = wall_x
        self.q = DEFAULT_INITIAL_JOINT_POSITIONS.copy()
        self.qd = np.zeros(6)
        self.com_velocity = np.zeros(3)
        self.step_index = 0
        self.commands = []
        self.active = []
        self.log = []            # (t, tip x, F_x, command)
        self.answered = threading.Event()
        self.state_pub = n.create_publisher(JointState, "/joint_states", CONTROL_QOS)
        self.ft_pub = n.create_publisher(WrenchStamped, "/ft_sensor/wrench", CONTROL_QOS)
        self.clock_pub = n.create_publisher(Clock, "/clock", CONTROL_QOS)
        self.trajectory_pub = n.create_publisher(
            MultiDOFJointTrajectory, "/reference/trajectory", REFERENCE_QOS)
        self.wrench_pub = n.create_publisher(WrenchStamped, "/reference/wrench", REFERENCE_QOS)
        n.create_subscription(
            Float64MultiArray, "/effort_controller/commands", self._on_command, CONTROL_QOS)
        n.create_subscription(String, "/force_controller/active_algorithm",
                              lambda m: self.active.append(m.data), LATCHED_QOS)
        self.params = AsyncParameterClient(n, "force_controller")

    def _on_command(self, msg):
        self.commands.append(np.array(msg.data))
        self.answered.set()

    def wait_connected(self, timeout=20.0, trajectory_node=False):
        """Controller (and trajectory node) matched: a lost first /clock would starve the run."""
        pubs = (self.state_pub, self.ft_pub, self.trajectory_pub, self.wrench_pub)
        ok = self.wait_for(
            lambda: all(p.get_subscription_count() > 0 for p in pubs)
            and self.node.count_publishers("/effort_controller/commands") > 0, timeout)
        assert ok, "force_controller did not connect"
        assert self.params.wait_for_services(timeout)
        if trajectory_node:
            assert self.wait_for(
                lambda: self.clock_pub.get_subscription_count() > 0
                and self.node.count_publishers("/reference/trajectory") > 1, timeout)

    def contact_force(self):
        p = self.model.fk(self.q)[0]
        return np.array([CONTACT_STIFFNESS * max(0.0, p[0] - self.wall_x), 0.0, 0.0]), p

    def publish_state(self, t=None):
        """Joint state and F/T reading (sensor frame) at step k: the sensor model of puma_sim,
        R f_s = m_t (g - a_c) - F, a_c from the tool's centre-of-mass velocity over the step."""
        t = self.step_index * DT if t is None else t
        force, _ = self.contact_force()
        R = self.model.fk(self.q)[1]
        twist = self.model.jacobian(self.q) @ self.qd
        com_velocity = twist[:3] + np.cross(twist[3:], R @ (self.model.tool_com - [0, 0, 0.12]))
        com_acceleration = (com_velocity - self.com_velocity) / DT if self.step_index else 0.0
        self.com_velocity = com_velocity
        reading = R.T @ (self.model.tool_mass * (self.model.gravity - com_acceleration) - force)
        js = JointState(name=JOINT_NAMES, position=self.q.tolist(), velocity=self.qd.tolist())
        js.header.stamp = seconds_to_stamp(t)
        self.clock_pub.publish(Clock(clock=seconds_to_stamp(t)))
        self._last = (make_wrench_stamped(t, "ft_sensor", reading), js)
        self.ft_pub.publish(self._last[0])
        self.state_pub.publish(js)

    def step(self, timeout=5.0):
        """One lockstep cycle: publish, wait for the command, integrate. Like puma_sim, it
        publishes an unanswered state again after a second (an answer sent before the
        controller's publisher matched this probe is lost; the controller repeats it)."""
        self.answered.clear()
        count = len(self.commands)
        self.publish_state()
        deadline = time.monotonic() + timeout
        while not (answered := self.answered.wait(1.0) or len(self.commands) > count):
            if time.monotonic() > deadline:
                break
            self.ft_pub.publish(self._last[0])
            self.state_pub.publish(self._last[1])
        assert answered, f"no command at step {self.step_index}"
        tau = self.commands[-1]
        force, p = self.contact_force()
        self.log.append((self.step_index * DT, p[0], force[0], tau))
        J = self.model.jacobian(self.q)
        qdd = self.model.forward_dynamics(self.q, self.qd, tau - J[:3].T @ force)
        self.qd = self.qd + DT * qdd
        self.q = self.q + DT * self.qd
        self.step_index += 1

    def hold_reference(self, position, rotation, force=(0.0, 0.0, 0.0)):
        """A single-point (hold) reference from t = 0 and a 'from now on' desired force."""
        self.trajectory_pub.publish(hold_trajectory(position, rotation))
        self.wrench_pub.publish(make_wrench_stamped(0.0, "world", force))

    def set(self, name, value):
        future = self.params.set_parameters([Parameter(name, value=value)])
        assert self.wait_for(future.done, 10.0)
        return future.result().results[0]

    def get(self, name):
        future = self.params.get_parameters([name])
        assert self.wait_for(future.done, 10.0)
        return future.result().values[0]


@pytest.fixture
def controller(ros_env, ros_domain):
    procs = []

    def start(*ros_args, executable="force_controller"):
        proc = start_process(node_command(executable, *ros_args), ros_env, executable)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        stop_process(proc)


@pytest.fixture
def probe(ros_domain):
    p = LockstepProbe(ros_domain)
    yield p
    p.close()


def _start_pose():
    return PumaModel().fk(DEFAULT_INITIAL_JOINT_POSITIONS)


def test_answers_each_state_once_and_defers_until_reference(controller, probe):
    proc = controller("-p", "input_wait_timeout:=5.0")
    probe.wait_connected()
    p, R = _start_pose()
    probe.publish_state(0.0)
    time.sleep(0.5)
    assert probe.commands == [], "answered before the reference covered t = 0"
    probe.hold_reference(p, R)
    assert probe.wait_for(lambda: len(probe.commands) == 1, 5.0)
    probe.q += 0.0  # same state: the next ones are plain lockstep steps
    probe.step_index = 1
    for _ in range(50):
        probe.step()
    time.sleep(0.2)
    assert len(probe.commands) == 51  # exactly one per joint state
    # holding the start pose: the arm stays put (gravity compensated, zero error)
    assert np.abs(probe.q - DEFAULT_INITIAL_JOINT_POSITIONS).max() < 1e-3
    assert probe.active[-1] == "admittance"
    stop_process(proc)


def test_missing_ft_sample_times_out_to_a_hold_command(controller, probe):
    proc = controller("-p", "input_wait_timeout:=0.3", "-p", "algorithm:=stiffness")
    probe.wait_connected()
    p, R = _start_pose()
    probe.hold_reference(p, R)
    probe.step_index = 0
    probe.step()
    js = JointState(name=JOINT_NAMES, position=probe.q.tolist(), velocity=probe.qd.tolist())
    js.header.stamp = seconds_to_stamp(0.5)
    start = time.monotonic()
    probe.state_pub.publish(js)  # no F/T sample for t = 0.5; 0.5 s ahead: refused (StampGuard)
    probe.state_pub.publish(js)  # ... until a second state confirms the jump
    assert probe.wait_for(lambda: len(probe.commands) == 2, 5.0)
    waited = time.monotonic() - start
    assert 0.25 < waited < 3.0
    tau = probe.commands[-1]
    assert np.all(np.isfinite(tau))
    # hold = gravity compensation at rest
    assert np.allclose(tau, probe.model.gravity_torque(probe.q), atol=1e-6)
    _, out = stop_process(proc)
    assert "no F/T sample at t=0.500" in out


def test_ft_max_age_answers_with_the_previous_sample_only_if_recent(controller, probe):
    proc = controller("-p", "input_wait_timeout:=5.0", "-p", "ft_max_age:=0.005")
    probe.wait_connected()
    p, R = _start_pose()
    probe.hold_reference(p, R)
    probe.step()  # t = 0 with its own F/T sample

    def state_without_ft(t):
        js = JointState(name=JOINT_NAMES, position=probe.q.tolist(), velocity=probe.qd.tolist())
        js.header.stamp = seconds_to_stamp(t)
        probe.state_pub.publish(js)

    state_without_ft(0.003)  # the t = 0 sample is 3 ms old: answered at once with it
    assert probe.wait_for(lambda: len(probe.commands) == 2, 2.0), "waited for the F/T sample"
    assert np.all(np.isfinite(probe.commands[-1]))
    state_without_ft(0.5)    # 0.5 s old: too old, so the answer waits for the state's own sample
    state_without_ft(0.5)    # (a jump past stale_timeout: the second state confirms it)
    assert not probe.wait_for(lambda: len(probe.commands) == 3, 1.0)
    probe.ft_pub.publish(make_wrench_stamped(0.5, "ft_sensor", (0.0, 0.0, 0.0)))
    assert probe.wait_for(lambda: len(probe.commands) == 3, 2.0)
    _, out = stop_process(proc)
    assert "no F/T sample" not in out and "holding position" not in out


def test_parameters_are_validated_and_the_law_switches(controller, probe, ros_env):
    # integers for doubles at start-up too (main refused them: "expected DOUBLE, got INTEGER")
    proc = controller("--params-file", str(REPO / "config" / "controller_admittance.yaml"),
                      "-p", "max_contact_force:=90", "-p", "stiffness.k_f:=0")
    probe.wait_connected()
    assert probe.get("max_contact_force").double_value == 90.0
    assert probe.get("stiffness.k_f").type == ParameterType.PARAMETER_DOUBLE
    assert probe.get("admittance.kp").double_value == pytest.approx(0.0008)
    refused = {
        "algorithm": "no_such_law",
        "admittance.kp": -1.0,
        "admittance.ki": math.nan,
        "hybrid.kp": 1e9,
        "admittance.kp_axes": [0.001, 0.002],
        "selected_axes": "xq",
        "error_mapping": "magic",
        "hybrid.contact_threshold_off": 5.0,   # above contact_threshold_on
    }
    for name, value in refused.items():
        result = probe.set(name, value)
        assert not result.successful, name
        assert result.reason, name
    assert probe.get("algorithm").string_value == "admittance"
    assert probe.get("admittance.kp").double_value == pytest.approx(0.0008)
    assert probe.get("admittance.kp_axes").type in (ParameterType.PARAMETER_BYTE_ARRAY,
                                                      ParameterType.PARAMETER_DOUBLE_ARRAY)
    assert probe.set("admittance.kp_axes", [0.002, 0.0008, 0.0008]).successful
    assert probe.set("hybrid.kp", 12.0).successful
    assert probe.get("hybrid.kp").double_value == 12.0
    assert probe.set("hybrid.kp", 10).successful  # an integer for a double gain
    assert probe.get("hybrid.kp").type == ParameterType.PARAMETER_DOUBLE
    assert probe.get("hybrid.kp").double_value == 10.0
    assert probe.set("admittance.kp_axes", [0, 0, 0]).successful
    assert probe.set("max_contact_force", 80).successful
    assert not probe.set("max_contact_force", -1).successful
    assert probe.set("hybrid.kp", 12.0).successful

    p, R = _start_pose()
    probe.hold_reference(p, R)
    probe.step()
    assert probe.set("algorithm", "hybrid").successful
    probe.step()
    assert probe.wait_for(lambda: probe.active and probe.active[-1] == "hybrid", 5.0)
    # the project's `ros2 param` stand-in reaches the same callback
    bad = subprocess.run(node_command("puma_ros") + ["param", "set", "/force_controller",
                                                     "algorithm", "nope"],
                         env=ros_env, capture_output=True, text=True, timeout=30)
    assert bad.returncode != 0 and "algorithm: 'nope' is not one of" in bad.stderr
    good = subprocess.run(node_command("puma_ros") + ["param", "set", "/force_controller",
                                                      "algorithm", "implicit_force"],
                          env=ros_env, capture_output=True, text=True, timeout=30)
    assert good.returncode == 0, good.stderr
    probe.step()
    assert probe.wait_for(lambda: probe.active[-1] == "implicit_force", 5.0)
    stop_process(proc)


def test_excessive_contact_force_backs_off(controller, ros_domain):
    """The tip starts 5 mm inside a wall (25 N > max_contact_force 20 N): back off, report."""
    probe = LockstepProbe(ros_domain, wall_x=_start_pose()[0][0] - 0.005)
    try:
        proc = controller("-p", "algorithm:=stiffness", "-p", "max_contact_force:=20.0")
        probe.wait_connected()
        probe.hold_reference(*_start_pose())
        for _ in range(600):
            probe.step()
        forces = np.array([f for _, _, f, _ in probe.log])
        assert forces[0] > 20.0
        assert forces[50:].max() < 20.0   # retreated, then stiffness settled below the limit
        assert forces[-1] > 1.0          # and it is in contact again
        _, out = stop_process(proc)
        assert "exceeds max_contact_force" in out and "resuming stiffness" in out
    finally:
        probe.close()


def test_malformed_messages_are_dropped_and_the_node_goes_on(controller, probe):
    proc = controller("-p", "algorithm:=stiffness")
    probe.wait_connected()
    p, R = _start_pose()
    probe.hold_reference(p, R)
    for _ in range(3):
        probe.step()
    t = seconds_to_stamp(probe.step_index * DT)
    bad_states = [
        JointState(name=JOINT_NAMES[:5], position=probe.q[:5].tolist()),
        JointState(name=JOINT_NAMES, position=probe.q[:4].tolist()),
        JointState(name=JOINT_NAMES, position=probe.q.tolist(), velocity=[0.0, 0.0]),
        JointState(name=JOINT_NAMES, position=[math.nan] + probe.q[1:].tolist()),
    ]
    for js in bad_states:
        js.header.stamp = t
        probe.state_pub.publish(js)
    probe.ft_pub.publish(make_wrench_stamped(probe.step_index * DT, "ft_sensor",
                                             [math.nan, 0.0, 0.0]))
    no_transform = MultiDOFJointTrajectory(joint_names=["tool_tip"],
                                           points=[MultiDOFJointTrajectoryPoint()])
    zero_quaternion = MultiDOFJointTrajectory(
        joint_names=["tool_tip"], points=[MultiDOFJointTrajectoryPoint(transforms=[Transform()])])
    zero_quaternion.points[0].transforms[0].rotation.w = 0.0
    for msg in (no_transform, zero_quaternion):
        probe.trajectory_pub.publish(msg)
    probe.wrench_pub.publish(make_wrench_stamped(0.0, "world", [math.nan, 0.0, 0.0]))
    probe.trajectory_pub.publish(MultiDOFJointTrajectory(joint_names=["tool_tip"]))  # no points
    time.sleep(0.5)
    assert len(probe.commands) == 3  # nothing answered the bad states
    for _ in range(20):
        probe.step()
    assert len(probe.commands) == 23 and np.all(np.isfinite(probe.commands[-1]))
    assert np.abs(probe.q - DEFAULT_INITIAL_JOINT_POSITIONS).max() < 1e-3  # still holding
    # finite but absurd: qd = 1e200 overflows the model; the answer is the gravity hold (main
    # published NaN torques)
    absurd = JointState(name=JOINT_NAMES, position=probe.q.tolist(), velocity=[1e200] * 6)
    absurd.header.stamp = seconds_to_stamp(probe.step_index * DT)
    probe.ft_pub.publish(make_wrench_stamped(probe.step_index * DT, "ft_sensor", (0.0, 0.0, 0.0)))
    probe.state_pub.publish(absurd)
    assert probe.wait_for(lambda: len(probe.commands) == 24, 5.0)
    assert np.all(np.isfinite(probe.commands[-1]))
    np.testing.assert_allclose(probe.commands[-1], probe.model.gravity_torque(probe.q), atol=1e-9)
    assert proc.poll() is None
    _, out = stop_process(proc)
    for text in ("missing joints: joint6", "array lengths", "non-finite position",
                 "F/T sample dropped: non-finite", "no transform", "zero quaternion",
                 "desired wrench dropped", "trajectory dropped: no points",
                 "non-finite torque from stiffness"):
        assert text in out, text
    assert "Traceback" not in out


def _horizon(probe, end, position, rotation):
    """A two-point horizon from t = 0 to ``end`` (not a hold: the reference ends there)."""
    msg = MultiDOFJointTrajectory(joint_names=["tool_tip"])
    for t in (0.0, end):
        tf = Transform()
        tf.translation.x, tf.translation.y, tf.translation.z = (float(v) for v in position)
        o = tf.rotation
        o.x, o.y, o.z, o.w = (float(v) for v in matrix_to_quaternion(rotation))
        point = MultiDOFJointTrajectoryPoint(transforms=[tf])
        point.time_from_start.nanosec = round(t * 1e9)
        msg.points.append(point)
    msg.header.frame_id = "world"
    probe.trajectory_pub.publish(msg)
    probe.wrench_pub.publish(make_wrench_stamped(0.0, "world", (0.0, 0.0, 0.0)))


def test_a_repeated_state_gets_the_same_answer_and_late_inputs_never_silence_the_node(
        controller, probe):
    """The lockstep sim publishes an unanswered state again: the same answer, the law not run
    twice. In real time a newer state that comes while one waits for its inputs (the horizon ran
    dry) is answered at once with the reference held, not after input_wait_timeout."""
    proc = controller("-p", "input_wait_timeout:=10.0", "-p", "algorithm:=admittance")
    probe.wait_connected()
    _horizon(probe, 0.05, *_start_pose())
    for _ in range(10):
        probe.step()
    before = len(probe.commands)
    probe.step_index -= 1
    probe.publish_state()  # t = 9 ms again, the same message
    assert probe.wait_for(lambda: len(probe.commands) == before + 1, 5.0)
    assert np.array_equal(probe.commands[-1], probe.commands[-2])
    probe.step_index = 100
    start = time.monotonic()
    probe.publish_state()  # t = 0.1 s: the horizon ended at 0.05 s; it waits
    assert not probe.wait_for(lambda: len(probe.commands) > before + 1, 0.3)
    probe.step_index = 101
    probe.publish_state()  # a newer one: real time, the inputs are late
    assert probe.wait_for(lambda: len(probe.commands) == before + 2, 5.0)
    assert time.monotonic() - start < 3.0  # main: silent for input_wait_timeout (10 s)
    assert np.all(np.isfinite(probe.commands[-1]))
    _, out = stop_process(proc)
    assert "t=0.009 s again: sent the same answer" in out
    assert "inputs late at t=0.101 s" in out and "the reference held at 0.050 s" in out
    assert "discontinuity" not in out and "Traceback" not in out


def test_inputs_stamped_far_from_the_run_clock_are_refused_and_prune_nothing(controller, probe):
    """Issue 19 MED 6/7: one joint state stamped with the wall clock pruned the whole buffer,
    one desired wrench stamped in the past deleted the buffered future samples; both are refused
    and named (StampGuard), the run goes on answering every state from its reference."""
    proc = controller("-p", "input_wait_timeout:=30.0", "-p", "algorithm:=admittance")
    probe.wait_connected()
    p, R = _start_pose()
    _horizon(probe, 0.05, p, R)
    for k in range(1, 51):   # desired-force samples every ms up to the horizon's end
        probe.wrench_pub.publish(make_wrench_stamped(k * DT, "world", (0.0, 0.0, 0.0)))
    for _ in range(10):
        probe.step()
    wall = JointState(name=JOINT_NAMES, position=probe.q.tolist(), velocity=probe.qd.tolist())
    wall.header.stamp = seconds_to_stamp(1.79e9)
    probe.ft_pub.publish(make_wrench_stamped(1.79e9, "ft_sensor", (0.0, 0.0, 0.0)))
    probe.state_pub.publish(wall)
    probe.wrench_pub.publish(make_wrench_stamped(0.002, "world", (5.0, 0.0, 0.0)))  # the past
    # far ahead: taken (it replaces nothing before its stamp), harmless
    probe.wrench_pub.publish(make_wrench_stamped(1.79e9, "world", (5.0, 0.0, 0.0)))
    for _ in range(30):      # t = 10 .. 39 ms: each answered from the buffered reference
        probe.step(timeout=20.0)
    assert len(probe.commands) == 40
    assert np.abs(probe.q - DEFAULT_INITIAL_JOINT_POSITIONS).max() < 1e-3
    _, out = stop_process(proc)
    assert "/joint_states stamped 1790000000.000000 s" in out and "ahead of the run's clock" in out
    assert "/reference/wrench stamped 0.002000 s" in out
    assert "/reference/wrench stamped 1790000000.000000 s" not in out
    assert "ran dry" not in out and "holding position" not in out and "Traceback" not in out


def _chain(controller, probe, ros_env, algorithm, steps, *extra):
    """The controller (its thesis YAML) and the real trajectory node on the line task."""
    traj = start_process(node_command("trajectory", "-p", "task:=line"), ros_env, "trajectory")
    try:
        controller("--params-file", str(REPO / "config" / f"controller_{algorithm}.yaml"), *extra)
        probe.wait_connected(trajectory_node=True)
        for _ in range(steps):
            probe.step()
    finally:
        stop_process(traj)
    return np.array([(t, x, f) for t, x, f, _ in probe.log])


def test_closed_loop_with_trajectory_node(controller, probe, ros_env):
    """Probe dynamics + real trajectory + real controller: the line task reaches F_D."""
    log = _chain(controller, probe, ros_env, "admittance", 2000)
    assert abs(log[-1, 2] - DESIRED_FORCE) < 0.02 * DESIRED_FORCE


def test_lockstep_runs_are_reproducible(ros_env, ros_domain):
    """Same inputs, same commands, bit for bit: nothing depends on message timing."""
    runs = []
    for _ in range(2):
        probe = LockstepProbe(ros_domain)
        procs = []
        try:
            # a long input wait: on a loaded machine a 0.5 s wait could end in a hold (timing)
            for exe, args in (("trajectory", ("-p", "task:=line")),
                              ("hybrid_controller", ("-p", "input_wait_timeout:=30.0"))):
                procs.append(start_process(node_command(exe, *args), ros_env, exe))
            probe.wait_connected(trajectory_node=True)
            for _ in range(1200):
                probe.step()
            runs.append(np.array(probe.commands))
        finally:
            for proc in procs:
                stop_process(proc)
            probe.close()
    assert np.array_equal(runs[0], runs[1])


# -- Part 2: the full chain with the real simulator --------------------------------------------

full_chain = pytest.mark.skipif(not HAVE_SIM, reason="puma_sim is not there yet")


class ChainProbe(Probe):
    """Watches the ground truth F (/contact/wrench), the sim clock and /trajectory/done."""

    def __init__(self, domain_id):
        super().__init__(domain_id, "chain_probe")
        n = self.node
        self.forces = []  # (t, F world)
        self.done = False
        self.active = []
        n.create_subscription(WrenchStamped, "/contact/wrench", self._on_contact, CONTROL_QOS)
        n.create_subscription(Bool, "/trajectory/done", self._on_done, LATCHED_QOS)
        n.create_subscription(String, "/force_controller/active_algorithm",
                              lambda m: self.active.append(m.data), LATCHED_QOS)
        self.params = AsyncParameterClient(n, "force_controller")
        announce_ready(n)  # the lockstep sim waits for this probe too (lockstep_wait_for)

    def _on_contact(self, msg):
        f = msg.wrench.force
        self.forces.append((msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, f.x, f.y, f.z))

    def _on_done(self, msg):
        self.done = self.done or msg.data

    @property
    def now(self):
        return self.forces[-1][0] if self.forces else 0.0

    def set(self, name, value):
        future = self.params.set_parameters([Parameter(name, value=value)])
        assert self.wait_for(future.done, 10.0)
        return future.result().results[0]

    def window(self, t0, t1=math.inf):
        f = np.array(self.forces)
        return f[(f[:, 0] >= t0) & (f[:, 0] <= t1), 1]


@pytest.fixture
def chain(ros_env, ros_domain):
    """Starts sim (lockstep, planar wall), trajectory (line) and controller for one algorithm."""
    procs, probes = [], []

    def start(algorithm, duration, *controller_args, trajectory_args=()):
        probe = ChainProbe(ros_domain)
        probes.append(probe)
        gains = REPO / "config" / f"controller_{algorithm}.yaml"
        for exe, args in (
                # as the scenarios: state 0 waits for the trajectory node (and for this probe,
                # whose latched ~/active_algorithm must come before the first switch), and the
                # controller waits for late inputs instead of holding, so a loaded machine
                # changes nothing
                ("puma_sim", ("-p", "mode:=lockstep", "-p", "surface:=planar",
                              "-p", 'lockstep_wait_for:=["force_controller", "trajectory", '
                                    '"chain_probe"]',
                              "-p", f"duration:={duration + 0.5}")),
                ("trajectory", ("-p", "task:=line", "-p", f"duration:={duration}",
                                *trajectory_args)),
                (f"{algorithm}_controller", ("--params-file", str(gains), "-p",
                                             "input_wait_timeout:=30.0", *controller_args))):
            procs.append(start_process(node_command(exe, *args), ros_env, exe))
        return probe

    start.procs = procs
    yield start
    outputs = [stop_process(p)[1] for p in procs]
    for probe in probes:
        probe.close()
    for proc, out in zip(procs, outputs):
        print(f"---- {proc.name}\n{out[-3000:]}")


# Steady state on the line task (X_D on the undeformed wall): the laws with a force setpoint reach
# F_D; stiffness, impedance and first-order impedance have none, and their compliance equilibrium
# is F = 0. The hybrid law's thesis PI (no feedforward) closes its last 1/(1 + k_p) of F_D with a
# 1.6 s time constant: it gets a longer hold, and with the path on the wall its guarded approach.
STEADY = {  # algorithm: (expected F_x, tolerance, task duration, controller arguments)
    "stiffness": (0.0, 0.5, 3.8, ()),
    "hybrid": (15.0, 0.4, 6.0, ("-p", "hybrid.approach_depth:=0.005")),
    "adaptive_admittance": (15.0, 0.3, 3.8, ()),
}


# through the real nodes: a law without a force set-point, the one with its own arguments, the
# newest; every law on every robot, in-process: test_robots.py
@full_chain
@pytest.mark.parametrize("algorithm", list(STEADY))
def test_a_law_reaches_its_steady_state_on_the_line(chain, algorithm):
    expected, tolerance, duration, arguments = STEADY[algorithm]
    probe = chain(algorithm, duration, *arguments)
    assert probe.wait_for(lambda: probe.done, 300.0), "task not done in time"  # a loaded machine
    assert probe.active[-1] == algorithm
    tail = probe.window(duration - 0.3, duration)
    assert tail.size > 100
    assert np.abs(tail - expected).max() < tolerance, \
        f"F_x at the end: {tail.min():.2f} .. {tail.max():.2f} N"


@full_chain
def test_switching_in_contact_keeps_the_force_and_bad_values_change_nothing(chain):
    duration = 4.0
    probe = chain("admittance", duration)
    for t_switch, law in ((2.2, "hybrid"), (3.0, "explicit_force")):
        assert probe.wait_for(lambda t_switch=t_switch: probe.now >= t_switch, 300.0)
        for name, value in (("algorithm", "bogus"), ("explicit_force.kp", -2.0),
                            ("admittance.ki", math.nan)):
            assert not probe.set(name, value).successful
        assert probe.set("algorithm", law).successful
    assert probe.wait_for(lambda: probe.done, 300.0)
    assert probe.active[-3:] == ["admittance", "hybrid", "explicit_force"]
    forces = probe.window(1.5, duration)
    print(f"F_x from 1.5 s on: {forces.min():.2f} .. {forces.max():.2f} N")
    assert np.abs(forces - DESIRED_FORCE).max() < 0.2 * DESIRED_FORCE


@full_chain
def test_a_set_point_sequence_is_clamped_and_settles_through_the_nodes(ros_env, ros_domain):
    """Admittance pressing the wall: F_D 15 N, 200 N from 2 s (clamped to max_contact_force,
    100 N), 5 N from 4 s. On main the 200 N put X_c out of reach at once, the integrator wound
    up, and the force stayed at 15 N until the end."""
    model = PumaModel()
    rotation = _start_pose()[1]
    target = np.array([WALL_X, 0.0, 0.0])
    q_start = model.ik(target, rotation, DEFAULT_INITIAL_JOINT_POSITIONS)
    probe = ChainProbe(ros_domain)
    trajectory = probe.node.create_publisher(MultiDOFJointTrajectory, "/reference/trajectory",
                                             REFERENCE_QOS)
    wrench = probe.node.create_publisher(WrenchStamped, "/reference/wrench", REFERENCE_QOS)
    procs = []
    try:
        procs.append(start_process(node_command(
            "puma_sim", "-p", "mode:=lockstep", "-p", "control_period:=0.002",
            "-p", "duration:=5.2", "-p", 'lockstep_wait_for:=["force_controller", "chain_probe"]',
            "-p", "initial_joint_positions:=[" + ",".join(map(str, q_start)) + "]"),
            ros_env, "puma_sim"))
        procs.append(start_process(node_command(
            "admittance_controller", "--params-file",
            str(REPO / "config" / "controller_admittance.yaml"), "-p", "input_wait_timeout:=30.0"),
            ros_env, "force_controller"))
        assert probe.wait_for(lambda: trajectory.get_subscription_count()
                              and wrench.get_subscription_count(), 20.0)
        trajectory.publish(hold_trajectory(target, rotation))
        for t, force in ((0.0, 15.0), (2.0, 200.0), (4.0, 5.0)):
            wrench.publish(make_wrench_stamped(t, "world", (force, 0.0, 0.0)))
        procs[0].wait(60)
    finally:
        outputs = [stop_process(p)[1] for p in procs]
        probe.close()
    assert procs[0].returncode == 0, outputs[0]
    assert "desired force 200 N exceeds max_contact_force 100.0 N at t=2.000 s" in outputs[1]
    assert probe.window(1.5, 2.0).min() > 14.0                  # 15 N
    assert probe.window(2.0, 4.0).max() < 105.0                 # clamped
    assert probe.window(3.5, 4.0).min() > 90.0                  # ... and pressed
    settled = probe.window(5.0)
    assert settled.size > 50 and np.abs(settled - 5.0).max() < 1.0, settled


@full_chain
def test_a_huge_desired_force_is_clamped_and_the_back_off_holds_through_the_nodes(chain):
    """desired_force 1e6 N: on main explicit force pressed 230 N (max_contact_force 100 N) and
    the run still ended "task done"; now F_D is clamped, with a warning, and the force stays at
    the limit."""
    probe = chain("explicit_force", 3.0, trajectory_args=("-p", "desired_force:=1000000.0"))
    assert probe.wait_for(lambda: probe.done, 300.0), "task not done in time"  # a loaded machine
    force = probe.window(0.0)
    assert force.max() < 105.0 and probe.window(2.0, 3.0).mean() > 50.0  # pressing at the limit
    controller = chain.procs[-1]
    controller_output = stop_process(controller)[1]
    assert "desired force 1e+06 N exceeds max_contact_force 100.0 N" in controller_output


def _biased_admittance_run(ros_env, ros_domain, bias, tare):
    """Sim (lockstep, ``ft_bias`` = ``bias``, the arm 2 cm off the wall at the task pose) and the
    admittance controller. Phase 1, no reference: the controller holds the arm at rest; with
    ``tare`` the test calls ~/zero_ft_sensor then. Phase 2: the test publishes a hold at the wall
    and F_D = 15 N. Returns the mean contact force (N, u1) over the last 0.5 s of 3.5 s of phase
    2, the tare's answer (None without ``tare``) and the answer of a second call in contact."""
    from std_srvs.srv import Trigger

    model = PumaModel()
    rotation = _start_pose()[1]
    target = np.array([WALL_X, 0.0, 0.0])
    q_start = model.ik(target - [0.02, 0.0, 0.0], rotation, DEFAULT_INITIAL_JOINT_POSITIONS)
    probe = ChainProbe(ros_domain)
    trajectory = probe.node.create_publisher(MultiDOFJointTrajectory, "/reference/trajectory",
                                             REFERENCE_QOS)
    wrench = probe.node.create_publisher(WrenchStamped, "/reference/wrench", REFERENCE_QOS)
    zero = probe.node.create_client(Trigger, "/force_controller/zero_ft_sensor")

    def call_zero():
        future = zero.call_async(Trigger.Request())
        assert probe.wait_for(future.done, 30.0), "no answer from ~/zero_ft_sensor"
        return future.result()

    procs, answers = [], []
    try:
        procs.append(start_process(node_command(
            "puma_sim", "-p", "mode:=lockstep", "-p", "control_period:=0.002",
            "-p", "duration:=600.0", "-p", 'lockstep_wait_for:=["force_controller", "chain_probe"]',
            "-p", "ft_bias:=[" + ",".join(map(str, bias)) + "]",
            "-p", "initial_joint_positions:=[" + ",".join(map(str, q_start)) + "]"),
            ros_env, "puma_sim"))
        # a short input_wait_timeout: without a reference the controller holds at once after it
        procs.append(start_process(node_command(
            "admittance_controller", "--params-file",
            str(REPO / "config" / "controller_admittance.yaml"), "-p", "input_wait_timeout:=1.0"),
            ros_env, "force_controller"))
        assert zero.wait_for_service(timeout_sec=60.0), "no ~/zero_ft_sensor service"
        assert probe.wait_for(lambda: probe.now > 0.5, 120.0), "the held arm's run did not start"
        if tare:
            # the held arm settles within a few steps; an answer "moving" would say so
            assert probe.wait_for(lambda: call_zero().success, 60.0, period=0.5), \
                call_zero().message
            answers.append(call_zero())
        assert probe.wait_for(lambda: trajectory.get_subscription_count()
                              and wrench.get_subscription_count(), 20.0)
        t_start = probe.now
        # stamp 0: "from now on" (reference_buffer), whatever sim time has come to
        trajectory.publish(hold_trajectory(target, rotation))
        wrench.publish(make_wrench_stamped(0.0, "world", (DESIRED_FORCE, 0.0, 0.0)))
        assert probe.wait_for(lambda: probe.now > t_start + 3.5 + 0.1, 300.0), \
            f"sim time {probe.now:.2f} s, not past {t_start + 3.6:.2f} s"
        answers.append(call_zero())
    finally:
        outputs = [stop_process(p)[1] for p in procs]
        probe.close()
        for proc, out in zip(procs, outputs):
            print(f"---- {proc.name}\n{out[-3000:]}")
    steady = probe.window(probe.now - 0.5)
    assert steady.size > 100, outputs
    return float(steady.mean()), answers


@full_chain
def test_a_biased_sensor_through_the_nodes_settles_5_n_off_until_tared_at_rest(ros_env,
                                                                               ros_domain):
    """With a 5 N bias along the sensor axis that is u1 at the task pose the untared admittance
    law settles 5 N off F_D; ~/zero_ft_sensor at rest, called from here, brings it within 1 %."""
    rotation = _start_pose()[1]
    bias = [*(5.0 * rotation.T @ np.array([1.0, 0.0, 0.0])), 0.0, 0.0, 0.0]
    untared, answers = _biased_admittance_run(ros_env, ros_domain, bias, tare=False)
    print(f"untared steady force {untared:.3f} N")
    # F = m g - R f_s: the bias reads as F 5 N lower, which the law makes up by pressing harder
    assert abs(untared - DESIRED_FORCE - 5.0) < 0.5
    tared, answers = _biased_admittance_run(ros_env, ros_domain, bias, tare=True)
    print(f"tared steady force {tared:.3f} N; answers {answers}")
    assert answers[0].success and "tared: offset" in answers[0].message
    assert abs(tared - DESIRED_FORCE) < 0.01 * DESIRED_FORCE
    in_contact = answers[1]
    assert not in_contact.success
    assert in_contact.message.startswith("in contact: |F| = 15") or \
        "desired force is applied" in in_contact.message
