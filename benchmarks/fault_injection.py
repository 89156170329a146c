"""Fault injection: every attack of issues 12 and 19 in turn, against the real nodes, in bounded time.

    python benchmarks/fault_injection.py [--launches 10] [--hog-runs 3] [--only NAME ...]
                                         [--domain 65] [--work DIR]

Each attack starts its own processes (puma_sim, force_controller, trajectory, puma_launch,
puma_ros, a 1 kHz publisher) and in-script probes, does one bad thing, and looks at what came
out. It prints one block per attack (attack | expected | observed | held) and a summary line,
and exits 1 unless every attack held. ``--launches 50`` is the stall benchmark of the lockstep
start-up (50 recorded launches in a row). Every ROS process runs with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST on ``--domain``; the in-process attacks (set-point
sequences, back-off per law) use the nodes' core objects (tools.inprocess), the same code.
Timings depend on the machine and its load: this is a benchmark, not a test.
"""
import argparse
import json
import logging
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))

from geometry_msgs.msg import WrenchStamped  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402

from puma_force_control.control import ALGORITHMS  # noqa: E402
from puma_force_control.robots.puma import PumaModel  # noqa: E402
from puma_force_control.ros_common import (  # noqa: E402
    CONTROL_QOS,
    REFERENCE_QOS,
    BackgroundNode,
    hold_trajectory,
    make_wrench_stamped,
    seconds_to_stamp,
    stamp_to_seconds,
)
from puma_force_control.tools.experiment import load_scenario, with_overrides  # noqa: E402

BIN = Path(sys.executable).parent
MODEL = PumaModel()    # the thesis PUMA: the attacks run its scenarios
DEFAULT_INITIAL_JOINT_POSITIONS = MODEL.initial_joint_positions
JOINT_NAMES = list(MODEL.joint_names)
# the in-process attacks' ControlCycle logs what the nodes would; the outcome lines say enough
logging.getLogger("puma_force_control").addHandler(logging.NullHandler())


@dataclass
class Outcome:
    expected: str
    observed: str
    held: bool


# -- processes ------------------------------------------------------------------------------------

class Runner:
    """Starts processes on the attack domain (own process groups, output to files) and stops
    exactly those."""

    def __init__(self, domain: int, work: Path):
        self.domain = domain
        self.work = work
        self.env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                        ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
        self.procs = []
        self._count = 0

    def start(self, argv, name):
        self._count += 1
        log = self.work / f"{self._count:03d}_{name}.log"
        handle = open(log, "w")
        proc = subprocess.Popen([str(a) for a in argv], env=self.env, stdout=handle,
                                stderr=subprocess.STDOUT, start_new_session=True)
        proc.log, proc.handle, proc.name = log, handle, name
        self.procs.append(proc)
        return proc

    def node(self, executable, *ros_args, name=None):
        argv = [BIN / executable]
        if ros_args:
            argv += ["--ros-args", *ros_args]
        return self.start(argv, name or executable)

    @staticmethod
    def output(proc) -> str:
        proc.handle.flush()
        return proc.log.read_text(errors="replace")

    def wait_for_output(self, proc, text, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output(proc):
                return True
            if proc.poll() is not None:
                return text in self.output(proc)
            time.sleep(0.05)
        return False

    def stop(self, proc, sig=signal.SIGINT, timeout=10.0):
        """Signal ``proc``'s group; SIGKILL after ``timeout``; (exit code, output)."""
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, sig)
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)
            except ProcessLookupError:
                pass
        proc.handle.close()
        return proc.returncode, proc.log.read_text(errors="replace")

    def stop_all(self):
        for proc in self.procs:
            if proc.poll() is None:
                self.stop(proc, signal.SIGKILL, 5.0)
        self.procs = []


class Listener(BackgroundNode):
    """In-script probe: keeps what comes on a few topics, stamped."""

    def __init__(self, domain, topics, name="fault_probe"):
        super().__init__(name, domain, spin_period=0.02)
        self.messages = {topic: [] for topic in topics}
        for topic, msg_type in topics.items():
            self.node.create_subscription(msg_type, topic, self.messages[topic].append,
                                          CONTROL_QOS)

    def wait_for(self, predicate, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            time.sleep(0.02)
        return predicate()

    def forces(self):
        return np.array([(stamp_to_seconds(m.header.stamp), m.wrench.force.x,
                          m.wrench.force.y, m.wrench.force.z)
                         for m in list(self.messages["/contact/wrench"])]).reshape(-1, 4)


def scenario_file(runner, name, overrides, base="scenarios/line.yaml", algorithm=None):
    path = runner.work / f"{name}.yaml"
    path.write_text(yaml.safe_dump(with_overrides(load_scenario(base, algorithm), overrides),
                                   sort_keys=False))
    return path


SHORT_LINE = {"trajectory": {"approach_time": 0.3, "line_length": 0.03, "speed": 0.1,
                             "duration": 1.0},
              "puma_sim": {"duration": 2.0}}


# -- the attacks ----------------------------------------------------------------------------------

def overflowing_command(runner, _options):
    """[1e308, 1e308, 0, 0, 0, 0] answers one lockstep state."""
    probe = Listener(runner.domain, {}, "fault_controller")
    pub = probe.node.create_publisher(Float64MultiArray, "/effort_controller/commands",
                                      CONTROL_QOS)
    efforts = {}

    def answer(msg):
        t = round(stamp_to_seconds(msg.header.stamp), 6)
        efforts[t] = np.array(msg.effort)
        tau = [1e308, 1e308, 0.0, 0.0, 0.0, 0.0] if t == 0.01 else MODEL.gravity_torque(
            msg.position)
        probe.wait_for(lambda: pub.get_subscription_count() > 0, 5.0)
        pub.publish(Float64MultiArray(data=[float(v) for v in tau]))

    probe.node.create_subscription(JointState, "/joint_states", answer, CONTROL_QOS)
    sim = runner.node("puma_sim", "-p", "mode:=lockstep", "-p", "duration:=0.05")
    try:
        sim.wait(60)
    except subprocess.TimeoutExpired:
        pass
    code, out = runner.stop(sim)
    probe.close()
    clamped = efforts.get(0.011)
    ok = code == 0 and clamped is not None and np.allclose(clamped[:2], MODEL.torque_limits[:2])
    return Outcome("the sim clamps it, runs on, exits 0",
                   f"exit {code}; the torque applied after it: "
                   f"{None if clamped is None else np.round(clamped, 1).tolist()}", ok)


def absurd_joint_state(runner, _options):
    """A joint state with qd = 1e200 (finite) to the controller."""
    probe = Listener(runner.domain, {}, "fault_sim")
    n = probe.node
    states = n.create_publisher(JointState, "/joint_states", CONTROL_QOS)
    ft = n.create_publisher(WrenchStamped, "/ft_sensor/wrench", CONTROL_QOS)
    trajectory = n.create_publisher(MultiDOFJointTrajectory, "/reference/trajectory",
                                    REFERENCE_QOS)
    wrench = n.create_publisher(WrenchStamped, "/reference/wrench", REFERENCE_QOS)
    commands = []
    n.create_subscription(Float64MultiArray, "/effort_controller/commands",
                          lambda m: commands.append(np.array(m.data)), CONTROL_QOS)
    controller = runner.node("force_controller")
    try:
        connected = probe.wait_for(lambda: all(p.get_subscription_count() for p in (
            states, ft, trajectory, wrench)) and n.count_publishers(
            "/effort_controller/commands"), 20.0)
        if not connected:
            return Outcome("a finite command", "the controller did not connect", False)
        p, R = MODEL.fk(DEFAULT_INITIAL_JOINT_POSITIONS)
        trajectory.publish(hold_trajectory(p, R))
        wrench.publish(make_wrench_stamped(0.0, "world", (0.0, 0.0, 0.0)))
        q = DEFAULT_INITIAL_JOINT_POSITIONS
        for k, qd in enumerate(([0.0] * 6, [1e200] * 6)):
            js = JointState(name=JOINT_NAMES, position=list(map(float, q)), velocity=qd)
            js.header.stamp = seconds_to_stamp(k * 0.001)
            ft.publish(make_wrench_stamped(k * 0.001, "ft_sensor", MODEL.fk(q)[1].T
                                           @ (MODEL.tool_mass * MODEL.gravity)))
            states.publish(js)
            probe.wait_for(lambda k=k: len(commands) > k, 5.0)
    finally:
        code, out = runner.stop(controller)
        probe.close()
    last = commands[-1] if len(commands) == 2 else None
    ok = last is not None and np.all(np.isfinite(last)) and "non-finite torque" in out
    line = next((x for x in out.splitlines() if "non-finite torque" in x), "")
    return Outcome("a finite command (the gravity hold) and the reason",
                   f"{len(commands)} answers, the second finite: "
                   f"{bool(last is not None and np.all(np.isfinite(last)))}; "
                   f"'{line.split(']: ')[-1][:90]}'", ok)


def huge_desired_force(runner, _options):
    """desired_force 1e6 N on the line task (explicit force, max_contact_force 100 N)."""
    path = scenario_file(runner, "huge_force", {
        **SHORT_LINE, "trajectory": {**SHORT_LINE["trajectory"], "desired_force": 1e6,
                                     "duration": 2.5},
        "puma_sim": {"duration": 3.0}}, algorithm="explicit_force")
    probe = Listener(runner.domain, {"/contact/wrench": WrenchStamped})
    launch = runner.start([BIN / "puma_launch", path, "--timeout", "90"], "launch_huge")
    try:
        launch.wait(120)
    except subprocess.TimeoutExpired:
        pass
    code, out = runner.stop(launch)
    forces = probe.forces()
    probe.close()
    peak = float(np.linalg.norm(forces[:, 1:], axis=1).max()) if len(forces) else math.nan
    clamped = "exceeds max_contact_force 100.0 N" in out and "clamped to it" in out
    return Outcome("clamped to 100 N with a warning; peak < 105 N",
                   f"exit {code}, clamp warning {clamped}, peak {peak:.1f} N", code == 0
                   and clamped and peak < 105.0)


def backoff_every_law(_runner, _options):
    """F_D 1e6 N, path 50 mm inside the wall (5 mm for admittance), each law (in-process)."""
    from puma_force_control.tools.inprocess import load_params, run_scenario
    peaks = {}
    for law in ALGORITHMS:
        offset = 0.005 if law in ("admittance", "adaptive_admittance") else 0.05
        run = run_scenario(load_params("scenarios/line.yaml", law),
                           {"trajectory": {"desired_force": 1e6, "surface_offset": offset}},
                           duration=2.0)
        force = np.linalg.norm(run.series.force, axis=1)
        over = np.flatnonzero(force > 100.0)
        released = 0 if not over.size else over[0] + np.flatnonzero(force[over[0]:] < 90.0)[0]
        peaks[law] = float(force[released:].max())
    held = all(p < 105.0 for p in peaks.values())
    return Outcome("after the first back-off every law stays below 105 N",
                   ", ".join(f"{k} {v:.1f}" for k, v in peaks.items()), held)


def set_point_windup(_runner, _options):
    """F_D 15 -> 200 N (2 s) -> 5 N on the line task, each integrating law (in-process)."""
    from puma_force_control.tools.inprocess import load_params, run_scenario
    observed, held = [], True
    for law in ("admittance", "hybrid", "explicit_force", "hybrid_impedance"):
        run = run_scenario(load_params("scenarios/line.yaml", law), {"trajectory": {"duration": 5.6}},
                           force_scale=lambda t: 1.0 if t < 2.0 else (200.0 / 15.0 if t < 4.0
                                                                      else 1 / 3))
        t, f = run.series.t, run.series.force[:, 0]
        after = f[t >= 4.0]
        out = np.flatnonzero(np.abs(after - 5.0) >= 1.0)
        settle = (t[t >= 4.0][out[-1]] - 4.0 + 0.002) if out.size else 0.0
        held &= settle <= 1.0
        observed.append(f"{law} {settle:.2f} s")
    return Outcome("within 1 N of 5 N at most 1 s after the last change",
                   "settled after " + ", ".join(observed), held)


def lockstep_startup(runner, options):
    """``--launches`` recorded lockstep launches of a short line task in a row."""
    launches = options.launches
    path = scenario_file(runner, "startup", {
        **SHORT_LINE, "puma_sim": {**SHORT_LINE["puma_sim"],
                                   "lockstep_wait_for": ["force_controller", "trajectory",
                                                         "recorder"]}})
    results, republished, walls = [], 0, []
    for k in range(launches):
        bag = runner.work / f"startup_bag_{k}"
        start = time.monotonic()
        launch = runner.start([BIN / "puma_launch", path, "--record", bag, "--timeout", "60"],
                              f"launch_startup_{k}")
        try:
            launch.wait(90)
        except subprocess.TimeoutExpired:
            pass
        code, out = runner.stop(launch)
        walls.append(time.monotonic() - start)
        republished += out.count("published it again")
        stalled = code == 124 or "no command answers the joint state of t = 0.000 s" in out \
            and code != 0
        first = _first_joint_state(bag)
        results.append((code, stalled, first))
        shutil.rmtree(bag, ignore_errors=True)
    stalls = sum(s for _, s, _ in results)
    failed = sum(c != 0 for c, _, _ in results)
    from_zero = sum(f == 0.0 for _, _, f in results)
    return Outcome(f"{launches} launches, none stalls, each bag from t = 0",
                   f"{launches - failed} done, {stalls} stalled, {from_zero} bags from t = 0, "
                   f"{republished} states published again; wall {np.mean(walls):.1f} s mean, "
                   f"{max(walls):.1f} s max", stalls == 0 and failed == 0
                   and from_zero == launches)


def _first_joint_state(bag):
    try:
        with Reader(bag) as reader:
            from rosbags.typesys import Stores, get_typestore
            store = get_typestore(Stores.ROS2_KILTED)
            for connection, _, data in reader.messages(
                    connections=[c for c in reader.connections if c.topic == "/joint_states"]):
                msg = store.deserialize_cdr(data, connection.msgtype)
                return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    except Exception:  # a broken bag counts as not from t = 0
        return None
    return None


def realtime_cpu_hog(runner, options):
    """Real time, sim and controller at thread_priority 50 (the README's advice), two busy
    processes for the whole run, the line task with admittance; ``--hog-runs`` times."""
    runs = options.hog_runs
    path = scenario_file(runner, "realtime", {
        "puma_sim": {"mode": "realtime", "duration": 5.0, "thread_priority": 50},
        "force_controller": {"thread_priority": 50, "ft_max_age": 0.005},
        "trajectory": {"duration": 6.0}})
    observed, held = [], True
    for k in range(runs):
        probe = Listener(runner.domain, {"/contact/wrench": WrenchStamped})
        hogs = [runner.start([sys.executable, "-c", "while True: pass"], f"hog_{k}_{i}")
                for i in range(2)]
        launch = runner.start([BIN / "puma_launch", path, "--timeout", "60"], f"launch_rt_{k}")
        try:
            launch.wait(90)
        except subprocess.TimeoutExpired:
            pass
        finally:
            for hog in hogs:
                runner.stop(hog, signal.SIGKILL)
        _, out = runner.stop(launch)
        forces = probe.forces()
        probe.close()
        stats = dict(re.findall(r"(\w+) ([-\d.]+)", (re.findall(r"statistics: (mode .*)", out)
                                                     or [""])[-1]))
        peak = float(np.linalg.norm(forces[:, 1:], axis=1).max()) if len(forces) else math.nan
        divergences = int(stats.get("divergences", -1))
        held &= divergences == 0 and peak < 30.0
        steps = max(int(stats.get("steps", 0)), 1)
        observed.append(f"peak {peak:.1f} N (the sim's {stats.get('peak_contact_force', '?')} N), "
                        f"divergences {divergences}, watchdog steps "
                        f"{stats.get('watchdog_steps', '?')}, late-input answers "
                        f"{out.count('inputs late')}, fresh commands "
                        f"{int(stats.get('fresh_command_steps', 0)) / steps:.0%}, the sim's own "
                        f"work {stats.get('loop_work_mean_us', '?')} us a period")
    # the reason when it does not hold: a sim whose own work fills the period leaves no
    # controller a chance (puma_sim's "cannot run this control_period in real time")
    return Outcome("no divergence, peak force < 2 F_D = 30 N", "; ".join(observed), held)


def second_simulator(runner, _options):
    probe = Listener(runner.domain, {"/joint_states": JointState})
    first = runner.node("puma_sim", name="puma_sim_first")
    try:
        probe.wait_for(lambda: len(probe.messages["/joint_states"]) > 200, 20.0)
        second = runner.node("puma_sim", "-p", "mode:=lockstep", name="puma_sim_second")
        try:
            second.wait(20)
        except subprocess.TimeoutExpired:
            pass
        code, out = runner.stop(second)
        before = len(probe.messages["/joint_states"])
        alive = probe.wait_for(lambda: len(probe.messages["/joint_states"]) > before + 200, 5.0)
    finally:
        runner.stop(first)
        probe.close()
    line = next((x for x in out.splitlines() if "refusing" in x), "")
    return Outcome("the second exits 1 naming the first; the first runs on",
                   f"exit {code}: '{line.split(']: ')[-1][:100]}'; the first runs on: {alive}",
                   code == 1 and bool(line) and alive)


def _stream(runner, seconds):
    return runner.start([sys.executable, HERE / "recorder_load.py", "--rate", "1000",
                         "--duration", str(seconds)], "stream")


def _stamps_ms(bag, topic="/joint_states"):
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_KILTED)
    with Reader(bag) as reader:
        return sorted(round(stamp_to_seconds(store.deserialize_cdr(data, c.msgtype).header.stamp)
                            * 1000) for c, _, data in reader.messages(
            connections=[c for c in reader.connections if c.topic == topic]))


def recorder_stop(runner, _options):
    """SIGTERM to `puma_ros bag record` 2 s into a steady 1 kHz stream (four topics)."""
    bag = runner.work / "stop_bag"
    recorder = runner.start([BIN / "puma_ros", "bag", "record", "-o", bag, "--all"], "recorder")
    stream = _stream(runner, 20)
    runner.wait_for_output(stream, "PUBLISHING", 30)
    started = time.monotonic()  # the stream's t = 0, give or take the 50 ms of the polling
    time.sleep(2.0)
    signalled = time.monotonic()
    os.killpg(recorder.pid, signal.SIGTERM)
    try:
        recorder.wait(30)
    except subprocess.TimeoutExpired:
        pass
    stop_time = time.monotonic() - signalled
    runner.stop(stream)
    code, _ = runner.stop(recorder)
    stamps = _stamps_ms(bag) if code == 0 else []
    at_signal = round((signalled - started) * 1000)
    contiguous = stamps == list(range(len(stamps)))
    missing = sum(1 for k in range(min(at_signal, len(stamps))) if k not in set(stamps))
    return Outcome("stops within 2 s (drain <= 0.5 s, then the close); nothing published "
                   "before the signal missing", f"exit {code}, stop {stop_time:.2f} s; /joint_states 0 .. "
                   f"{len(stamps) - 1} ms contiguous {contiguous}, the signal ~{at_signal} ms "
                   f"into the stream: missing before it {missing}, taken after it in the drain "
                   f"{len(stamps) - at_signal}", code == 0 and stop_time < 2.0 and contiguous
                   and len(stamps) >= at_signal)


def recorder_kill(runner, _options):
    """SIGKILL to the recorder 2 s into the stream, then `puma_ros bag reindex`."""
    bag = runner.work / "kill_bag"
    recorder = runner.start([BIN / "puma_ros", "bag", "record", "-o", bag, "--all"], "recorder")
    stream = _stream(runner, 20)
    runner.wait_for_output(stream, "PUBLISHING", 30)
    started = time.monotonic()
    time.sleep(2.0)
    killed = time.monotonic()
    runner.stop(recorder, signal.SIGKILL)
    runner.stop(stream)
    fix = subprocess.run([BIN / "puma_ros", "bag", "reindex", bag], env=runner.env,
                         capture_output=True, text=True, timeout=60)
    stamps = _stamps_ms(bag) if fix.returncode == 0 else []
    recovered = len(stamps)
    before = int((killed - started) * 1000)
    return Outcome("reindex makes the bag readable, losing at most ~0.5 s",
                   f"reindex exit {fix.returncode}; /joint_states recovered {recovered} (0 .. "
                   f"{recovered - 1} ms, contiguous {stamps == list(range(recovered))}) of "
                   f"~{before} published before the kill", fix.returncode == 0
                   and stamps == list(range(recovered)) and recovered >= before - 800)


def controller_signals(runner, _options, stops=20):
    """SIGINT (and SIGTERM) to a controller taking a 1 kHz stream, ``stops`` times."""
    feeder = Listener(runner.domain, {}, "fault_feeder")
    states = feeder.node.create_publisher(JointState, "/joint_states", CONTROL_QOS)
    ft = feeder.node.create_publisher(WrenchStamped, "/ft_sensor/wrench", CONTROL_QOS)
    running = threading.Event()
    running.set()

    def feed():
        k = 0
        while running.is_set():
            js = JointState(name=JOINT_NAMES, position=[0.0] * 6, velocity=[0.0] * 6)
            js.header.stamp = seconds_to_stamp(k * 0.001)
            ft.publish(make_wrench_stamped(k * 0.001, "ft_sensor", (0.0, 0.0, 0.0)))
            states.publish(js)
            k += 1
            time.sleep(0.001)

    thread = threading.Thread(target=feed, daemon=True)
    thread.start()
    bad = []
    try:
        for k in range(stops):
            controller = runner.node("force_controller", name=f"controller_{k}")
            runner.wait_for_output(controller, "force_controller ready", 20)
            time.sleep(0.3 + 0.05 * (k % 7))
            code, out = runner.stop(controller, signal.SIGTERM if k % 4 == 3 else signal.SIGINT)
            if code not in (0, -signal.SIGINT, -signal.SIGTERM) or "Traceback" in out:
                bad.append((k, code))
    finally:
        running.clear()
        thread.join(2)
        feeder.close()
    return Outcome(f"{stops} clean exits (no traceback)",
                   f"{stops - len(bad)} clean" + (f", bad: {bad}" if bad else ""), not bad)


def clear_errors(runner, _options):
    """An empty trajectory; `param set` of a wrong type and of an unknown name; integers for
    doubles at start-up; a misspelled section."""
    checks = []
    controller = runner.node("force_controller", "-p", "max_contact_force:=90")
    started = runner.wait_for_output(controller, "force_controller ready", 20)
    checks.append(("integer for a double at start-up (-p max_contact_force:=90)", started))
    probe = Listener(runner.domain, {}, "fault_reference")
    pub = probe.node.create_publisher(MultiDOFJointTrajectory, "/reference/trajectory",
                                      REFERENCE_QOS)
    probe.wait_for(lambda: pub.get_subscription_count() > 0, 10.0)
    pub.publish(MultiDOFJointTrajectory(joint_names=["tool_tip"]))
    refused = runner.wait_for_output(controller, "trajectory dropped: no points", 5)
    checks.append(("empty trajectory refused with a reason", refused))
    probe.close()
    for value, text in (("hello", "'admittance.kp' is a double; 'hello' reads as a string"),
                        ("1e9", "write it as 1000000000.0"), ("nan", "write it as .nan")):
        result = subprocess.run([BIN / "puma_ros", "param", "set", "/force_controller",
                                 "admittance.kp", value], env=runner.env, capture_output=True,
                                text=True, timeout=60)
        checks.append((f"param set admittance.kp {value}", text in result.stderr))
    result = subprocess.run([BIN / "puma_ros", "param", "set", "/force_controller", "admitance.kp",
                             "0.1"], env=runner.env, capture_output=True, text=True, timeout=60)
    checks.append(("param set of an undeclared name",
                   "has no parameter 'admitance.kp'" in result.stderr))
    runner.stop(controller)
    sim = runner.node("puma_sim", "-p", "rate_hz:=500", "-p", "duration:=1", "-p",
                      "mode:=lockstep", name="puma_sim_integers")
    checks.append(("puma_sim -p rate_hz:=500 -p duration:=1",
                   runner.wait_for_output(sim, "lockstep at 500 Hz", 20)))
    runner.stop(sim)
    typo = runner.work / "typo.yaml"
    typo.write_text("puma_sim:\n  ros__parameters: {}\nforce_controller:\n  ros__parameters: {}\n"
                    "trajectory:\n  ros__parameters: {}\npuma_simm:\n  ros__parameters: {}\n"
                    "recorder: null\n")
    result = subprocess.run([BIN / "puma_launch", typo], env=runner.env, capture_output=True,
                            text=True, timeout=60)
    checks.append(("misspelled section refused before anything starts", result.returncode == 1
                   and "section 'puma_simm' names no node" in result.stderr
                   and "started" not in result.stdout))
    return Outcome("each refused or accepted with a clear message",
                   "; ".join(f"{name}: {'ok' if ok else 'NO'}" for name, ok in checks),
                   all(ok for _, ok in checks))


# -- issue 19, round two (MED 6-10, HIGH 2-4) -----------------------------------------------------

def _launch(runner, path, name, *extra, timeout=120):
    launch = runner.start([BIN / "puma_launch", path, "--timeout", str(timeout - 30), *extra],
                          name)
    try:
        launch.wait(timeout)
    except subprocess.TimeoutExpired:
        pass
    return runner.stop(launch)


def _inject_when_running(runner, publish, after_states=300):
    """A probe on the domain that calls ``publish(node)`` once the run has published
    ``after_states`` joint states; returns the probe (close it)."""
    probe = Listener(runner.domain, {"/joint_states": JointState}, "fault_injector")
    sent = threading.Event()

    def watch():
        if probe.wait_for(lambda: len(probe.messages["/joint_states"]) >= after_states, 120.0):
            publish(probe.node)
            sent.set()

    threading.Thread(target=watch, daemon=True).start()
    probe.sent = sent
    return probe


def far_stamps(runner, _options):
    """One joint state stamped with the wall clock (1.79e9 s), then one desired wrench stamped
    in the past (5 N at t = 1 ms), each into a lockstep line run (issue 19 MED 6, 7)."""
    path = scenario_file(runner, "far_stamps", SHORT_LINE)
    observed, held = [], True
    for what in ("joint state", "wrench"):
        def publish(node, what=what):
            if what == "joint state":
                pub = node.create_publisher(JointState, "/joint_states", CONTROL_QOS)
                msg = JointState(name=JOINT_NAMES, position=list(
                    map(float, DEFAULT_INITIAL_JOINT_POSITIONS)), velocity=[0.0] * 6)
                msg.header.stamp = seconds_to_stamp(1.79e9)
            else:
                pub = node.create_publisher(WrenchStamped, "/reference/wrench", REFERENCE_QOS)
                msg = make_wrench_stamped(0.001, "world", (5.0, 0.0, 0.0))
            deadline = time.monotonic() + 5.0
            while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                time.sleep(0.01)
            pub.publish(msg)
        probe = _inject_when_running(runner, publish)
        code, out = _launch(runner, path, f"launch_far_{what.replace(' ', '_')}")
        sent = probe.sent.is_set()
        probe.close()
        topic = "/joint_states" if what == "joint state" else "/reference/wrench"
        named = f"{topic} stamped" in out
        dry = out.count("ran dry") + out.count("no command answers")
        held &= code == 0 and sent and named and dry == 0
        observed.append(f"{what}: sent {sent}, exit {code}, refused and named {named}, "
                        f"stalls/holds {dry}")
    return Outcome("refused with a warning naming the topic and the stamp; the run goes on "
                   "(no hold, no stall), exit 0", "; ".join(observed), held)


def nan_flood_lockstep(runner, _options):
    """NaN commands at ~2 kHz from a second publisher during a lockstep run (MED 8). The sim takes
    any publisher's commands here (accept_any_command_publisher: the NaNs must reach its check,
    not be refused as foreign, HIGH 5), and the flood begins once the sim publishes: a command
    publisher already on the domain makes puma_launch refuse to start (HIGH 1)."""
    probe = Listener(runner.domain, {}, "fault_flooder")
    stop = threading.Event()

    def flood():
        while not stop.is_set() and not probe.node.count_publishers("/joint_states"):
            time.sleep(0.01)
        pub = probe.node.create_publisher(Float64MultiArray, "/effort_controller/commands",
                                          CONTROL_QOS)
        while not stop.is_set():
            pub.publish(Float64MultiArray(data=[math.nan] * 6))
            time.sleep(0.0005)

    thread = threading.Thread(target=flood, daemon=True)
    thread.start()
    overrides = {**SHORT_LINE, "puma_sim": {**SHORT_LINE["puma_sim"],
                                            "accept_any_command_publisher": True}}
    try:
        code, out = _launch(runner, scenario_file(runner, "nan_flood", overrides), "launch_nan")
    finally:
        stop.set()
        thread.join()
        probe.close()
    stats = dict(re.findall(r"(\w+) ([-\d.]+)", (re.findall(r"statistics: (mode .*)", out)
                                                  or [""])[-1]))
    held = stats.get("held_command_steps")
    return Outcome("held_command_steps 0 (only the controller's valid commands answer), "
                   "rejected commands counted, exit 0",
                   f"exit {code}, held_command_steps {held}, rejected_commands "
                   f"{stats.get('rejected_commands')}", code == 0 and held == "0"
                   and int(stats.get("rejected_commands", 0)) > 0)


def huge_scenario(runner, _options):
    """A 12 MB scenario (800 000 names in lockstep_wait_for) to puma_launch, and a params file
    with them to puma_sim (MED 9)."""
    sections = load_scenario("scenarios/line.yaml", None)
    sections["puma_sim"]["ros__parameters"]["lockstep_wait_for"] = [
        f"n{k:06d}" for k in range(800_000)]
    path = runner.work / "huge.yaml"
    path.write_text(yaml.safe_dump(sections, sort_keys=False, width=1 << 30))
    size = path.stat().st_size
    t0 = time.monotonic()
    launch = subprocess.run([BIN / "puma_launch", path], env=runner.env, capture_output=True,
                            text=True, timeout=300)
    launch_time = time.monotonic() - t0
    params = runner.work / "huge_params.yaml"
    params.write_text(yaml.safe_dump({"puma_sim": {"ros__parameters": {
        "mode": "lockstep", "lockstep_wait_for": sections["puma_sim"]["ros__parameters"][
            "lockstep_wait_for"]}}}, width=1 << 30))
    t0 = time.monotonic()
    sim = runner.node("puma_sim", "--params-file", params)
    try:
        sim.wait(300)
    except subprocess.TimeoutExpired:
        pass
    code, out = runner.stop(sim)
    sim_time = time.monotonic() - t0
    launch_line = (launch.stdout + launch.stderr).strip().splitlines()[-1:]
    sim_line = next((x for x in out.splitlines() if "limit is" in x), "")
    ok = (launch.returncode == 1 and "the limit of a scenario file is" in launch.stdout
          + launch.stderr and code == 2 and "has 800000 values, the limit is 1024" in sim_line)
    return Outcome("puma_launch refuses (size and limit), puma_sim exits 2 naming the "
                   "parameter and the limit, both within seconds",
                   f"{size / 1e6:.1f} MB; launch exit {launch.returncode} in {launch_time:.1f} s"
                   f": '{launch_line[0][-100:] if launch_line else ''}'; sim exit {code} in "
                   f"{sim_time:.1f} s: '{sim_line.split(']: ')[-1][:110]}'", ok)


def resume_unfit_record(runner, _options):
    """puma_experiment --resume over a results.jsonl whose records carry an extra field, lack
    one (MED 10)."""
    out_dir = runner.work / "resume"
    argv = [BIN / "puma_experiment", "scenarios/line.yaml", "--algorithm", "admittance",
            "--sweep", "trajectory:duration=1.8,2.0", "--backend", "inprocess", "-o", out_dir]
    first = subprocess.run(argv, env=runner.env, capture_output=True, text=True, timeout=600)
    log = out_dir / "results.jsonl"
    if first.returncode != 0 or not log.is_file():
        return Outcome("-", f"the first sweep failed: {first.stderr[-200:]}", False)
    records = [json.loads(line) for line in log.read_text().splitlines()]
    records[0]["metrics"]["bogus"] = 1.0
    del records[1]["details"]
    log.write_text("".join(json.dumps(r) + "\n" for r in records))
    again = subprocess.run([*argv, "--resume"], env=runner.env, capture_output=True, text=True,
                           timeout=600)
    named = [x for x in again.stderr.splitlines() if "does not fit" in x]
    return Outcome("both runs again, each named; exit 0",
                   f"exit {again.returncode}; {len(named)} named: "
                   f"'{named[0][-90:] if named else ''}'",
                   again.returncode == 0 and len(named) == 2 and "Traceback" not in again.stderr)


def recorder_full_disk(runner, _options):
    """`puma_ros bag record` under a 200 KiB file-size limit (ulimit -f), a 1 kHz stream
    (HIGH 3)."""
    import resource
    limit = 200 * 1024
    bag = runner.work / "full_bag"
    log = runner.work / "full_recorder.log"
    with open(log, "w") as handle:
        recorder = subprocess.Popen(
            [BIN / "puma_ros", "bag", "record", "-o", bag, "--all"], env=runner.env,
            stdout=handle, stderr=subprocess.STDOUT, start_new_session=True,
            preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit)))
        stream = _stream(runner, 60)
        try:
            recorder.wait(90)
        except subprocess.TimeoutExpired:
            os.killpg(recorder.pid, signal.SIGKILL)
            recorder.wait()
        runner.stop(stream)
    out = log.read_text()
    try:
        stamps = _stamps_ms(bag)
    except Exception as exc:  # noqa: BLE001
        stamps, out = [], out + f" (unreadable: {exc})"
    reason = next((x for x in out.splitlines() if "recording stopped" in x), "")
    return Outcome("the recorder stops at the error, exits 3 naming it, the bag is readable "
                   "and holds the stream's first messages contiguous",
                   f"exit {recorder.returncode}: '{reason[-80:]}'; /joint_states 0 .. "
                   f"{len(stamps) - 1} ms contiguous {stamps == list(range(len(stamps)))}",
                   recorder.returncode == 3 and bool(reason) and len(stamps) > 50
                   and stamps == list(range(len(stamps))))


def _result(out):
    return next((x.split("result: ", 1)[1] for x in out.splitlines()
                 if "[puma_launch] result:" in x), "")


REALTIME = {"puma_sim": {"mode": "realtime", "duration": 3.0, "thread_priority": 50},
            "force_controller": {"thread_priority": 50, "ft_max_age": 0.005},
            "trajectory": {"duration": 2.5}}


def realtime_recording(runner, _options):
    """puma_launch --record on a real-time run (thread_priority 50, the README's settings),
    two cores (HIGH 2)."""
    path = scenario_file(runner, "realtime_record", REALTIME)
    code, out = _launch(runner, path, "launch_rt_record", "--record", runner.work / "rt_bag")
    result = _result(out)
    share = re.search(r"the bag holds (\d+) of the (\d+) /joint_states", result)
    kept = f"{share.group(1)} of {share.group(2)}" if share else "?"
    ok = code == 0 and share is not None and int(share.group(1)) >= 0.99 * int(share.group(2))
    return Outcome(">= 99 % of the published /joint_states in the bag; exit 0 (3 if less, "
                   "or no result)", f"exit {code}, {kept} in the bag; "
                   f"'{result[-120:]}'", ok)


def realtime_force_bound(runner, options):
    """Real time (thread_priority 50) beside two busy processes, recorded: the sim's force
    bound (max_contact_force 200 N) holds (HIGH 4); ``--hog-runs`` times."""
    path = scenario_file(runner, "realtime_bound", REALTIME)
    observed, held = [], True
    for k in range(options.hog_runs):
        hogs = [runner.start([sys.executable, "-c", "while True: pass"], f"hog_b{k}_{i}")
                for i in range(2)]
        try:
            code, out = _launch(runner, path, f"launch_rt_bound_{k}", "--record",
                                runner.work / f"bound_bag_{k}")
        finally:
            for hog in hogs:
                runner.stop(hog, signal.SIGKILL)
        result = _result(out)
        peak = re.search(r"peak contact force ([\d.e+]+) N", result)
        within = "within the sim's max_contact_force" in result
        held &= within and (code == 0 or "LOST" in result)
        observed.append(f"exit {code}, peak {peak.group(1) if peak else '?'} N, within "
                        f"{within}, guard steps {out.count('near max_contact_force')} warnings")
    return Outcome("peak |F| <= 200 N (the sim's max_contact_force); a run above it exits 3",
                   "; ".join(observed), held)


# -- issue 19: supervision, command ownership, the launcher's and the CLI's errors -----------------

LONG_LINE = {"trajectory": {"approach_time": 0.3, "line_length": 0.1, "speed": 0.01,
                            "duration": 12.0},
             "puma_sim": {"duration": 13.0}}
STALE_DONE = """import rclpy
from std_msgs.msg import Bool
from puma_force_control.ros_common import LATCHED_QOS
rclpy.init()
node = rclpy.create_node("trajectory")
node.create_publisher(Bool, "/trajectory/done", LATCHED_QOS).publish(Bool(data=True))
print("done latched", flush=True)
rclpy.spin(node)
"""
INTRUDER = """import rclpy
from std_msgs.msg import Float64MultiArray
from puma_force_control.ros_common import CONTROL_QOS
rclpy.init()
node = rclpy.create_node("intruder")
pub = node.create_publisher(Float64MultiArray, "/effort_controller/commands", CONTROL_QOS)
while pub.get_subscription_count() == 0:   # once the sim hears it, else the burst is lost
    rclpy.spin_once(node, timeout_sec=0.05)
print("publishing", flush=True)
sign = 1.0
for _ in range(50000):   # a burst as fast as it can (a sustained one only slows a lockstep run)
    sign = -sign
    pub.publish(Float64MultiArray(data=[sign * 50.0] * 6))
print("flood over", flush=True)
rclpy.spin(node)
"""


def _started(output) -> dict:
    return {name: int(pid) for name, pid in re.findall(r"started (\w+) \(pid (\d+)\)", output)}


def _alive(pid) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _script(runner, name, source):
    path = runner.work / f"{name}.py"
    path.write_text(source)
    return runner.start([sys.executable, path], name)


def launcher_kill(runner, _options):
    """SIGKILL to puma_launch mid-run (--record: the recorder too); then on the same domain a
    broken run (--robot nosuchrobot) and a run beside a stale trajectory's latched done."""
    scenario = scenario_file(runner, "long_line", LONG_LINE)
    launcher = runner.start([BIN / "puma_launch", scenario, "--record", runner.work / "kill_run"],
                            "launcher_killed")
    runner.wait_for_output(launcher, "[puma_sim]", 60)
    pids = _started(runner.output(launcher))
    runner.stop(launcher, signal.SIGKILL)
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and any(_alive(p) for p in pids.values()):
        time.sleep(0.2)
    left = [name for name, pid in pids.items() if _alive(pid)]
    broken = subprocess.run([BIN / "puma_launch", scenario_file(runner, "short", SHORT_LINE),
                             "--robot", "nosuchrobot"], env=runner.env, capture_output=True,
                            text=True, timeout=120)
    stale = _script(runner, "stale_trajectory", STALE_DONE)
    runner.wait_for_output(stale, "done latched", 30)
    beside = subprocess.run([BIN / "puma_launch", scenario_file(runner, "short", SHORT_LINE)],
                            env=runner.env, capture_output=True, text=True, timeout=120)
    runner.stop(stale)
    refused = beside.returncode == 1 and "/trajectory already running" in beside.stderr \
        and "task done" not in beside.stdout
    return Outcome("every node of the killed launcher gone; the broken run exits 1 before "
                   "starting a node; the run beside a stale trajectory refuses, naming it",
                   f"{len(pids)} nodes ({', '.join(pids)}), alive 60 s after the kill: "
                   f"{left or 'none'}; --robot nosuchrobot: exit {broken.returncode}, "
                   f"started a node: {bool(_started(broken.stdout))}; beside the stale done: exit "
                   f"{beside.returncode}, '{beside.stderr.strip().splitlines()[-1][:110]}'",
                   len(pids) >= 4 and not left and broken.returncode == 1
                   and not _started(broken.stdout) and refused)


def command_intruder(runner, _options):
    """A second /effort_controller/commands publisher (valid torques as fast as it can) during
    a recorded lockstep run, against the same run without it."""
    scenario = scenario_file(runner, "short_intruded", SHORT_LINE)
    lines, outputs = [], []
    for attacked in (False, True):
        launch = runner.start([BIN / "puma_launch", scenario, "--record",
                               runner.work / f"intruded_{attacked}", "--timeout", "120"],
                              f"launch_intruded_{attacked}")
        intruder = None
        # the intruder once the nodes run: a command publisher already on the domain makes
        # puma_launch refuse to start (HIGH 1); it bursts once the sim subscribes
        if attacked and runner.wait_for_output(launch, "started puma_sim", 60):
            intruder = _script(runner, "intruder", INTRUDER)
        try:
            launch.wait(200)
        except subprocess.TimeoutExpired:
            pass
        code, out = runner.stop(launch)
        if intruder is not None:
            runner.stop(intruder)
        outputs.append(out)
        lines.append((code, next((x[x.index("[puma_launch]"):] for x in out.splitlines()
                                  if "[puma_launch] result:" in x), "no result")))
    warned = re.search(r"command from /intruder refused.*", outputs[1])
    # the result's figures; how far the bag goes (the step the stop came at) may differ by one
    figures = [(code, line.split("; the bag holds")[0]) for code, line in lines]
    return Outcome("the run's result equals the clean run's; a warning names the intruder",
                   f"clean: {lines[0]}; attacked: {lines[1]}; warning: "
                   f"'{warned.group(0)[:90] if warned else 'none'}'",
                   figures[0][0] == 0 and figures[0] == figures[1] and bool(warned))


def recorder_sigint(runner, _options):
    """SIGINT to the recorder of a recorded run: it closes the bag and exits 0."""
    scenario = scenario_file(runner, "long_line_recorded", LONG_LINE)
    launcher = runner.start([BIN / "puma_launch", scenario, "--record",
                             runner.work / "sigint_run"], "launcher_recorder_sigint")
    runner.wait_for_output(launcher, "[puma_sim]", 60)
    time.sleep(2.0)
    os.kill(_started(runner.output(launcher))["recorder"], signal.SIGINT)
    try:
        launcher.wait(120)
    except subprocess.TimeoutExpired:
        pass
    code, out = runner.stop(launcher)
    line = next((x for x in out.splitlines() if "recorder stopped" in x or "died" in x), "")
    return Outcome("not a death: exit 3, 'recorder stopped cleanly'",
                   f"exit {code}: '{line[:110]}'",
                   code == 3 and "recorder stopped cleanly" in line and "died" not in out)


def launcher_cli_errors(runner, _options):
    """The launcher's and puma_experiment's bad input: one line each, no traceback."""
    import socket
    checks = []
    short = scenario_file(runner, "short_cli", SHORT_LINE)

    def launch(*args):
        return subprocess.run([BIN / "puma_launch", short, *args], env=runner.env,
                              capture_output=True, text=True, timeout=120)

    def experiment(*args):
        return subprocess.run([BIN / "puma_experiment", short, *args], env=runner.env,
                              capture_output=True, text=True, timeout=120, cwd=runner.work)

    def one_line(result, text):
        return result.returncode != 0 and text in result.stderr \
            and "Traceback" not in result.stderr + result.stdout

    existing = runner.work / "existing_bag"
    existing.mkdir(exist_ok=True)
    checks.append(("--record of an existing folder", one_line(launch("--record", existing),
                                                              "it exists already")))
    bad = runner.work / "bad_list.yaml"
    bad.write_text(yaml.safe_dump(with_overrides(load_scenario("scenarios/line.yaml"), {
        "puma_sim": {"torque_limits": ["a"] * 6}})))
    result = subprocess.run([BIN / "puma_launch", bad], env=runner.env, capture_output=True,
                            text=True, timeout=120)
    checks.append(("a list of strings for torque_limits",
                   one_line(result, "puma_sim parameter torque_limits")))
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        checks.append((f"--view-port {port} in use", one_line(
            launch("--view-port", str(port)), f"held by pid {os.getpid()}")))
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = Path(tempfile.gettempdir()) / f"puma_launch_{dead.pid}_fault"
    stale.mkdir(exist_ok=True)
    result = launch("--robot", "nosuchrobot")
    checks.append(("a killed launcher's folder removed at the next start", not stale.exists()
                   and f"removed {stale}" in result.stdout))
    checks.append(("empty --sweep", one_line(experiment("--sweep", "trajectory:speed="),
                                             "no values")))
    checks.append(("unwritable -o", one_line(experiment("-o", "/proc/forbidden"),
                                             "cannot write there")))
    many = ",".join(str(0.01 + 0.0001 * k) for k in range(200))
    result = experiment("--sweep", f"trajectory:speed={many}", "-o", runner.work / "many")
    checks.append(("200-run sweep without --yes", one_line(result, "add --yes")
                   and "200 runs, about" in result.stdout))
    # SIGINT back to its default first: a shell's background job inherits it ignored
    restore = "import os, signal, sys; signal.signal(2, signal.SIG_DFL); os.execv(sys.argv[1], " \
              "sys.argv[1:])"
    proc = runner.start([sys.executable, "-c", restore, BIN / "puma_experiment", short, "-o",
                         runner.work / "interrupted", "--jobs", "1", "--domain-base",
                         str(runner.domain)], "experiment_ctrl_c")
    time.sleep(8.0)
    code, out = runner.stop(proc, signal.SIGINT, 60.0)
    checks.append(("Ctrl-C of puma_experiment", code == 130 and "interrupted" in out
                   and "Traceback" not in out))
    return Outcome("each refused with one line naming the problem",
                   "; ".join(f"{name}: {'ok' if ok else 'NO'}" for name, ok in checks),
                   all(ok for _, ok in checks))


ATTACKS = {
    "overflowing_command": ("1. a finite command whose sum overflows", overflowing_command),
    "absurd_joint_state": ("2. a finite but absurd joint state (qd = 1e200)", absurd_joint_state),
    "huge_desired_force": ("3. desired force 1e6 N (real nodes)", huge_desired_force),
    "backoff_every_law": ("3. back-off of every law (in-process)", backoff_every_law),
    "set_point_windup": ("4. F_D 15 -> 200 -> 5 N, integrating laws", set_point_windup),
    "lockstep_startup": ("5. recorded lockstep launches in a row", lockstep_startup),
    "realtime_cpu_hog": ("6. real time under two busy processes", realtime_cpu_hog),
    "second_simulator": ("7. a second puma_sim on the domain", second_simulator),
    "recorder_stop": ("8. recorder SIGTERM under a steady 1 kHz stream", recorder_stop),
    "recorder_kill": ("8. recorder SIGKILL, then bag reindex", recorder_kill),
    "controller_signals": ("9. controller stops by signal", controller_signals),
    "clear_errors": ("10-13. clear errors", clear_errors),
    "far_stamps": ("19/M6-7. stamps far from the run's clock", far_stamps),
    "nan_flood_lockstep": ("19/M8. a NaN flood in lockstep", nan_flood_lockstep),
    "huge_scenario": ("19/M9. a 12 MB scenario", huge_scenario),
    "resume_unfit_record": ("19/M10. --resume over records that do not fit",
                            resume_unfit_record),
    "recorder_full_disk": ("19/H3. the recorder on a full disk (ulimit -f)", recorder_full_disk),
    "realtime_recording": ("19/H2. recording a real-time run", realtime_recording),
    "realtime_force_bound": ("19/H4. the force bound in real time under load",
                             realtime_force_bound),
    "launcher_kill": ("19.1 launcher SIGKILLed; runs beside a stale one", launcher_kill),
    "command_intruder": ("19.5 a second command publisher", command_intruder),
    "recorder_sigint": ("19.11 recorder SIGINT mid-run", recorder_sigint),
    "launcher_cli_errors": ("19 LOW: the launcher's and CLI's bad input", launcher_cli_errors),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--launches", type=int, default=10)
    parser.add_argument("--hog-runs", type=int, default=3)
    parser.add_argument("--only", nargs="*", choices=list(ATTACKS))
    parser.add_argument("--domain", type=int, default=int(os.environ.get("FAULT_DOMAIN", 65)))
    parser.add_argument("--work", type=Path)
    parser.add_argument("--json", type=Path, help="also write the outcomes here")
    args = parser.parse_args(argv)
    work = args.work or Path(tempfile.mkdtemp(prefix="fault_injection_"))
    work.mkdir(parents=True, exist_ok=True)
    runner = Runner(args.domain, work)
    outcomes = {}
    started = time.monotonic()
    print(f"fault injection on ROS domain {args.domain}, logs in {work}", flush=True)
    for name in args.only or ATTACKS:
        title, attack = ATTACKS[name]
        t0 = time.monotonic()
        try:
            outcome = attack(runner, args)
        except Exception as exc:  # an attack that breaks the script did not hold
            outcome = Outcome("-", f"the attack failed: {exc!r}", False)
        finally:
            runner.stop_all()
        outcomes[name] = outcome
        print(f"attack:   {title} ({time.monotonic() - t0:.0f} s)\nexpected: {outcome.expected}"
              f"\nobserved: {outcome.observed}\nheld:     {'yes' if outcome.held else 'NO'}\n",
              flush=True)
    held = sum(o.held for o in outcomes.values())
    print(f"{held} of {len(outcomes)} attacks held, {time.monotonic() - started:.0f} s")
    if args.json:
        args.json.write_text(json.dumps({k: vars(v) for k, v in outcomes.items()}, indent=1,
                                    default=lambda o: o.item() if hasattr(o, "item") else str(o)))
    return 0 if held == len(outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())
