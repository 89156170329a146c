"""puma_sim through real processes and real DDS: an in-test Probe plays the controller.

Lockstep runs are deterministic, so most checks are exact: the Probe answers every joint state
(from the state it got) and the sim's answers come back on the topics stamped with the step time.
"""
import collections
import math
import re
import sys
import threading
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from puma_force_control.geometry import WALL_X
from puma_force_control.robots import load_robot
from puma_force_control.robots.puma import PumaModel
from puma_force_control.ros_common import (
    CONTROL_QOS,
    LATCHED_QOS,
    pose_to_arrays,
    stamp_to_seconds,
    wrench_to_arrays,
)
from puma_force_control.rotations import rotation_error
from puma_sim.config import SIM_PARAMETERS
from puma_sim.world import SimWorld

from ros_helpers import Probe, node_command, start_process, stop_process

JOINT_NAMES = list(load_robot().joint_names)  # the thesis PUMA's

MODEL = PumaModel()
DEFAULT_INITIAL_JOINT_POSITIONS = MODEL.initial_joint_positions  # the thesis start
INITIAL_TOOL_ORIENTATION = MODEL.spec.start_rotation
G0 = MODEL.gravity_torque(DEFAULT_INITIAL_JOINT_POSITIONS)
K_SE = 1.0 / (1.0 / 5000.0 + 1.0 / 1e6)
STATE_TOPICS = {"/joint_states": JointState, "/ft_sensor/wrench": WrenchStamped,
                "/contact/wrench": WrenchStamped, "/tip_pose": PoseStamped, "/clock": Clock}


class Controller(Probe):
    """Subscribes to every sim topic (messages kept by stamp) and, given a law, answers each
    joint state with ``law(t, q, qd)`` (None: no answer)."""

    def __init__(self, domain_id, law=None):
        super().__init__(domain_id, "sim_test_controller")
        self.law = law
        self.messages = {topic: [] for topic in STATE_TOPICS}
        self.statistics = {}
        self.lock = threading.Lock()
        self.command_pub = self.node.create_publisher(
            Float64MultiArray, "/effort_controller/commands", CONTROL_QOS)
        for topic, msg_type in STATE_TOPICS.items():
            callback = self._on_joint_state if topic == "/joint_states" else self._keeper(topic)
            self.node.create_subscription(msg_type, topic, callback, CONTROL_QOS)
        self.node.create_subscription(DiagnosticStatus, "/puma_sim/statistics",
                                      self._on_statistics, LATCHED_QOS)

    def _keeper(self, topic):
        def keep(msg):
            with self.lock:
                self.messages[topic].append(msg)
        return keep

    def _on_joint_state(self, msg):
        with self.lock:
            self.messages["/joint_states"].append(msg)
        if self.law is None:
            return
        tau = self.law(stamp_to_seconds(msg.header.stamp), np.array(msg.position),
                       np.array(msg.velocity))
        if tau is not None:
            # the sim matched our publisher before state 0; make sure we matched it too
            self.wait_for(lambda: self.command_pub.get_subscription_count() > 0, 5.0, 0.001)
            self.send(tau)

    def _on_statistics(self, msg):
        self.statistics = {kv.key: kv.value for kv in msg.values}

    def send(self, values):
        self.command_pub.publish(Float64MultiArray(data=[float(v) for v in values]))

    def joint_states(self):
        with self.lock:
            return list(self.messages["/joint_states"])

    def by_stamp(self, topic):
        with self.lock:
            return {stamp_to_seconds(m.header.stamp if topic != "/clock" else m.clock): m
                    for m in self.messages[topic]}


def clock_steps(stamps, clock_rate_hz=100.0):
    """The stamps at which the sim publishes /clock (its default clock_rate_hz, 1 kHz steps)."""
    every = round(1000.0 / clock_rate_hz)
    return [t for t in stamps if round(t * 1000.0) % every == 0]


def start_sim(env, *params):
    args = [arg for p in params for arg in ("-p", p)]
    return start_process(node_command("puma_sim", *args), env, name="puma_sim")


def finish(proc, timeout=300.0):
    """Wait for a sim with ``duration`` to exit by itself; its return code and output. The limit
    is generous: a lockstep run on a loaded machine is slow, and the wait ends at the exit."""
    try:
        proc.wait(timeout)
    except Exception:
        pass
    return stop_process(proc)


@pytest.fixture
def controller(ros_domain):
    probes = []

    def make(law=None):
        probes.append(Controller(ros_domain, law))
        return probes[-1]

    yield make
    for probe in probes:
        if probe.context.ok():
            probe.close()


def gravity_law(t, q, qd):
    return MODEL.gravity_torque(q)


def test_realtime_topics_watchdog_commands_reset_and_sigint(ros_env, controller):
    probe = controller()
    sim = start_sim(ros_env)
    try:
        # real time on a loaded machine: accept what it delivers (rates are the benchmark's)
        assert probe.wait_for(lambda: len(probe.joint_states()) > 300, 120.0), "no joint states"
        for topic in STATE_TOPICS:
            assert probe.wait_for(lambda topic=topic: probe.messages[topic], 30.0), \
                f"nothing on {topic}"
        # types and frames
        assert probe.messages["/ft_sensor/wrench"][-1].header.frame_id == "ft_sensor"
        assert probe.messages["/contact/wrench"][-1].header.frame_id == "world"
        assert probe.messages["/tip_pose"][-1].header.frame_id == "world"
        states = probe.joint_states()
        assert list(states[-1].name) == JOINT_NAMES
        # stamps on the 1 ms grid, increasing. (A Python reader of five 1 kHz topics drops some
        # when the machine is busy; lockstep runs check that none is lost.)
        stamps = np.array([stamp_to_seconds(m.header.stamp) for m in states])
        steps = np.diff(stamps * 1e3)
        assert np.allclose(steps, np.round(steps), atol=1e-6) and (steps >= 1 - 1e-6).all()
        for topic in STATE_TOPICS:
            expected = clock_steps(stamps) if topic == "/clock" else stamps
            assert set(expected) & set(probe.by_stamp(topic)), topic   # the same stamps
        wall = time.monotonic()
        t0 = stamps[-1]
        probe.wait_for(lambda: False, 1.0)
        sim_time = stamp_to_seconds(probe.joint_states()[-1].header.stamp) - t0
        # paced to the wall clock: never faster; slower if the (shared) machine is busy
        rate = sim_time / (time.monotonic() - wall)
        assert 0.0 < rate < 1.05
        assert probe.wait_for(lambda: "steps_per_second" in probe.statistics, 30.0)
        assert 0.0 < float(probe.statistics["steps_per_second"]) < 1010.0
        # no commands: the watchdog holds the arm with the model's gravity torques
        q0 = np.array(states[0].position)
        last = probe.joint_states()[-1]
        assert np.abs(np.array(last.position) - q0).max() < 1e-3
        assert np.array(last.effort) == pytest.approx(MODEL.gravity_torque(last.position), abs=1e-6)

        # commands are applied as they come: zero torques make the arm fall
        def fallen_away():
            probe.send(np.zeros(6))
            return np.abs(np.array(probe.joint_states()[-1].position) - q0).max() > 1e-2

        assert probe.wait_for(fallen_away, 60.0, period=0.001), "zero torques: the arm stays"
        fallen = probe.joint_states()[-1]
        # reset: back at the initial pose, the clock runs on
        client = probe.node.create_client(Trigger, "/puma_sim/reset")
        assert client.wait_for_service(30.0)
        future = client.call_async(Trigger.Request())
        assert probe.wait_for(future.done, 30.0) and future.result().success

        def back_home():
            after = probe.joint_states()[-1]
            return (np.abs(np.array(after.position) - q0).max() < 1e-3
                    and stamp_to_seconds(after.header.stamp)
                    > stamp_to_seconds(fallen.header.stamp))

        assert probe.wait_for(back_home, 30.0), "not back at the initial pose after the reset"
    finally:
        code, output = stop_process(sim)
    assert code == 0, output
    assert "Traceback" not in output
    assert "no command for 20 ms" in output and "commands are back" in output
    assert "back to the initial pose" in output
    assert "statistics:" in output


def test_lockstep_gravity_hold_then_fall_as_the_model_predicts(ros_env, controller):
    hold, fall = 1.0, 0.2
    probe = controller(lambda t, q, qd: MODEL.gravity_torque(q) if t < hold - 1e-9 else np.zeros(6))
    sim = start_sim(ros_env, "mode:=lockstep", f"duration:={hold + fall}")
    code, output = finish(sim)
    assert code == 0, output
    states = {round(stamp_to_seconds(m.header.stamp), 6): m for m in probe.joint_states()}
    assert len(states) == round((hold + fall) * 1000) + 1  # every step, none twice
    stamps = [stamp_to_seconds(m.header.stamp) for m in probe.joint_states()]
    for topic in STATE_TOPICS:  # every topic at every step (/clock at 100 Hz), the same stamps
        expected = clock_steps(stamps) if topic == "/clock" else stamps
        assert set(probe.by_stamp(topic)) == set(expected), topic
    q0 = np.array(states[0.0].position)
    held = np.array([m.position for t, m in states.items() if t <= hold])
    assert np.abs(held - q0).max() < 1e-3
    # fall: integrate the model from the state at `hold` as PyBullet does (semi-implicit Euler,
    # the sim's physics_substeps per 1 ms step)
    substeps = next(s.default for s in SIM_PARAMETERS if s.name == "physics_substeps")
    h = 1e-3 / substeps
    q, qd = np.array(states[hold].position), np.array(states[hold].velocity)
    for _ in range(round(fall * 1000) * substeps):
        qd = qd + h * MODEL.forward_dynamics(q, qd, np.zeros(6))
        q = q + h * qd
    end = states[round(hold + fall, 6)]
    assert np.abs(np.array(end.position) - q0).max() > 0.05
    assert np.array(end.position) == pytest.approx(q, abs=1e-9)


def push_law(force, target, wn=40.0):
    """Operational-space pressing (see test_sim_world.cartesian_push), from the joint state."""
    def law(t, q, qd):
        p, R = MODEL.fk(q)
        error = np.where(force != 0.0, 0.0, target - p)
        error = np.concatenate((error, rotation_error(INITIAL_TOOL_ORIENTATION, R)))
        J = MODEL.jacobian(q)
        inertia = np.linalg.inv(J @ np.linalg.solve(MODEL.mass_matrix(q), J.T))
        wrench = np.concatenate((force, np.zeros(3)))
        wrench += inertia @ (wn**2 * error - 2.0 * wn * (J @ qd))
        return MODEL.gravity_torque(q) + J.T @ wrench
    return law


def test_static_contact_stiffness_and_ft_reading_through_the_topics(ros_env, controller):
    target = np.array([WALL_X, 0.0, 0.0])
    q_start = MODEL.ik(target, INITIAL_TOOL_ORIENTATION, DEFAULT_INITIAL_JOINT_POSITIONS)
    probe = controller(push_law(np.array([15.0, 0.0, 0.0]), target))
    sim = start_sim(ros_env, "mode:=lockstep", "duration:=0.8",
                    "initial_joint_positions:=[" + ",".join(map(str, q_start)) + "]")
    code, output = finish(sim)
    assert code == 0, output
    contact, ft, tips = (probe.by_stamp(topic)
                         for topic in ("/contact/wrench", "/ft_sensor/wrench", "/tip_pose"))
    t = 0.8
    F, torque = wrench_to_arrays(contact[t].wrench)
    p, R = pose_to_arrays(tips[t].pose)
    assert F == pytest.approx([15.0, 0.0, 0.0], rel=5e-3, abs=1e-6)
    assert F[0] == pytest.approx(K_SE * (p[0] - WALL_X), rel=5e-3)
    assert not torque.any()
    f_s, t_s = wrench_to_arrays(ft[t].wrench)
    weight = MODEL.tool_mass * MODEL.gravity
    assert f_s == pytest.approx(R.T @ (weight - F), abs=1e-3)
    assert t_s == pytest.approx(np.cross(MODEL.tool_com, R.T @ weight)
                                - np.cross([0.0, 0.0, 0.12], R.T @ F), abs=1e-3)


def test_lockstep_bad_commands_and_a_missing_answer(ros_env, controller):
    bad = {0.010: [float("nan")] * 6, 0.011: [1.0] * 5, 0.012: [1e6] * 6,
           0.013: [1e308, 1e308, 0.0, 0.0, 0.0, 0.0]}  # finite, its sum overflows
    silent_at = 0.020
    seen = collections.Counter()

    def law(t, q, qd):
        t = round(t, 6)
        seen[t] += 1
        if t == silent_at and seen[t] == 1:
            return None  # no answer: after lockstep_timeout the sim publishes this state again
        if t in (0.010, 0.011):
            # an invalid command does not answer the step (issue 19 MED 8): the valid one after
            # it does (the clamped ones of 0.012 and 0.013 are valid: each is the answer itself)
            probe.wait_for(lambda: probe.command_pub.get_subscription_count() > 0, 5.0, 0.001)
            probe.send(bad[t])
            return G0
        return bad.get(t, G0)

    probe = controller(law)
    sim = start_sim(ros_env, "mode:=lockstep", "duration:=0.05", "lockstep_timeout:=0.3")
    code, output = finish(sim)
    assert code == 0, output
    assert seen[silent_at] == 2 and set(seen.values()) == {1, 2} and len(seen) == 51
    efforts = {round(stamp_to_seconds(m.header.stamp), 6): np.array(m.effort)
               for m in probe.joint_states()}
    # effort at t_k+1 = the torque applied in answer to state k
    assert efforts[0.011] == pytest.approx(G0)    # NaN rejected: G0 held
    assert efforts[0.012] == pytest.approx(G0)    # 5 values rejected: G0 held
    assert efforts[0.013] == pytest.approx(MODEL.torque_limits)  # clamped
    assert efforts[0.014] == pytest.approx([*MODEL.torque_limits[:2], 0, 0, 0, 0])  # clamped too
    assert len(efforts) == 51
    assert "non-finite torque" in output and "5 values, expected 6" in output
    assert "torque clamped" in output
    assert "no command answers the joint state of t = 0.020 s" in output
    assert "published it again" in output
    assert probe.wait_for(lambda: probe.statistics.get("rejected_commands") == "2", 5.0)
    assert probe.statistics["clamped_steps"] == "2"
    assert probe.statistics["republished_states"] == "1"
    assert probe.statistics["held_command_steps"] == "0"


def test_lockstep_a_nan_flood_never_answers_a_step(ros_env, controller):
    """Issue 19 MED 8: rejected commands published between the controller's answers (a NaN
    flood from another publisher) are not the step's answer: every step is released by the valid
    one, none is held."""
    probe = controller(gravity_law)
    flood = controller()
    stop = threading.Event()

    def spam():
        while not stop.is_set():
            flood.send([math.nan] * 6)
            time.sleep(0.0005)

    thread = threading.Thread(target=spam, daemon=True)
    thread.start()
    try:
        # every publisher's commands are taken here (else the flood, a foreign publisher, is
        # refused before its commands are even checked:
        # test_commands_from_a_second_publisher_are_refused_and_named)
        sim = start_sim(ros_env, "mode:=lockstep", "duration:=0.3", "lockstep_timeout:=5.0",
                        "accept_any_command_publisher:=true")
        code, output = finish(sim, timeout=120.0)
    finally:
        stop.set()
        thread.join()
    assert code == 0, output
    assert probe.wait_for(lambda: probe.statistics.get("steps") == "300", 10.0), probe.statistics
    assert int(probe.statistics["rejected_commands"]) > 0
    assert probe.statistics["held_command_steps"] == "0"
    assert probe.statistics["fresh_command_steps"] == "300"
    efforts = [np.array(m.effort) for m in probe.joint_states()[1:]]
    assert all(np.all(np.isfinite(e)) for e in efforts)


def test_a_state_published_before_its_reader_matched_is_published_again(ros_env, ros_domain):
    """The lockstep start-up hang: state 0 went out before the reader that answers it matched,
    so it never came. The sim publishes an unanswered state again after lockstep_timeout."""
    probe = Probe(ros_domain, "late_reader")
    try:
        commands = probe.node.create_publisher(Float64MultiArray, "/effort_controller/commands",
                                               CONTROL_QOS)
        early = []  # matched before state 0 (the sim waits for a /joint_states subscriber)
        probe.node.create_subscription(JointState, "/joint_states", early.append, CONTROL_QOS)
        sim = start_sim(ros_env, "mode:=lockstep", "duration:=0.01", "lockstep_timeout:=0.3")
        assert probe.wait_for(lambda: early, 20.0), stop_process(sim)[1]
        answered = []

        def answer(msg):  # this reader came after state 0
            answered.append(round(stamp_to_seconds(msg.header.stamp), 6))
            probe.wait_for(lambda: commands.get_subscription_count() > 0, 5.0, 0.001)
            commands.publish(Float64MultiArray(data=list(MODEL.gravity_torque(msg.position))))

        probe.node.create_subscription(JointState, "/joint_states", answer, CONTROL_QOS)
        code, output = finish(sim)
    finally:
        probe.close()
    assert code == 0, output
    assert answered[0] == 0.0 and sorted(set(answered)) == [round(0.001 * k, 6)
                                                           for k in range(11)]
    assert "no command answers the joint state of t = 0.000 s" in output
    assert "published it again" in output


def test_lockstep_runs_are_bit_identical(ros_env, controller):
    def law(t, q, qd):  # a joint PD around a moving target: the trajectory depends on every answer
        target = DEFAULT_INITIAL_JOINT_POSITIONS + 0.2 * np.sin(10.0 * t)
        M = MODEL.mass_matrix_diagonal(q)
        return MODEL.gravity_torque(q) + M * (400.0 * (target - q) - 40.0 * qd)

    runs = []
    for _ in range(2):
        probe = controller(law)
        sim = start_sim(ros_env, "mode:=lockstep", "duration:=0.3", "ft_noise_std:=0.1")
        code, output = finish(sim)
        assert code == 0, output
        runs.append(np.array([list(m.position) + list(m.velocity)
                              for m in probe.joint_states()]))
        probe.close()
    assert runs[0].shape == (301, 12)
    assert np.array_equal(runs[0], runs[1])
    assert np.abs(runs[0][:, :6] - DEFAULT_INITIAL_JOINT_POSITIONS).max() > 0.05  # it moved


def test_lockstep_control_period_publishes_and_holds_once_per_period(ros_env, controller):
    """control_period 3 ms: one state and one command every 3 ms, the command held for three
    physics steps (the state after it is SimWorld's zero-order hold, bit for bit), /clock on the
    first control instant of each 10 ms."""
    law = lambda t, q, qd: G0 + np.array([3.0, -2.0, 1.0, 0.0, 0.1, 0.0]) * math.sin(40.0 * t)
    probe = controller(law)
    sim = start_sim(ros_env, "mode:=lockstep", "duration:=0.09", "control_period:=0.003")
    code, output = finish(sim)
    assert code == 0, output
    states = probe.joint_states()
    stamps = [round(stamp_to_seconds(m.header.stamp), 6) for m in states]
    assert stamps == [round(0.003 * k, 6) for k in range(31)]
    clocks = sorted(round(t, 6) for t in probe.by_stamp("/clock"))
    assert clocks == [0.0, 0.012, 0.021, 0.03, 0.042, 0.051, 0.06, 0.072, 0.081, 0.09]
    with SimWorld(control_period=0.003) as world:
        for before, after in zip(states, states[1:]):
            tau = law(stamp_to_seconds(before.header.stamp), np.array(before.position),
                      np.array(before.velocity))
            assert np.array_equal(np.array(after.position), world.step_control(tau).q)
    assert "control period 3 ms" in output


def test_divergence_is_reported_and_the_sim_resets(ros_env, controller):
    q_inside = MODEL.ik(np.array([WALL_X + 0.002, 0.0, 0.0]), INITIAL_TOOL_ORIENTATION,
                        DEFAULT_INITIAL_JOINT_POSITIONS)
    probe = controller()
    sim = start_sim(ros_env, "duration:=0.3", "sensor_stiffness:=1e9", "environment_stiffness:=1e9",
                    "initial_joint_positions:=[" + ",".join(map(str, q_inside)) + "]")
    code, output = finish(sim)
    assert code == 0, output
    assert "physics diverged" in output and "resetting" in output
    for m in probe.joint_states():
        assert np.isfinite(m.position).all() and np.abs(m.velocity).max() < 1e3


@pytest.mark.parametrize("param, reason", [("surface:=curved", "surface: 'curved' is not one of"),
                                           ("mode:=fast", "mode: 'fast' is not one of"),
                                           ("sensor_stiffness:=-5.0", "sensor_stiffness"),
                                           ("clock_rate_hz:=300.0", "must divide rate_hz")])
def test_bad_parameters_are_refused_at_start(ros_env, param, reason):
    code, output = finish(start_sim(ros_env, param), timeout=20.0)
    assert code != 0
    assert reason in output


def test_the_watchdog_holds_the_position_where_the_commands_stopped(ros_env, controller):
    """Pressing the wall in real time, the controller goes silent once it has pressed steadily for
    0.2 s: the watchdog keeps the tool where it was, on the wall (on main, gravity compensation
    and damping only, the tip sagged 9 mm and left the wall). The silence follows the pressing,
    not a fixed time: on a loaded machine the in-test law's first answers come late, the
    watchdog holds the arm off the wall until they come, and a fixed 1.5 s found it not yet
    pressing."""
    target = np.array([WALL_X, 0.0, 0.0])
    q_start = MODEL.ik(target, INITIAL_TOOL_ORIENTATION, DEFAULT_INITIAL_JOINT_POSITIONS)
    # the in-test law: a soft joint PD to a pose 10 mm into the wall (~14 N there) with gravity
    # compensation. Beside two busy processes the sim's own step and publishing took 3.2 ms of
    # each 4 ms period, the law answered a third of the states, ~10 ms late, and the pressing
    # law of the other tests (operational space, wn 20) went unstable (0-123 N, 55 physics
    # resets) without ever holding 5 N; a joint PD at wn 20, zeta 1 keeps its phase margin
    q_press = MODEL.ik(target + np.array([0.01, 0.0, 0.0]), INITIAL_TOOL_ORIENTATION, q_start)
    inertia, wn = MODEL.mass_matrix(q_press), 20.0

    def press(t, q, qd):
        return MODEL.gravity_torque(q) + inertia @ (wn**2 * (q_press - q) - 2.0 * wn * qd)
    silent_from = []
    probe = controller()
    # 250 Hz: the watchdog's joint hold keeps the tip at 4 ms, not at 10 ms (30 mm off at 100 Hz)
    rate = 250.0
    window = round(0.2 * rate)

    def press_then_stop(t, q, qd):
        if silent_from:
            return None
        recent = [m.wrench.force.x for m in probe.messages["/contact/wrench"][-window:]]
        # pressed steadily for 0.2 s (above 5 N, within 10 %): go silent (silent on the ramp,
        # under three busy processes, the hold kept a third of a force still rising)
        if len(recent) == window and min(recent) > 5.0 and max(recent) - min(recent) < \
                0.1 * max(recent):
            silent_from.append(t)
            return None
        return press(t, q, qd)
    probe.law = press_then_stop
    # a 0.1 s command_timeout (25 periods): on a loaded machine the law's answers come late, and
    # the watchdog must take over when it goes silent, not while it presses. 20 s: time to press
    sim = start_sim(ros_env, "duration:=20.0", f"rate_hz:={rate}", "clock_rate_hz:=50.0",
                    "command_timeout:=0.1",
                    "initial_joint_positions:=[" + ",".join(map(str, q_start)) + "]")
    if not probe.wait_for(lambda: silent_from, 120.0):
        forces = [round(m.wrench.force.x, 1) for m in probe.messages["/contact/wrench"]]
        raise AssertionError(f"the law never pressed 5 N steadily for 0.2 s: {forces[::25]}\n"
                             + stop_process(sim)[1][-3000:])
    t_stop = silent_from[0]
    assert probe.wait_for(lambda: max(probe.by_stamp("/tip_pose")) > t_stop + 1.0, 120.0)
    code, output = stop_process(sim)
    assert code == 0, output
    assert "holding the arm where the commands stopped" in output
    contact, tips = probe.by_stamp("/contact/wrench"), probe.by_stamp("/tip_pose")
    force = {t: wrench_to_arrays(m.wrench)[0][0] for t, m in contact.items()}
    pressed = [f for t, f in force.items() if t_stop - 0.2 < t < t_stop]
    assert pressed and min(pressed) > 5.0, f"pressing {min(pressed, default=0):.1f} N"
    x_stop = np.mean([m.pose.position.x for t, m in tips.items() if t_stop - 0.05 < t < t_stop])
    held = [m.pose.position.x for t, m in tips.items() if t > t_stop + 0.2]
    assert held and max(abs(x - x_stop) for x in held) < 2e-3
    assert min(f for t, f in force.items() if t > t_stop + 0.2) > 0.5 * np.mean(pressed)


def test_a_period_the_machine_cannot_make_in_real_time_is_named(ros_env):
    """A newcomer's real-time run on a slow machine: the commands come late and the watchdog
    holds, for a reason the statistics alone do not say. At 10 kHz (16 physics substeps and the
    publishing in 0.1 ms: no machine does that in Python) the sim says that its own work does not
    fit the period, and how long it takes."""
    code, output = finish(start_sim(ros_env, "rate_hz:=10000.0", "duration:=0.3"), timeout=120.0)
    assert code == 0, output
    said = re.search(r"realtime: (\d+) of (\d+) deadlines missed in the last 1 s; the simulator's "
                     r"own work takes (\d+) us of each 100 us period", output)
    assert said and int(said.group(3)) > 100, output[-2000:]
    assert "cannot run this control_period in real time" in output
    assert re.search(r"loop_work_mean_us [\d.]+", output)


def test_a_second_simulator_on_the_domain_refuses_to_run(ros_env, controller):
    probe = controller()
    first = start_sim(ros_env)
    try:
        assert probe.wait_for(lambda: len(probe.joint_states()) > 100, 20.0), "no joint states"
        code, output = finish(start_sim(ros_env, "mode:=lockstep"), timeout=20.0)
        assert code == 1, output
        assert "another simulator" in output and "refusing to run beside it" in output
        count = len(probe.joint_states())
        assert probe.wait_for(lambda: len(probe.joint_states()) > count + 100, 5.0)  # runs on
    finally:
        code, output = stop_process(first)
    assert code == 0, output


def test_integers_for_double_parameters_are_taken_as_doubles(ros_env):
    """main refused them at start-up: 'expected DOUBLE, got INTEGER'."""
    code, output = finish(start_sim(ros_env, "rate_hz:=500", "duration:=1", "wall_x:=1",
                                    "initial_joint_positions:=[0, -1, 1, 0, 0, 0]"), timeout=20.0)
    assert code == 0 and "bad parameter" not in output, output
    assert "realtime at 500 Hz" in output


# A second publisher of valid torques, 20 000 as fast as it can: in lockstep it must change
# nothing.
INTRUDER = """import rclpy, sys
from std_msgs.msg import Float64MultiArray
from puma_force_control.ros_common import CONTROL_QOS
rclpy.init()
node = rclpy.create_node("intruder")
pub = node.create_publisher(Float64MultiArray, "/effort_controller/commands", CONTROL_QOS)
while pub.get_subscription_count() == 0:   # once the sim hears it, else the burst is lost
    rclpy.spin_once(node, timeout_sec=0.05)
print("publishing", flush=True)
sign = 1.0
for _ in range(20000):   # a burst as fast as it can (a sustained one only slows a lockstep run)
    sign = -sign
    pub.publish(Float64MultiArray(data=[sign * 50.0] * 6))
print("flood over", flush=True)
rclpy.spin(node)
"""


def _flood_after_handshake(probe, script, env):
    assert probe.wait_for(lambda: len(probe.joint_states()) > 0, 30.0), "no state 0"
    intruder = start_process([sys.executable, str(script)], env, name="intruder")
    assert probe.wait_for(lambda: "publishing" in "".join(intruder.output_lines), 30.0)
    time.sleep(1.0)   # its flood waits in the sim's queue
    return intruder


def test_commands_from_a_second_publisher_are_refused_and_named(ros_env, controller, tmp_path):
    gate = threading.Event()   # holds the run at t = 10 ms until the intruder floods

    def law(t, q, qd):  # depends on every answer, as in the bit-identical test
        if t >= 0.01:
            gate.wait(60.0)
        target = DEFAULT_INITIAL_JOINT_POSITIONS + 0.2 * np.sin(10.0 * t)
        M = MODEL.mass_matrix_diagonal(q)
        return MODEL.gravity_torque(q) + M * (400.0 * (target - q) - 40.0 * qd)

    script = tmp_path / "intruder.py"
    script.write_text(INTRUDER)
    runs, outputs = [], []
    for attacked in (False, True):
        probe = controller(law)
        # lockstep_timeout long: the intruder's load must not make the sim republish a state
        sim = start_sim(ros_env, "mode:=lockstep", "duration:=0.3", "lockstep_timeout:=30.0")
        intruder = None
        gate.clear()
        if not attacked:
            gate.set()
        if attacked:   # after the handshake: the sim took the probe's publisher as the controller
            intruder = _flood_after_handshake(probe, script, ros_env)
            gate.set()
        code, output = finish(sim, timeout=180.0)
        if intruder is not None:
            stop_process(intruder)
        assert code == 0, output
        runs.append(np.array([list(m.position) + list(m.velocity)
                              for m in probe.joint_states()]))
        outputs.append(output)
        probe.close()
    assert runs[0].shape == (301, 12)
    assert np.array_equal(runs[0], runs[1]), outputs[1]
    assert "command from /intruder refused" in outputs[1], outputs[1]
    assert "takes /effort_controller/commands from /sim_test_controller" in outputs[1]
    assert "command from" not in outputs[0]


class _Lines:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(text)

    warning = info


def test_command_ownership_rules():
    from puma_force_control.reporting import Reporter
    from puma_sim.command_owner import CommandOwnership

    graph = {b"c1": "/force_controller", b"x": "/intruder", b"ok": "/teleop"}
    log = _Lines()
    owner = CommandOwnership(lambda: dict(graph), Reporter(log), log, allowed=["teleop"])
    owner.handshake(["/force_controller", "/trajectory"])
    assert owner.accepts(b"c1") and owner.accepts(b"ok")
    assert not owner.accepts(b"x") and not owner.accepts(b"x")
    assert owner.refused == {"/intruder": 2}
    assert any("command from /intruder refused" in line for line in log.lines)
    # the controller restarts: its name with a new gid, the old one gone
    del graph[b"c1"]
    graph[b"c2"] = "/force_controller"
    assert owner.accepts(b"c2")
    # without a handshake the controller on the graph is preferred over the first sender
    fresh = CommandOwnership(lambda: dict(graph), Reporter(log), log)
    assert not fresh.accepts(b"x") and fresh.accepts(b"c2")
    assert CommandOwnership(lambda: dict(graph), Reporter(log), log,
                            accept_any=True).accepts(b"x")
