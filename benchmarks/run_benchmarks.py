"""The speed benchmarks of issue 7, each figure measured in this one run next to its limit.

    python benchmarks/run_benchmarks.py [--quick] [--skip-campaign] [--json PATH] [--profile DIR]

1. lockstep closed loop through the real nodes (puma_launch, circle x admittance, 1 kHz):
   real-time factor, beside the limits measured here: PyBullet stepping alone (raw
   stepSimulation, and SimWorld.step with torques) and a bare rclpy ping-pong round trip between
   two processes (benchmarks/ping_pong.py), each as the highest real-time factor at 1 kHz;
2. real-time mode at 1 kHz for 30 s (5 s with --quick): share of cycles with a fresh command,
   state -> command latency p50/p99/max, missed cycles;
3. controller compute per cycle of each of the seven laws (law.step with its IK and model calls)
   p50/p99, against the cost of the model calls alone;
4. the same task in-process (core classes wired to SimWorld, no DDS, benchmarks/inprocess.py);
5. the `reproduce` campaign: wall time, and its scaling with the parallel workers; 5b. the
   same campaign in-process (`--backend inprocess --jobs 2`), target 60 s;
6. the recorder: messages/s recorded with zero loss, against the publication rate;
7. the engines (puma_force_control/tools/engine.py): the same runs on the local process pool
   and on a local Ray, in-process and through the nodes: wall time, runs per hour per core, Ray's
   start-up, and whether the results are identical;
8. stability maps: an 8 x 8 map in-process (per-cell cost, extrapolated to 32 x 32) and, without
   --quick, a measured 32 x 32 map.
9. puma_view: the lockstep real-time factor of figure 1's run with the view attached
   (``puma_launch --view``, no browser on the page: it draws at 2 Hz then) against without, runs
   alternating, target within 5 %; the view's CPU share of one core.

It prints a table (figure | measured | limit/target | ratio | met? | load) and writes every raw
number, the date, the load average and the command to JSON (default benchmarks/results.json).
Every ROS process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST on its own ROS_DOMAIN_ID in
110..130. No timing here is a test: the numbers depend on the machine and on its load.
"""
import argparse
import datetime
import gc
import json
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import yaml

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from puma_force_control.tools.engine import RAY_WORKER_NICENESS  # noqa: E402

import inprocess  # noqa: E402  (benchmarks/inprocess.py)

SCENARIO = "scenarios/circle.yaml"
RATE_HZ = 1000.0
# one ROS_DOMAIN_ID per measurement, all within 110..130 (tests: 1..90, experiments: 102..109)
DOMAINS = {"lockstep": 111, "realtime": 112, "ping_pong": 113, "recorder": 114, "view": 115,
           "profile": 118,
           "campaign": 120,   # the campaign uses 120 .. 120 + jobs - 1
           "engines": 124}    # 124 .. 124 + jobs - 1
# the campaigns' targets are issue 18's, for the thesis setup on converged physics (16 substeps,
# T = 1 ms): the reproduce campaign through the nodes in 20 min, in-process in 3 min (2 jobs)
TARGETS = {"lockstep_rtf": 2.5, "fresh_share": 0.999, "latency_p99_us": 1000.0,
           "compute_p99_us": 100.0, "inprocess_rtf": 20.0, "campaign_s": 1200.0,
           "map_32_s": 600.0, "view_rtf_ratio": 0.95, "inprocess_campaign_s": 180.0}
MAP_SCENARIO = ("scenarios/line.yaml", "--algorithm", "stiffness")
MAP_GRID = ("force_controller:stiffness.k_f=0.0001:0.1:{n}:log",
            "puma_sim:environment_stiffness=1000:1000000:{n}:log")
BIN = Path(sys.executable).parent
STAT_RE = re.compile(r"statistics: (mode .*)$")
_STARTED = []   # every process this script started (killed by process group on exit)


def load() -> list:
    return [round(x, 2) for x in os.getloadavg()]


def ros_env(domain: int) -> dict:
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain),
                PYTHONUNBUFFERED="1")


def tool(name: str) -> str:
    candidate = BIN / name
    return str(candidate) if candidate.exists() else shutil.which(name) or name


def start(argv, env, **kwargs) -> subprocess.Popen:
    """A child in its own process group (so that stop() reaches its children too)."""
    proc = subprocess.Popen(argv, env=env, start_new_session=True, **kwargs)
    _STARTED.append(proc)
    return proc


def stop(proc: subprocess.Popen, grace: float = 5.0):
    """SIGINT, then SIGTERM, then SIGKILL to the child's process group."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            break
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        try:
            proc.wait(grace)
        except subprocess.TimeoutExpired:
            continue
    try:   # the leader is gone; its group may still hold grandchildren
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def stop_all_started():
    for proc in _STARTED:
        stop(proc, grace=2.0)


def percentiles(values_us) -> dict:
    a = np.asarray(values_us, float)
    return {"p50_us": float(np.percentile(a, 50)), "p99_us": float(np.percentile(a, 99)),
            "max_us": float(a.max()), "mean_us": float(a.mean()), "n": int(a.size)}


def parse_statistics(text: str) -> dict:
    """The sim's exit line 'statistics: mode lockstep, sim_time 6.501, ...' as a dict."""
    found = None
    for line in text.splitlines():
        m = STAT_RE.search(line)
        if m:
            found = m.group(1)
    if found is None:
        raise RuntimeError("no statistics line from puma_sim")
    out = {}
    for item in found.split(", "):
        key, _, value = item.partition(" ")
        try:
            out[key] = float(value)
        except ValueError:
            out[key] = value
    return out


class NodeCpu:
    """Follows a puma_launch log for the nodes' pids and samples their CPU time (utime + stime)
    until they exit: the last sample is each node's CPU seconds for the whole run."""

    def __init__(self, log_path: Path, period=0.1):
        self.cpu = {}
        self.series = {}    # name -> [(wall time, cpu seconds), ...]
        self._log_path = log_path
        self._period = period
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        pids = {}
        while not self._done.is_set():
            try:
                text = self._log_path.read_text(errors="replace")
            except OSError:
                text = ""
            for name, pid in re.findall(r"started (\S+) \(pid (\d+)\)", text):
                pids.setdefault(name, int(pid))
            for name, pid in pids.items():
                try:
                    value = _cpu_seconds(pid)
                except (OSError, IndexError, ValueError):
                    continue   # exited: keep the last sample
                if value >= self.cpu.get(name, 0.0):   # a zombie reads 0
                    self.cpu[name] = value
                    self.series.setdefault(name, []).append((time.perf_counter(), value))
            self._done.wait(self._period)

    def stop(self) -> dict:
        self._done.set()
        self._thread.join(2.0)
        return dict(self.cpu)

    def rate(self, t_from, t_to) -> dict:
        """Each node's CPU seconds per wall second between two perf_counter times."""
        out = {}
        for name, series in self.series.items():
            inside = [(t, c) for t, c in series if t_from <= t <= t_to]
            if len(inside) >= 2 and inside[-1][0] > inside[0][0]:
                out[name] = (inside[-1][1] - inside[0][1]) / (inside[-1][0] - inside[0][0])
        return out


def launch(params_file, domain, log_path, timeout, extra_env=None, compose=False, extra_args=()):
    """puma_launch PARAMS --domain-id N [--compose] [extra_args]; (exit code, output, wall
    seconds, node CPU seconds)."""
    env = {**ros_env(domain), **(extra_env or {})}
    argv = [tool("puma_launch"), str(params_file), "--domain-id", str(domain),
            "--timeout", str(timeout), *(["--compose"] if compose else []), *extra_args]
    started = time.perf_counter()
    with open(log_path, "w", encoding="utf-8") as log:
        proc = start(argv, env, stdout=log, stderr=subprocess.STDOUT)
        cpu = NodeCpu(Path(log_path))
        try:
            code = proc.wait(timeout + 30.0)
        except subprocess.TimeoutExpired:
            stop(proc)
            code = -1
        cpu.stop()
    return (code, Path(log_path).read_text(errors="replace"), time.perf_counter() - started,
            cpu)


# -- 1. lockstep and its limits ------------------------------------------------------------------

def bench_lockstep(work: Path, repeats: int, compose=False) -> dict:
    """Lockstep runs through the three node processes, or (``compose``) puma_container: the
    three as nodes of one process, the controller served by the simulator's loop."""
    runs = []
    name = "lockstep_composed" if compose else "lockstep"
    for i in range(repeats):
        before = load()
        code, text, wall, cpu = launch(inprocess.config_file(SCENARIO), DOMAINS["lockstep"],
                                       work / f"{name}_{i}.log", timeout=300, compose=compose)
        if code != 0:
            raise RuntimeError(f"lockstep run exited {code}: see {work / f'lockstep_{i}.log'}")
        stats = parse_statistics(text)
        # CPU per step of each node in the loop's steady part (start-up excluded): the CPU rate
        # over the middle of the stepping, divided by the steps per second
        end = max((s[-1][0] for s in cpu.series.values()), default=0.0)
        loop = stats["wall_time"]
        rates = cpu.rate(end - 0.8 * loop, end - 0.1 * loop)
        per_step = {name: 1e6 * r / max(stats["steps_per_second"], 1e-9)
                    for name, r in rates.items()}
        runs.append({"statistics": stats, "launch_wall_s": wall, "load_before": before,
                     "load_after": load(), "cpu_seconds_total": cpu.cpu,
                     "cpu_share_steady": rates, "cpu_us_per_step": per_step,
                     "wall_us_per_step": 1e6 / max(stats["steps_per_second"], 1e-9)})
        print(f"  {name} run {i + 1}/{repeats}: real_time_factor "
              f"{stats['real_time_factor']:.3f}, load {load()[0]}", flush=True)
    rtfs = [r["statistics"]["real_time_factor"] for r in runs]
    return {"runs": runs, "real_time_factor_median": float(np.median(rtfs)),
            "real_time_factor_best": float(max(rtfs)), "load": load()}


# -- 7. puma_view attached -------------------------------------------------------------------------

def bench_view(work: Path, pairs: int) -> dict:
    """Figure 1's lockstep run without and with ``--view`` (alternating, so that the machine's
    load meets both alike): the RTF of each, their medians' ratio, the view's CPU share."""
    runs = {"without": [], "with": []}
    view_cpu = []
    for i in range(pairs):
        for mode, args in (("without", ()), ("with", ("--view", "--view-port", "0"))):
            code, text, wall, cpu = launch(inprocess.config_file(SCENARIO), DOMAINS["view"],
                                           work / f"view_{mode}_{i}.log", timeout=300,
                                           extra_args=args)
            if code != 0:
                raise RuntimeError(f"run {mode} the view exited {code}: see "
                                   f"{work / f'view_{mode}_{i}.log'}")
            stats = parse_statistics(text)
            runs[mode].append(stats["real_time_factor"])
            if mode == "with":
                end = max((s[-1][0] for s in cpu.series.values()), default=0.0)
                loop = stats["wall_time"]
                view_cpu.append(cpu.rate(end - 0.8 * loop, end - 0.1 * loop).get("puma_view"))
            print(f"  view run {i + 1}/{pairs} {mode}: real_time_factor "
                  f"{stats['real_time_factor']:.3f}, load {load()[0]}", flush=True)
    without, with_view = float(np.median(runs["without"])), float(np.median(runs["with"]))
    return {"rtf_without": runs["without"], "rtf_with": runs["with"],
            "rtf_without_median": without, "rtf_with_median": with_view,
            "ratio": with_view / without, "view_cpu_share": view_cpu, "load": load()}


def bench_pybullet(steps: int) -> dict:
    """Raw stepSimulation (the arm loaded by SimWorld) against SimWorld: its step (one 1 ms step of
    ``physics_substeps`` substeps at the default, the sim's whole work per control period), the
    marginal cost of one substep (from a world with one substep per step) and what a substep
    does besides stepSimulation (torque, joint read, tip position, contact force)."""
    import pybullet as p

    from puma_force_control import geometry
    from puma_force_control.robots.puma import PumaModel
    from puma_sim.config import SIM_PARAMETERS
    from puma_sim.world import SimWorld, contact_force

    substeps = next(spec.default for spec in SIM_PARAMETERS if spec.name == "physics_substeps")
    surfaces = geometry.surfaces_for("planar")

    def per_step_us(world, tau, chunks):
        times = []
        for _chunk in range(chunks):
            world.reset()
            for _ in range(1000):
                t0 = time.perf_counter_ns()
                world.step(tau)
                times.append(time.perf_counter_ns() - t0)
        return np.array(times) * 1e-3

    def component_us(fn, n=2000):
        t0 = time.perf_counter_ns()
        for _ in range(n):
            fn()
        return (time.perf_counter_ns() - t0) * 1e-3 / n

    chunks = max(1, steps // 1000)
    world = SimWorld(rate_hz=RATE_HZ, physics_substeps=substeps, surfaces=surfaces)
    single = SimWorld(rate_hz=RATE_HZ, physics_substeps=1, surfaces=surfaces)
    try:
        client, model = world.physics_client, world.model
        q0 = world.initial_joint_positions
        tau = PumaModel().gravity_torque(q0)   # holds the arm roughly still
        raw = []
        for _chunk in range(chunks):
            world.reset()
            start_ns = time.perf_counter_ns()
            for _ in range(1000):
                p.stepSimulation(physicsClientId=client)
            raw.append((time.perf_counter_ns() - start_ns) / 1000)
        per_step = per_step_us(world, tau, chunks)
        per_single = per_step_us(single, tau, chunks)
        world.reset()
        body, joints, forces = world._body, world._joints, tau.tolist()
        position = world.state.tip_position
        parts = {
            "setJointMotorControlArray": component_us(lambda: p.setJointMotorControlArray(
                body, joints, p.TORQUE_CONTROL, forces=forces, physicsClientId=client)),
            "getJointStates": component_us(lambda: p.getJointStates(body, joints,
                                                                    physicsClientId=client)),
            "tip position (model.fk)": component_us(lambda: model.fk(q0)),
            "contact force": component_us(lambda: contact_force(surfaces, world.contact,
                                                                position, np.zeros(3))),
        }
    finally:
        world.close()
        single.close()
    raw_us = float(np.median(raw)) * 1e-3
    step = percentiles(per_step)
    substep_us = ((float(np.median(per_step)) - float(np.median(per_single)))
                  / max(1, substeps - 1))
    return {"stepSimulation_us": raw_us, "stepSimulation_steps_per_s": 1e6 / raw_us,
            "stepSimulation_max_rtf": 1e6 / raw_us / RATE_HZ / substeps,
            "physics_substeps": substeps, "substep_us": substep_us,
            "substep_rest_us": substep_us - raw_us, "substep_parts_us": parts,
            "snapshot_us": float(np.median(per_single)) - substep_us,
            "simworld_step": step, "simworld_steps_per_s": 1e6 / step["mean_us"],
            "simworld_max_rtf": 1e6 / step["mean_us"] / RATE_HZ, "load": load()}


def bench_ping_pong(count: int, variant=()) -> dict:
    """benchmarks/ping_pong.py: default (SingleThreadedExecutor, as the nodes) or a variant."""
    env = ros_env(DOMAINS["ping_pong"])
    script = str(HERE / "ping_pong.py")
    echo = start([sys.executable, script, "echo", *variant], env, stdout=subprocess.DEVNULL,
                 stderr=subprocess.DEVNULL)
    try:
        out = subprocess.run([sys.executable, script, "measure", "--count", str(count), *variant],
                             env=env, capture_output=True, text=True, timeout=180)
    finally:
        stop(echo)
    if out.returncode != 0:
        raise RuntimeError(f"ping_pong measure failed: {out.stderr[-2000:]}")
    result = json.loads(out.stdout.strip().splitlines()[-1])
    result["max_rtf"] = result["round_trips_per_s"] / RATE_HZ
    result["load"] = load()
    return result


def bench_publish(count: int) -> dict:
    """CPU cost of one rclpy publish (JointState, CONTROL_QOS) with no subscriber and with one
    in another process (benchmarks/ping_pong.py echo), and of filling the sim's JointState."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from puma_force_control.robots import load_robot
    from puma_force_control.ros_common import CONTROL_QOS

    domain = DOMAINS["ping_pong"]
    echo = start([sys.executable, str(HERE / "ping_pong.py"), "echo"], ros_env(domain),
                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    context = Context()
    rclpy.init(context=context, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("benchmark_publish", context=context, enable_rosout=False,
                                 start_parameter_services=False)
        nobody = node.create_publisher(JointState, "/bench/nobody", CONTROL_QOS)
        command = node.create_publisher(Float64MultiArray, "/bench/nobody_command", CONTROL_QOS)
        one = node.create_publisher(JointState, "/bench/ping", CONTROL_QOS)
        deadline = time.monotonic() + 20.0
        while one.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        msg = JointState(name=list(load_robot().joint_names), position=[0.1] * 6, velocity=[0.0] * 6,
                         effort=[0.0] * 6)
        q = np.linspace(-1.0, 1.0, 6)
        cmd = Float64MultiArray(data=q.tolist())

        def cpu_us(fn, n=count, pause=0.0):
            out = []
            for _ in range(n):
                c0 = time.thread_time_ns()
                fn()
                out.append(time.thread_time_ns() - c0)
                if pause:
                    time.sleep(pause)
            return percentiles(np.array(out[n // 10:]) * 1e-3)

        def fill():
            msg.position = q.tolist()
            msg.velocity = q.tolist()
            msg.effort = q.tolist()
        result = {
            "joint_state_no_subscriber": cpu_us(lambda: nobody.publish(msg)),
            "joint_state_one_subscriber": cpu_us(lambda: one.publish(msg), pause=2e-4),
            "float64_multi_array_no_subscriber": cpu_us(lambda: command.publish(cmd)),
            "fill_joint_state_3_fields": cpu_us(fill),
            "matched": one.get_subscription_count(), "load": load()}
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        stop(echo)
    return result


# -- 2. real-time mode ---------------------------------------------------------------------------

def statistics_listener(domain):
    """Collects /puma_sim/statistics (once a second) on its own rclpy context: ``.reports``."""
    from diagnostic_msgs.msg import DiagnosticStatus

    from puma_force_control.ros_common import LATCHED_QOS, BackgroundNode

    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    listener = BackgroundNode("benchmark_statistics", domain, enable_rosout=False,
                              start_parameter_services=False)
    listener.reports = []

    def on_report(msg):
        values = {}
        for kv in msg.values:
            try:
                values[kv.key] = float(kv.value)
            except ValueError:
                values[kv.key] = kv.value
        listener.reports.append(values)

    listener.node.create_subscription(DiagnosticStatus, "/puma_sim/statistics", on_report,
                                      LATCHED_QOS)
    return listener


def steady_window(reports) -> dict:
    """Figures between the second report after the controller's first command and the last
    report: the loop without its start-up (the sim starts stepping before the controller is up)."""
    started = [i for i, r in enumerate(reports) if r.get("fresh_command_steps", 0) > 0]
    if not started or started[0] + 2 >= len(reports):
        return {}
    a, b = reports[started[0] + 1], reports[-1]
    steps = b["steps"] - a["steps"]
    if steps <= 0:
        return {}
    return {"steps": steps, "sim_seconds": b["sim_time"] - a["sim_time"],
            "fresh_share": (b["fresh_command_steps"] - a["fresh_command_steps"]) / steps,
            "held_steps": b["held_command_steps"] - a["held_command_steps"],
            "watchdog_steps": b["watchdog_steps"] - a["watchdog_steps"],
            "missed_deadlines": b["missed_deadlines"] - a["missed_deadlines"],
            "schedule_restarts": b["schedule_restarts"] - a["schedule_restarts"],
            "from_sim_time": a["sim_time"], "to_sim_time": b["sim_time"]}


# Real-time settings (docs/architecture.md): both loop threads SCHED_FIFO (a warning and normal
# priority where that is not permitted); the controller answers with the previous F/T sample
# rather than wait for a late one.
REALTIME_SIM = {"thread_priority": 50}
REALTIME_CONTROLLER = {"thread_priority": 50, "ft_max_age": 0.005}


def bench_realtime(work: Path, seconds: float, compose=False) -> dict:
    from puma_force_control.tools.experiment import load_scenario, with_overrides

    params = load_scenario(SCENARIO)
    trajectory = inprocess.merged(params)["trajectory"]
    # the sim stops itself after `seconds` (exit 0); the task lasts longer, so the statistics
    # cover exactly `seconds` of real-time cycles with the task running
    task_end = max(float(trajectory.get("duration", 0.0)), seconds + 1.0)
    params = with_overrides(params, {
        "puma_sim": {"mode": "realtime", "duration": float(seconds), **REALTIME_SIM},
        "force_controller": REALTIME_CONTROLLER, "trajectory": {"duration": task_end}})
    params_file = work / "realtime.yaml"
    params_file.write_text(yaml.safe_dump(params, sort_keys=False))
    listener = statistics_listener(DOMAINS["realtime"])
    before = load()
    try:
        log = work / ("realtime_composed.log" if compose else "realtime.log")
        code, text, wall, node_cpu = launch(params_file, DOMAINS["realtime"], log,
                                            timeout=seconds + 120, compose=compose)
        end = max((s[-1][0] for s in node_cpu.series.values()), default=0.0)
        cpu = node_cpu.rate(end - 0.8 * seconds, end - 0.1 * seconds)
    finally:
        time.sleep(0.5)
        listener.close()
    if code not in (0, 1) or (code == 1 and "died (exit code 0)" not in text):
        raise RuntimeError(f"realtime run exited {code}: see {log}")
    stats = parse_statistics(text)
    return {"seconds": seconds, "statistics": stats, "steady": steady_window(listener.reports),
            "reports": len(listener.reports), "fresh_share_whole_run":
                stats["fresh_command_steps"] / max(stats["steps"], 1),
            "load_before": before, "load": load(), "launch_wall_s": wall,
            "cpu_share_steady": cpu}


# -- 3. controller compute -----------------------------------------------------------------------

class CountingModel:
    """Forwards to a PumaModel and counts the calls of each method."""

    def __init__(self, model):
        self._model = model
        self.calls = Counter()

    def __getattr__(self, name):
        target = getattr(self._model, name)
        if not callable(target):
            return target

        def counted(*args, **kwargs):
            self.calls[name] += 1
            return target(*args, **kwargs)
        return counted


def compute_states(task, task_params, cycles, seed=0):
    """(t, q, qd, F, reference) along the path: q from IK of the reference pressed 3 mm into the
    wall, qd from J^-1 of the reference twist, plus small perturbations; F ~ 15 N on the wall."""
    from puma_force_control.robots import load_robot
    model = load_robot("puma560_thesis")
    rng = np.random.default_rng(seed)
    t0 = task_params.approach_time
    # ~1 ms apart along the path, never going back in time (ControlCycle would see a jump)
    times = t0 + np.arange(cycles) * min(1.0 / RATE_HZ, (task.path_end_time - t0) / cycles)
    q = np.array(task_params.initial_joint_positions, float)
    states = []
    for t in times:
        ref = inprocess.reference_at(task, float(t))
        p = np.array(ref.position, float)
        p[0] = task_params.wall_x + 0.003
        q = model.ik(p, ref.rotation, q)
        J = model.jacobian(q)
        twist = np.concatenate((ref.velocity, ref.angular_velocity))
        qd = np.linalg.solve(J, twist)
        qn = q + rng.normal(0.0, 1e-4, 6)
        qdn = qd + rng.normal(0.0, 1e-3, 6)
        force = np.array([15.0, 0.0, 0.0]) + rng.normal(0.0, [0.3, 0.1, 0.1])
        states.append((float(t), qn, qdn, force, ref))
    return states


def bench_compute(cycles: int) -> dict:
    from puma_force_control.control import ALGORITHMS, JointSpaceInnerLoop, Measurement
    from puma_force_control.force_sensing import ToolCompensation
    from puma_force_control.model import load_robot_parameters
    from puma_force_control.reference_buffer import ReferenceBuffer
    from puma_force_control.robots.puma import PumaModel
    from puma_force_control.tools.inprocess import feed
    from puma_force_control.trajectory import ReferenceStream, task_from_parameters

    model = PumaModel()
    warmup = 200
    dt = 1.0 / RATE_HZ
    setup = inprocess.scenario_setup(SCENARIO)
    task = task_from_parameters(setup.task_params)
    states = compute_states(task, setup.task_params, cycles + warmup)

    def timed(fn, items):
        """Wall-clock percentiles (us), and under "cpu" those of the thread's CPU time, which
        leaves out the time the thread was preempted (the machine is shared)."""
        wall, cpu = [], []
        for item in items:
            c0 = time.thread_time_ns()
            t0 = time.perf_counter_ns()
            fn(item)
            t1 = time.perf_counter_ns()
            cpu.append(time.thread_time_ns() - c0)
            wall.append(t1 - t0)
        return {**percentiles(np.array(wall[warmup:]) * 1e-3),
                "cpu": percentiles(np.array(cpu[warmup:]) * 1e-3)}

    # the model calls alone, on the same states
    model_calls = {
        "mass_matrix": timed(lambda s: np.diagonal(model.mass_matrix(s[1])), states),
        "mass_matrix_diagonal": timed(lambda s: model.mass_matrix_diagonal(s[1]), states),
        "gravity_torque": timed(lambda s: model.gravity_torque(s[1]), states),
        "nonlinear_torque": timed(lambda s: model.nonlinear_torque(s[1], s[2]), states),
        "ik": timed(lambda s: model.ik(s[4].position, s[4].rotation, s[1]), states),
        "fk": timed(lambda s: model.fk(s[1]), states),
        "jacobian": timed(lambda s: model.jacobian(s[1]), states),
    }
    # ArmState = M diagonal + N, as inner.observe does it
    inner = JointSpaceInnerLoop(model)
    model_calls["observe (M diag + N)"] = timed(lambda s: inner.observe(s[1], s[2]), states)

    laws = {}
    for name, cls in ALGORITHMS.items():
        law_setup = inprocess.scenario_setup(SCENARIO, algorithm=name)
        law_task = task_from_parameters(law_setup.task_params)
        law_states = compute_states(law_task, law_setup.task_params, cycles + warmup, seed=1)
        loop = JointSpaceInnerLoop(model, **law_setup.inner)
        law = cls(loop, **law_setup.gains)
        first = law_states[0]
        law.reset(Measurement(first[0], first[1], first[2], first[3]), first[4])
        measurements = [(Measurement(t, q, qd, f), ref) for t, q, qd, f, ref in law_states]
        gc_before = gc.get_count()
        stats = timed(lambda m, law=law: law.step(m[0], m[1], dt), measurements)
        # the model calls of one cycle, counted on a copy of the law
        counting = CountingModel(model)
        count_loop = JointSpaceInnerLoop(counting, **law_setup.inner)
        count_law = cls(count_loop, **law_setup.gains)
        count_law.reset(*measurements[0])
        counting.calls.clear()
        for m in measurements[warmup:warmup + 1000]:
            count_law.step(m[0], m[1], dt)
        per_cycle = {k: v / 1000 for k, v in counting.calls.items()}
        floor = sum(n * model_calls[k]["cpu"]["p50_us"] for k, n in per_cycle.items()
                    if k in model_calls)
        laws[name] = {**stats, "model_calls_per_cycle": per_cycle, "model_floor_p50_us": floor,
                      "ik_failures": loop.failures, "gc_counts_before": gc_before}

    # node side: F/T -> F (ToolCompensation), ReferenceBuffer.sample, the whole core cycle
    params = load_robot_parameters()
    sensing = ToolCompensation(model, (0.0, 0.0, params.tool_length - params.ft_sensor_offset))
    arms = [(s[0], inner.observe(s[1], s[2]), s[2]) for s in states]
    for _, arm, _ in arms:
        arm.rotation, arm.jacobian   # noqa: B018 - computed outside the timing

    def compensate(item):
        t, arm, qd = item
        acc = sensing.com_acceleration(t, arm.rotation, arm.jacobian @ qd)
        sensing(arm.rotation, (0.0, 0.0, -15.0), acc)
    tool_compensation = timed(compensate, arms)

    buffer = ReferenceBuffer()
    stream = ReferenceStream(task)
    t_ns_list = [int(round(s[0] * 1e9)) for s in states]
    # feed the horizons the trajectory node would have sent up to each time
    now = 0
    samples_buffer = []
    for t_ns in sorted(t_ns_list):
        while now <= t_ns + 50_000_000:
            feed(buffer, stream.tick(now))
            now += 1_000_000
        t0 = time.perf_counter_ns()
        buffer.sample(t_ns * 1e-9)
        samples_buffer.append(time.perf_counter_ns() - t0)
    reference_buffer = percentiles(np.array(samples_buffer[warmup:]) * 1e-3)

    # one full node cycle of admittance: ControlCycle.step, what ForceController runs per joint
    # state (minus ROS and the ReferenceBuffer)
    from puma_force_control.control import ControlCycle
    cycle = ControlCycle(model, "admittance", setup.gains, **setup.inner)
    ft_reading = (0.0, 0.0, -15.0)

    def node_cycle(s):
        t, q, qd, _, ref = s
        cycle.step(t, q, qd, ft_reading, ref, dt)
    node_core = timed(node_cycle, states)
    return {"cycles": cycles, "model_calls": model_calls, "laws": laws,
            "tool_compensation": tool_compensation, "reference_buffer_sample": reference_buffer,
            "node_core_cycle_admittance": node_core,
            "node_core_cycle_with_buffer_p50_us": node_core["p50_us"] + reference_buffer["p50_us"],
            "load": load()}


# -- 4. in-process -------------------------------------------------------------------------------

def bench_inprocess(repeats: int) -> dict:
    setup = inprocess.scenario_setup(SCENARIO)
    runs = []
    for _ in range(repeats):
        sim, wall, samples = inprocess.run_inprocess(setup.task_params, setup.algorithm,
                                                     setup.gains, setup.duration, setup.surface,
                                                     inner=setup.inner)
        runs.append({"sim_seconds": sim, "wall_seconds": wall, "real_time_factor": sim / wall,
                     "setup_seconds": samples["setup_seconds"],
                     "ik_failures": samples["ik_failures"],
                     "steady_force": inprocess.steady_force(setup.task_params, samples),
                     "load": load()})
    rtfs = [r["real_time_factor"] for r in runs]
    return {"runs": runs, "real_time_factor_median": float(np.median(rtfs)),
            "real_time_factor_best": float(max(rtfs)), "steady_force": runs[-1]["steady_force"],
            "load": load()}


# -- 5. campaign ---------------------------------------------------------------------------------

def campaign(work: Path, jobs: int, only=None, timeout=3600.0, backend="nodes") -> dict:
    """`puma_experiment reproduce -o OUT --jobs N --domain-base 120 [--only ...] [--backend B]`
    (domains 120+: the runner's default 102+ may be in use by another campaign on this
    machine)."""
    out = work / f"campaign_{'_'.join(only) if only else 'full'}_{backend}_j{jobs}"
    argv = ["reproduce", "-o", str(out), "--jobs", str(jobs),
            "--domain-base", str(DOMAINS["campaign"]), "--backend", backend] + \
        (["--only", *only] if only else [])
    before = load()
    code, wall, text, log = run_experiment(work, out.name, argv, DOMAINS["campaign"], timeout)
    m = re.search(r"(\d+) runs in ([\d.]+) s with (\d+) parallel", text)
    run_times = [float(x) for x in re.findall(r"\]\s.*?: ([\d.]+) s, ", text)]
    failed = re.findall(r"^\s+(\S+/\S+): (.*)$", text, re.M)
    result = {"command": "puma_experiment " + " ".join(argv), "jobs": jobs, "backend": backend,
              "exit_code": code,
              "wall_seconds": wall, "runs": int(m.group(1)) if m else len(run_times),
              "runs_seconds": float(m.group(2)) if m else None,
              "mean_run_seconds": float(np.mean(run_times)) if run_times else None,
              "failed_runs": len(failed), "failures": failed[:10], "log": str(log),
              "load_before": before, "load": load()}
    print(f"  campaign {' '.join(only) if only else 'full'} --jobs {jobs}: {wall:.1f} s, exit "
          f"{code}, {result['runs']} runs, {len(failed)} failed, load {load()[0]}", flush=True)
    return result


def run_experiment(work: Path, name: str, argv, domain: int, timeout: float):
    """`puma_experiment ARGV` in WORK, its output to WORK/NAME.log: (exit code, wall seconds,
    output, log path); -1 on timeout."""
    started = time.perf_counter()
    log = work / (name + ".log")
    with open(log, "w", encoding="utf-8") as f:
        proc = start([tool("puma_experiment"), *argv], ros_env(domain), stdout=f,
                     stderr=subprocess.STDOUT, cwd=str(work))
        try:
            code = proc.wait(timeout)
        except subprocess.TimeoutExpired:
            stop(proc)
            code = -1
    return code, time.perf_counter() - started, log.read_text(errors="replace"), log


def bench_campaign(work: Path, full: bool, full_jobs, subset_jobs) -> dict:
    out = {"subset": [campaign(work, j, ["line_all"]) for j in subset_jobs]}
    if len(out["subset"]) >= 2 and out["subset"][1]["wall_seconds"]:
        out["subset_speedup"] = out["subset"][0]["wall_seconds"] / out["subset"][1]["wall_seconds"]
    if full:
        out["full"] = [campaign(work, j) for j in full_jobs]
    return out


# -- 6. recorder ---------------------------------------------------------------------------------

def _cpu_seconds(pid) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def record_once(work: Path, rate: float, seconds: float, domain: int) -> dict:
    from rosbags.rosbag2 import Reader

    env = ros_env(domain)
    bag = work / f"bag_{int(rate)}"
    if bag.exists():
        shutil.rmtree(bag)
    topics = ["/joint_states", "/ft_sensor/wrench", "/contact/wrench", "/tip_pose"]
    recorder = start([tool("puma_ros"), "bag", "record", "-o", str(bag), *topics], env,
                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    publisher = None
    try:
        recorder_lines = []
        threading.Thread(target=lambda: recorder_lines.extend(recorder.stdout), daemon=True).start()
        publisher = start([sys.executable, str(HERE / "recorder_load.py"), "--rate", str(rate),
                           "--duration", str(seconds)], env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True)
        published = acked = None
        cpu0 = cpu1 = t0 = t1 = None
        for line in publisher.stdout:
            if line.startswith("PUBLISHING"):
                cpu0, t0 = _cpu_seconds(recorder.pid), time.perf_counter()
            elif line.startswith("PUBLISHED "):
                cpu1, t1 = _cpu_seconds(recorder.pid), time.perf_counter()
                published = json.loads(line[len("PUBLISHED "):])
            elif line.startswith("ACKED "):
                acked = json.loads(line[len("ACKED "):])["acked"]
        publisher.wait(30)
        if published is None:
            raise RuntimeError(f"recorder load at {rate} Hz did not publish")
        time.sleep(0.3)
        os.killpg(recorder.pid, signal.SIGINT)
        recorder.wait(60)
    finally:
        if publisher is not None:
            stop(publisher)
        stop(recorder)
    recorded = Counter()
    with Reader(bag) as reader:
        for connection, _, _ in reader.messages():
            recorded[connection.topic] += 1
    sent = published["counts"]
    lost = {t: sent[t] - recorded.get(t, 0) for t in sent}
    total_sent = sum(sent.values())
    window = t1 - t0
    return {"rate_per_topic": rate, "topics": len(sent), "offered_msgs_per_s": rate * len(sent),
            "achieved_msgs_per_s": total_sent / published["seconds"],
            "published": total_sent, "recorded": sum(recorded.values()), "lost": lost,
            "zero_loss": all(v == 0 for v in lost.values()), "acked": acked,
            "recorder_cpu_share": (cpu1 - cpu0) / window if window > 0 else None,
            "recorder_cpu_us_per_msg": (cpu1 - cpu0) / total_sent * 1e6,
            "window_s": window, "load": load()}


def bench_recorder(work: Path, rates, seconds: float) -> dict:
    runs = []
    for i, rate in enumerate(rates):
        run = record_once(work, rate, seconds, DOMAINS["recorder"] + i)
        runs.append(run)
        print(f"  recorder {int(rate)} Hz x 4 topics: achieved {run['achieved_msgs_per_s']:.0f} "
              f"msg/s, recorded {run['recorded']}/{run['published']}, cpu "
              f"{100 * run['recorder_cpu_share']:.0f} %, load {load()[0]}", flush=True)
    ok = [r for r in runs if r["zero_loss"]]
    best = max(ok, key=lambda r: r["achieved_msgs_per_s"]) if ok else None
    return {"runs": runs, "best_zero_loss": best, "load": load()}


# -- profile -------------------------------------------------------------------------------------

def summarise_collapsed(path: Path, top=15) -> dict:
    """Self and inclusive shares of a py-spy raw (collapsed) profile, per function."""
    self_count, inclusive, threads = Counter(), Counter(), Counter()
    total = 0
    for line in path.read_text().splitlines():
        stack, _, n = line.rpartition(" ")
        if not stack:
            continue
        n = int(n)
        frames = [re.sub(r":\d+\)$", ")", f) for f in stack.split(";")]
        total += n
        threads[frames[0]] += n
        self_count[frames[-1]] += n
        for f in set(frames):
            inclusive[f] += n
    share = lambda c: [(f, round(100.0 * n / total, 1)) for f, n in c.most_common(top)]  # noqa
    return {"samples": total, "self": share(self_count), "inclusive": share(inclusive),
            "threads": share(threads), "inclusive_counts": dict(inclusive)}


# what a lockstep step is made of, per node: {label: the function whose inclusive samples it is}
# (shares overlap where one nests in another: the diagnostics' publish is a publish too)
STEP_PARTS = {
    "puma_sim": {"physics (SimWorld.step_control)": "SimWorld.step_control",
                 "publishing the state": "SimNode._publish",
                 "waiting for and taking the command": "SimNode._wait_for_answer",
                 "statistics": "SimNode._maybe_publish_statistics"},
    "force_controller": {"the law's cycle (ControlCycle.step)": "ControlCycle.step",
                         "every publish": "Publisher.publish",
                         "waiting for inputs (wait set)": "SubscriptionPoller.wait",
                         "taking them": "SubscriptionPoller.take",
                         "diagnostics": "ForceController._publish_diagnostics"},
}


def step_breakdown(summary: dict, name: str, rate: float, steps: float) -> dict:
    """{part: CPU us per lockstep step} of one node's profile: the part's inclusive samples over
    the sampling rate, divided by the steps made while it was sampled."""
    if not steps:
        return {}
    counts = summary.get("inclusive_counts", {})
    out = {}
    for label, function in STEP_PARTS.get(name, {}).items():
        n = sum(c for f, c in counts.items() if f.startswith(function + " ("))
        out[label] = round(n / rate / steps * 1e6, 1)
    out["busy in all"] = round(summary["samples"] / rate / steps * 1e6, 1)
    return out


def bench_profile(out_dir: Path, rate=250, seconds=8) -> dict:
    """A lockstep run with py-spy attached to the sim, the controller and the trajectory node."""
    out_dir.mkdir(parents=True, exist_ok=True)
    env = ros_env(DOMAINS["profile"])
    launcher = start([tool("puma_launch"), str(inprocess.config_file(SCENARIO)), "--domain-id",
                      str(DOMAINS["profile"]), "--timeout", "300"], env,
                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    pids, lines, spies = {}, [], []
    try:
        for line in launcher.stdout:
            lines.append(line)
            m = re.search(r"started (\S+) \(pid (\d+)\)", line)
            if m:
                pids[m.group(1)] = int(m.group(2))
                if len(pids) == 3:
                    break
        # keep draining the launcher's output, or the nodes block on their pipes
        pump = threading.Thread(target=lambda: lines.extend(launcher.stdout), daemon=True)
        pump.start()
        # past the imports and the discovery: from the sim's first step on (its start line, and
        # the last of the nodes it waits for ready), so the samples are the loop's
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not (
                any("lockstep at" in line for line in lines)
                and any("[force_controller]" in line and " ready" in line for line in lines)):
            time.sleep(0.1)
        time.sleep(1.0)
        for name, pid in pids.items():
            with open(out_dir / f"{name}.py-spy.log", "w") as log:
                spies.append((name, start(
                    [tool("py-spy"), "record", "--pid", str(pid), "--function", "--nonblocking",
                     "-r", str(rate), "-d", str(int(seconds)), "-f", "raw",
                     "-o", str(out_dir / f"{name}.txt")],
                    os.environ, stdout=log, stderr=subprocess.STDOUT)))
        for _, spy in spies:
            spy.wait(seconds + 60)
        launcher.wait(120)
        pump.join(5.0)
    finally:
        for _, spy in spies:
            stop(spy)
        stop(launcher)
    text = "".join(lines)
    (out_dir / "launch.log").write_text(text)
    result = {"rate_hz": rate, "seconds": seconds, "load": load()}
    try:
        result["statistics"] = parse_statistics(text)
    except RuntimeError:
        pass
    # the steps made while sampling, from the run's real-time factor (the whole run's: the
    # sampled window is most of it)
    rtf = float(result.get("statistics", {}).get("real_time_factor", 0.0) or 0.0)
    steps = rtf * seconds * RATE_HZ
    for name, _ in spies:
        path = out_dir / f"{name}.txt"
        if path.exists():
            summary = summarise_collapsed(path)
            summary["busy_share"] = summary["samples"] / (rate * seconds)
            summary["per_step_us"] = step_breakdown(summary, name, rate, steps)
            del summary["inclusive_counts"]   # the JSON keeps the top shares only
            result[name] = summary
    return result


# -- 7. engines ----------------------------------------------------------------------------------

def _engine_specs(work: Path, name: str, n: int):
    """n distinct full runs of the line with admittance (desired force 10, 11, ... N)."""
    from puma_force_control.tools.experiment import _slug, load_scenario, sweep_runs
    specs = sweep_runs(name, load_scenario("scenarios/line.yaml", "admittance"), "trajectory",
                       "desired_force", [10.0 + k for k in range(n)])
    for spec in specs:
        spec.directory = work / "engines" / name / _slug(spec.label)
    return specs


def engine_run(work: Path, kind: str, backend: str, n: int, jobs: int) -> dict:
    from puma_force_control.tools.engine import Engine, run_specs
    name = f"{kind}_{backend}"
    before = load()
    started = time.perf_counter()
    results, _ = run_specs(_engine_specs(work, name, n), work / "engines" / name,
                           Engine(kind, jobs, DOMAINS["engines"]), backend)
    wall = time.perf_counter() - started
    print(f"  {kind} {backend}: {n} runs in {wall:.1f} s, load {load()[0]}", flush=True)
    return {"engine": kind, "backend": backend, "runs": n, "jobs": jobs, "wall_seconds": wall,
            "failed": sum(1 for r in results if r.error),
            "mean_run_seconds": float(np.mean([r.wall_time for r in results])),
            "runs_per_hour_per_core": n / wall * 3600.0 / jobs,
            "metrics": [r.metrics.as_dict() if r.metrics else None for r in results],
            "load_before": before, "load": load()}


def bench_engines(work: Path, quick: bool, jobs=2, rounds=None) -> dict:
    """The same runs on the process pool, then on a local Ray started for them (after the
    pool's runs: no fork of a process that runs Ray), ``rounds`` times in turn (the machine is
    shared: each figure is the best round, every round is kept)."""
    import ray

    from puma_force_control.tools.engine import RAY_OBJECT_STORE_BYTES
    os.environ.setdefault(RAY_WORKER_NICENESS, "0")   # as tools.engine.init_local_ray does
    n_inprocess, n_nodes = (4, 2) if quick else (8, 4)
    rounds = rounds or (1 if quick else 2)
    out = {"rounds": [], "ray_start_seconds": []}
    for k in range(rounds):
        done = {f"pool_{b}": engine_run(work / f"round{k}", "local", b, n, jobs)
                for b, n in (("inprocess", n_inprocess), ("nodes", n_nodes))}
        started = time.perf_counter()
        ray.init(num_cpus=jobs, include_dashboard=False, log_to_driver=False,
                 object_store_memory=RAY_OBJECT_STORE_BYTES)
        out["ray_start_seconds"].append(time.perf_counter() - started)
        try:
            done.update({f"ray_{b}": engine_run(work / f"round{k}", "ray", b, n, jobs)
                         for b, n in (("inprocess", n_inprocess), ("nodes", n_nodes))})
        finally:
            ray.shutdown()
        out["rounds"].append(done)
    for name in out["rounds"][0]:
        out[name] = min((r[name] for r in out["rounds"]), key=lambda x: x["wall_seconds"])
    # node runs: the metrics but path_rmse, whose reference comes from the recorded horizons
    # and varies with when the recorder joined /reference/trajectory
    for backend, skip in (("inprocess", ()), ("nodes", ("path_rmse",))):
        out[f"identical_{backend}"] = len({json.dumps([{k: v for k, v in (m or {}).items()
                                                         if k not in skip} for m in r[name]["metrics"]])
                                           for r in out["rounds"] for name in
                                           (f"pool_{backend}", f"ray_{backend}")}) == 1
    return out


def _free_port() -> int:
    import socket
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def ray_cli(args, env, timeout=300.0):
    """`ray ARGS` (the venv's): (exit code, output)."""
    proc = subprocess.run([tool("ray"), *args], env=env, capture_output=True, text=True,
                          timeout=timeout)
    return proc.returncode, proc.stdout + proc.stderr


def _results_by_label(out: Path) -> dict:
    """The finished runs of OUT/results.jsonl (tools.results_log), by label."""
    from puma_force_control.tools.results_log import ResultsLog
    return {r["label"]: r for r in ResultsLog(out).load().values()}


def bench_ray_cluster(work: Path, n_inprocess=6, n_nodes=2) -> dict:
    """The cluster path of `--address`, for real on one host: a head (`ray start --head
    --num-cpus 1`) and a second node joined to it (`ray start --address`, one CPU), a sweep
    through `puma_experiment --engine ray --address` on that cluster (in-process runs, then node
    runs), the same sweep on the local engine, the metrics compared run by run and the runs per
    node counted (the driver prints them); then `ray stop` (which stops every Ray process of
    this host: do not run it beside another Ray)."""
    port = _free_port()
    address = f"127.0.0.1:{port}"
    # the workers at the user's priority, as README's cluster steps say (Ray's default is 15)
    env = {**ros_env(DOMAINS["engines"]), "RAY_USAGE_STATS_ENABLED": "0",
           RAY_WORKER_NICENESS: "0"}
    out = {"address": address, "nodes_started": []}
    started = time.perf_counter()
    code, text = ray_cli(["start", "--head", "--node-ip-address", "127.0.0.1", "--port",
                          str(port), "--num-cpus", "1", "--include-dashboard", "false",
                          "--disable-usage-stats"], env)
    out["nodes_started"].append({"role": "head", "exit_code": code, "output": text[-600:]})
    try:
        if code != 0:
            raise RuntimeError(f"ray start --head failed: {text[-400:]}")
        code, text = ray_cli(["start", "--address", address, "--node-ip-address", "127.0.0.1",
                              "--num-cpus", "1"], env)
        out["nodes_started"].append({"role": "worker", "exit_code": code, "output": text[-600:]})
        if code != 0:
            raise RuntimeError(f"ray start --address failed: {text[-400:]}")
        out["start_seconds"] = time.perf_counter() - started
        for backend, n in (("inprocess", n_inprocess), ("nodes", n_nodes)):
            forces = ",".join(str(10.0 + k) for k in range(n))
            argv = ["scenarios/line.yaml", "--algorithm", "admittance", "--sweep",
                    f"trajectory:desired_force={forces}", "--backend", backend,
                    "--domain-base", str(DOMAINS["engines"])]
            figures = {}
            for engine in ("ray", "local"):
                name = f"ray_cluster_{backend}_{engine}"
                extra = (["--engine", "ray", "--address", address] if engine == "ray"
                         else ["--engine", "local", "--jobs", "2"])
                code, wall, text, log = run_experiment(
                    work, name, [*argv, *extra, "-o", str(work / name)], DOMAINS["engines"],
                    1800.0)
                per_node = re.search(r"^runs per Ray node: (.*)$", text, re.M)
                figures[engine] = {"exit_code": code, "wall_seconds": wall, "log": str(log),
                                   "per_node": per_node.group(1) if per_node else "",
                                   "results": _results_by_label(work / name)}
                print(f"  ray cluster, {backend}, engine {engine}: {wall:.1f} s, exit {code}"
                      + (f", {per_node.group(1)}" if per_node else ""), flush=True)
            # node runs: the metrics but path_rmse (as bench_engines: the reference comes from the
            # recorded horizons, which depend on when the recorder joined)
            skip = ("path_rmse",) if backend == "nodes" else ()
            ray_runs, local_runs = figures["ray"]["results"], figures["local"]["results"]

            def metrics(record, skip=skip):   # as JSON text: a NaN metric equals itself
                return json.dumps({k: v for k, v in ((record or {}).get("metrics") or {}).items()
                                   if k not in skip}, sort_keys=True)
            differ = [label for label in local_runs
                      if metrics(local_runs[label]) != metrics(ray_runs.get(label))]
            nodes_used = {r.get("details", {}).get("ray_node") for r in ray_runs.values()} - {None}
            out[backend] = {"runs": n, "ray": {k: v for k, v in figures["ray"].items()
                                               if k != "results"},
                            "local": {k: v for k, v in figures["local"].items() if k != "results"},
                            "identical": not differ and len(ray_runs) == len(local_runs) == n,
                            "differ": differ, "ray_nodes_used": len(nodes_used)}
    finally:
        code, text = ray_cli(["stop"], env)
        out["stopped"] = {"exit_code": code, "output": text[-300:]}
    return out


# -- 8. stability maps ---------------------------------------------------------------------------

def map_run(work: Path, n: int, jobs=2, timeout=3600.0) -> dict:
    """`puma_experiment map line_stiffness K_F x k_E` with n x n cells."""
    out = work / f"map_{n}x{n}"
    argv = ["map", *MAP_SCENARIO, "--grid", MAP_GRID[0].format(n=n), "--grid",
            MAP_GRID[1].format(n=n), "--jobs", str(jobs), "-o", str(out)]
    before = load()
    code, wall, text, log = run_experiment(work, out.name, argv, DOMAINS["engines"], timeout)
    cells = [float(x) for x in re.findall(r"^\[\s*\d+/\d+\] map / .*?: ([\d.]+) s, ", text, re.M)]
    counts = re.search(r"map: \S+\s+\((.*?);", text)
    print(f"  map {n}x{n}: {wall:.1f} s, exit {code}, load {load()[0]}", flush=True)
    return {"command": "puma_experiment " + " ".join(argv), "cells": n * n, "jobs": jobs,
            "exit_code": code, "wall_seconds": wall,
            "mean_cell_seconds": float(np.mean(cells)) if cells else None,
            "classes": counts.group(1) if counts else "", "log": str(log),
            "load_before": before, "load": load()}


def bench_map(work: Path, quick: bool) -> dict:
    small = map_run(work, 8)
    out = {"small": small, "extrapolated_32_seconds": small["wall_seconds"] / 64 * 1024}
    if not quick:
        out["full"] = map_run(work, 32)
    return out


# -- report --------------------------------------------------------------------------------------

def rows(results: dict) -> list:
    """(figure, measured, limit/target, ratio, met, load) for the table."""
    out = []

    def row(figure, measured, limit, ratio, met, load_):
        if isinstance(load_, dict):   # a figure's results: 1-min load before -> after it
            before, after = load_.get("load_before"), load_.get("load")
            text = (f"{before[0]:.2f} -> {after[0]:.2f}" if before and after else
                    f"{(after or before)[0]:.2f}" if (after or before) else "-")
        else:
            text = "-" if load_ is None else f"{load_[0]:.2f}"
        out.append((figure, measured, limit, "-" if ratio is None else f"{ratio:.3g}",
                    "-" if met is None else ("yes" if met else "NO"), text))

    ls = results.get("lockstep")
    lim = results.get("limits", {})
    rtf = ls["real_time_factor_median"] if ls else None
    if ls:
        row("1 lockstep RTF (median of %d)" % len(ls["runs"]), f"{rtf:.3f}x",
            f">= {TARGETS['lockstep_rtf']}x target", rtf / TARGETS["lockstep_rtf"],
            rtf >= TARGETS["lockstep_rtf"], ls)
    shown = f"{rtf:.3f}x" if rtf else "-"
    if ls and ls["runs"][0].get("cpu_us_per_step"):
        run = ls["runs"][len(ls["runs"]) // 2]
        cpu = run["cpu_us_per_step"]
        row("1  CPU/step (steady): " + " / ".join(cpu),
            " / ".join(f"{v:.0f}" for v in cpu.values())
            + f" us (sum {sum(cpu.values()):.0f})", f"wall {run['wall_us_per_step']:.0f} us/step "
            "x 2 cores", sum(cpu.values()) / (2 * run["wall_us_per_step"]), None, ls)

    def vs(limit):
        return rtf / limit if rtf else None
    if pb := lim.get("pybullet"):
        row(f"1  limit: raw stepSimulation x {pb.get('physics_substeps', 1)} substeps", shown,
            f"{pb['stepSimulation_max_rtf']:.1f}x", vs(pb["stepSimulation_max_rtf"]), None, pb)
        if "substep_us" in pb:
            parts = pb["substep_parts_us"]
            row("1  SimWorld substep: " + " + ".join(["stepSimulation", *parts]),
                f"{pb['substep_us']:.1f} us", f"stepSimulation {pb['stepSimulation_us']:.1f} + "
                + " + ".join(f"{v:.1f}" for v in parts.values()) + " us", None, None, pb)
            row("1  SimWorld snapshot (state, sensor) per step", f"{pb['snapshot_us']:.1f} us",
                "-", None, None, pb)
        row("1  limit: SimWorld.step", shown, f"{pb['simworld_max_rtf']:.1f}x",
            vs(pb["simworld_max_rtf"]), None, pb)
    if pp := lim.get("ping_pong"):
        row("1  limit: rclpy ping-pong, 1 round trip/step", shown, f"{pp['max_rtf']:.2f}x",
            vs(pp["max_rtf"]), None, pp)
    if pw := lim.get("ping_pong_waitset"):
        row("1  limit: ping-pong without executor (wait sets)", shown, f"{pw['max_rtf']:.2f}x",
            vs(pw["max_rtf"]), None, pw)
    if pc := lim.get("publish"):
        row("1  rclpy publish CPU p50: 0 / 1 subscriber; fill JointState",
            f"{pc['joint_state_no_subscriber']['p50_us']:.0f} / "
            f"{pc['joint_state_one_subscriber']['p50_us']:.0f} us; "
            f"{pc['fill_joint_state_3_fields']['p50_us']:.0f} us",
            "sim: 5 publishes/step", None, None, pc)
    if serial := lim.get("serial"):
        row("1  limit: round trip + SimWorld.step + node cycle", shown,
            f"{serial['max_rtf']:.2f}x", vs(serial["max_rtf"]), None, None)
    if lc := results.get("lockstep_composed"):
        value = lc["real_time_factor_median"]
        serial = lim.get("serial", {}).get("max_rtf")
        row(f"1c lockstep composed RTF (median of {len(lc['runs'])})", f"{value:.3f}x",
            f">= {TARGETS['lockstep_rtf']}x target" + (
                f"; {value / serial:.2f} of the separate-process serial limit {serial:.2f}x"
                if serial else ""),
            value / TARGETS["lockstep_rtf"], value >= TARGETS["lockstep_rtf"], lc)
    for key, label in (("realtime", "2"), ("realtime_composed", "2c")):
        rt = results.get(key)
        if not rt:
            continue
        st, sd = rt["statistics"], rt["steady"]
        share = sd.get("fresh_share", float("nan"))
        composed = " composed" if label == "2c" else ""
        row(f"{label} realtime{composed} fresh-command share (steady, "
            f"{sd.get('sim_seconds', 0):.0f} s)",
            f"{100 * share:.3f} %", ">= 99.9 % target", share / TARGETS["fresh_share"],
            share >= TARGETS["fresh_share"], rt)
        whole = rt["fresh_share_whole_run"]
        row(f"{label}  fresh-command share (whole {rt['seconds']:.0f} s, incl. start-up)",
            f"{100 * whole:.3f} %", ">= 99.9 % target", whole / TARGETS["fresh_share"],
            whole >= TARGETS["fresh_share"], rt)
        row(f"{label}  state->command latency p50",
            f"{st.get('latency_p50_us', float('nan')):.0f} us", "-", None, None, rt)
        p99 = st.get("latency_p99_us", float("nan"))
        row(f"{label}  state->command latency p99", f"{p99:.0f} us", "< 1000 us target",
            p99 / TARGETS["latency_p99_us"], p99 < TARGETS["latency_p99_us"], rt)
        row(f"{label}  state->command latency max",
            f"{st.get('latency_max_us', float('nan')):.0f} us", "-", None, None, rt)
        row(f"{label}  missed cycles (steady / whole run)",
            f"{sd.get('missed_deadlines', float('nan')):.0f} / {st['missed_deadlines']:.0f}",
            f"of {sd.get('steps', 0):.0f} / {st['steps']:.0f}", None,
            sd.get("missed_deadlines", 1) == 0, rt)
    cp = results.get("compute")
    if cp:
        for name, law in cp["laws"].items():
            cpu = law["cpu"]
            row(f"3 {name} law.step p50 / p99 (wall p99)",
                f"{cpu['p50_us']:.0f} / {cpu['p99_us']:.0f} us ({law['p99_us']:.0f})",
                f"<= 100 us p99; model calls {law['model_floor_p50_us']:.0f} us",
                cpu["p99_us"] / TARGETS["compute_p99_us"],
                cpu["p99_us"] <= TARGETS["compute_p99_us"], cp)
        mc = cp["model_calls"]
        row("3  model calls p50: M diag / N / IK / FK / J",
            " / ".join(f"{mc[k]['cpu']['p50_us']:.0f}" for k in
                       ("mass_matrix_diagonal", "nonlinear_torque", "ik", "fk", "jacobian"))
            + " us", "-", None, None, cp)
        row("3  node side: ToolCompensation / ReferenceBuffer.sample p50",
            f"{cp['tool_compensation']['cpu']['p50_us']:.0f} / "
            f"{cp['reference_buffer_sample']['p50_us']:.0f} us", "-", None, None, cp)
        nc = cp["node_core_cycle_admittance"]["cpu"]
        row("3  node core cycle, admittance, p50 / p99",
            f"{nc['p50_us']:.0f} / {nc['p99_us']:.0f} us", "-", None, None, cp)
    ip = results.get("inprocess")
    if ip:
        rtf = ip["real_time_factor_median"]
        row("4 in-process RTF (median)", f"{rtf:.2f}x", f">= {TARGETS['inprocess_rtf']}x target",
            rtf / TARGETS["inprocess_rtf"], rtf >= TARGETS["inprocess_rtf"], ip)
        if pb := lim.get("pybullet"):
            row("4  limit: SimWorld.step", f"{rtf:.2f}x", f"{pb['simworld_max_rtf']:.1f}x limit",
                rtf / pb["simworld_max_rtf"], None, pb)
        sf = ip["steady_force"]
        row("4  steady F_x on the path (working loop?)",
            f"{sf['mean_N']:.2f} +- {sf['std_N']:.2f} N", "15 N desired", sf["mean_N"] / 15.0,
            abs(sf["mean_N"] - 15.0) < 1.0, ip)
    def campaign_row(label, run, target_s):
        ok = run["exit_code"] == 0
        row(f"{label} --jobs {run['jobs']} ({run['runs']} runs"
            f"{'' if ok else ', FAILED ' + str(run['failed_runs'])})",
            f"{run['wall_seconds']:.0f} s", f"<= {target_s:.0f} s target",
            run["wall_seconds"] / target_s, ok and run["wall_seconds"] <= target_s, run)

    cm = results.get("campaign")
    if cm:
        for run in cm.get("full", []):
            campaign_row("5 reproduce campaign", run, TARGETS["campaign_s"])
        for run in cm.get("subset", []):
            row(f"5  line_all --jobs {run['jobs']} ({run['runs']} runs)",
                f"{run['wall_seconds']:.0f} s", "-", None, run["exit_code"] == 0, run)
        if "subset_speedup" in cm:
            row("5  speed-up --jobs 2 vs 1 (line_all)", f"{cm['subset_speedup']:.2f}x",
                "2 cores: <= 2x", cm["subset_speedup"] / 2.0, None, None)
    if run := results.get("campaign_inprocess"):
        campaign_row("5b reproduce campaign in-process", run, TARGETS["inprocess_campaign_s"])
    rc = results.get("recorder")
    if rc:
        for run in rc["runs"]:
            row(f"6 recorder {int(run['rate_per_topic'])} Hz x {run['topics']} topics",
                f"{run['recorded']}/{run['published']} msgs, cpu "
                f"{100 * run['recorder_cpu_share']:.0f} %",
                f"published {run['achieved_msgs_per_s']:.0f} msg/s",
                run["recorded"] / run["published"], run["zero_loss"], run)
        best = rc["best_zero_loss"]
        row("6  highest rate with zero loss",
            f"{best['achieved_msgs_per_s']:.0f} msg/s" if best else "none",
            f"offered up to {max(r['achieved_msgs_per_s'] for r in rc['runs']):.0f} msg/s",
            (best["achieved_msgs_per_s"] / max(r["achieved_msgs_per_s"] for r in rc["runs"]))
            if best else 0.0, None, rc)
    en = results.get("engines")
    if en:
        for backend in ("inprocess", "nodes"):
            pool, ray_ = en[f"pool_{backend}"], en[f"ray_{backend}"]
            row(f"7 process pool, {backend} ({pool['runs']} runs, {pool['jobs']} jobs, best of "
                f"{len(en['rounds'])})",
                f"{pool['wall_seconds']:.1f} s, {pool['runs_per_hour_per_core']:.0f} runs/h/core",
                f"mean run {pool['mean_run_seconds']:.1f} s", None, pool["failed"] == 0, pool)
            row(f"7  Ray local, {backend} (same runs)",
                f"{ray_['wall_seconds']:.1f} s, {ray_['runs_per_hour_per_core']:.0f} runs/h/core",
                f"pool {pool['wall_seconds']:.1f} s", ray_["wall_seconds"] / pool["wall_seconds"],
                ray_["failed"] == 0 and en[f"identical_{backend}"], ray_)
        row("7  Ray local start-up (ray.init)",
            " / ".join(f"{v:.1f}" for v in en["ray_start_seconds"]) + " s", "-", None, None, None)
    rcl = results.get("ray_cluster")
    if rcl:
        for backend in ("inprocess", "nodes"):
            if backend not in rcl:
                continue
            fig = rcl[backend]
            row(f"7c Ray cluster, 2 nodes of 1 CPU on this host, --address, {backend} "
                f"({fig['runs']} runs; {fig['ray']['per_node'] or 'no per-node count'})",
                f"{fig['ray']['wall_seconds']:.1f} s, metrics "
                f"{'equal' if fig['identical'] else 'DIFFER: ' + ', '.join(fig['differ'])}",
                f"local engine, 2 jobs {fig['local']['wall_seconds']:.1f} s",
                fig["ray"]["wall_seconds"] / fig["local"]["wall_seconds"],
                fig["identical"] and fig["ray_nodes_used"] == 2
                and fig["ray"]["exit_code"] == 0, fig["ray"])
    mp = results.get("map")
    if mp:
        small = mp["small"]
        row(f"8 map 8 x 8 in-process ({small['classes']})",
            f"{small['wall_seconds']:.0f} s, cell {small['mean_cell_seconds'] or 0:.2f} s",
            "-", None, small["exit_code"] == 0, small)
        row("8  map 32 x 32 extrapolated from 8 x 8", f"{mp['extrapolated_32_seconds']:.0f} s",
            "<= 600 s target", mp["extrapolated_32_seconds"] / TARGETS["map_32_s"],
            mp["extrapolated_32_seconds"] <= TARGETS["map_32_s"], None)
        if full := mp.get("full"):
            row(f"8  map 32 x 32 measured ({full['classes']})", f"{full['wall_seconds']:.0f} s",
                "<= 600 s target", full["wall_seconds"] / TARGETS["map_32_s"],
                full["exit_code"] == 0 and full["wall_seconds"] <= TARGETS["map_32_s"], full)
    vw = results.get("view")
    if vw:
        share = [c for c in vw["view_cpu_share"] if c is not None]
        row(f"9 lockstep RTF with puma_view / without (medians of {len(vw['rtf_with'])})",
            f"{vw['rtf_with_median']:.3f}x / {vw['rtf_without_median']:.3f}x"
            + (f", view cpu {100 * np.median(share):.0f} %" if share else ""),
            ">= 0.95 target", vw["ratio"] / TARGETS["view_rtf_ratio"],
            vw["ratio"] >= TARGETS["view_rtf_ratio"], vw)
    return out


def print_table(table):
    header = ("figure", "measured", "limit / target", "ratio", "met?", "load before -> after")
    widths = [max(len(str(r[i])) for r in [header, *table]) for i in range(len(header))]
    fmt = " | ".join(f"{{:<{w}}}" for w in widths)
    print(fmt.format(*header))
    print("-+-".join("-" * w for w in widths))
    for r in table:
        print(fmt.format(*r))


def markdown_table(table) -> str:
    lines = ["| figure | measured | limit / target | ratio | met? | 1-min load before -> after |",
             "|---|---|---|---|---|---|"]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in table]
    return "\n".join(lines)


def print_profile(prof: dict, top=12):
    print(f"\nprofile (py-spy, {prof['rate_hz']} Hz for {prof['seconds']} s, load "
          f"{prof['load'][0]}; lockstep RTF during it "
          f"{prof.get('statistics', {}).get('real_time_factor', '?')})")
    for name in ("puma_sim", "force_controller", "trajectory"):
        if name not in prof:
            continue
        p = prof[name]
        print(f"  {name}: {p['samples']} samples, busy {100 * p['busy_share']:.0f} % of one core")
        if p.get("per_step_us"):
            print("    CPU per lockstep step: " + "; ".join(
                f"{label} {us:g} us" for label, us in p["per_step_us"].items()))
        for label in ("self", "inclusive"):
            print(f"    {label}: " + "; ".join(f"{f} {s} %" for f, s in p[label][:top]))


def git_commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, timeout=10).stdout.strip()
    except OSError:
        return ""


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="shorter runs: realtime 5 s, one lockstep run, fewer samples")
    parser.add_argument("--skip-campaign", action="store_true", help="skip figure 5")
    parser.add_argument("--full-campaign-jobs", type=int, nargs="*", default=[1, 2],
                        help="job counts of the full reproduce campaign (default 1 2, 2 being "
                             "puma_experiment's default on 2 cores; none: only the line_all "
                             "subset)")
    parser.add_argument("--only", nargs="+", metavar="FIGURE",
                        choices=["lockstep", "lockstep_composed", "limits", "realtime", "realtime_composed",
                                 "compute", "inprocess", "campaign", "campaign_inprocess",
                                 "recorder", "engines", "ray_cluster", "map", "view",
                                 "profile"],
                        help="run only these figures (profile: only the py-spy profile)")
    parser.add_argument("--profile", metavar="DIR",
                        help="also profile a lockstep run with py-spy (pip install py-spy): "
                             "raw stacks per node into DIR, a summary into the JSON")
    parser.add_argument("--json", default=str(HERE / "results.json"), help="output JSON")
    parser.add_argument("--markdown", help="also write the table as Markdown here")
    parser.add_argument("--work", help="keep logs, params and bags here (default: a temp dir)")
    args = parser.parse_args(argv)
    quick = args.quick
    wanted = set(args.only or ["lockstep", "lockstep_composed", "limits", "realtime", "realtime_composed",
                               "compute", "inprocess", "campaign", "campaign_inprocess",
                               "recorder", "engines", "ray_cluster", "map",
                               "view"])
    if args.skip_campaign:
        wanted.discard("campaign")
    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="puma_bench_"))
    work.mkdir(parents=True, exist_ok=True)
    results = {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "command": " ".join([Path(sys.argv[0]).name if argv is None else "run_benchmarks.py",
                             *(sys.argv[1:] if argv is None else argv)]),
        "git_commit": git_commit(), "load_start": load(), "cpus": os.cpu_count(),
        "python": platform.python_version(), "machine": platform.machine(),
        "rmw": os.environ.get("RMW_IMPLEMENTATION", "default (rmw_fastrtps_cpp)"),
        "quick": quick, "work_dir": str(work)}
    steps = {
        "limits": lambda: {"pybullet": bench_pybullet(3000 if quick else 10000),
                           "ping_pong": bench_ping_pong(2000 if quick else 5000),
                           "ping_pong_waitset": bench_ping_pong(2000 if quick else 5000,
                                                                ["--waitset"]),
                           "publish": bench_publish(2000 if quick else 5000)},
        "compute": lambda: bench_compute(2000 if quick else 4000),
        "inprocess": lambda: bench_inprocess(1 if quick else 3),
        "lockstep": lambda: bench_lockstep(work, 1 if quick else 3),
        "lockstep_composed": lambda: bench_lockstep(work, 1 if quick else 3, compose=True),
        "realtime": lambda: bench_realtime(work, 5.0 if quick else 30.0),
        "realtime_composed": lambda: bench_realtime(work, 5.0 if quick else 30.0, compose=True),
        "recorder": lambda: bench_recorder(work, [1000.0, 2000.0, 4000.0], 2.0 if quick else 5.0),
        "campaign": lambda: bench_campaign(work, not quick, args.full_campaign_jobs, [1, 2]),
        "campaign_inprocess": lambda: campaign(work, 2, backend="inprocess"),
        "engines": lambda: bench_engines(work, quick),
        "ray_cluster": lambda: bench_ray_cluster(work, 4 if quick else 6),
        "map": lambda: bench_map(work, quick),
        "view": lambda: bench_view(work, 2 if quick else 3),
    }
    started = time.perf_counter()
    try:
        for name in ("limits", "compute", "inprocess", "lockstep", "lockstep_composed",
                     "realtime", "realtime_composed", "recorder", "view", "campaign_inprocess",
                     "campaign", "engines", "ray_cluster", "map"):
            if name not in wanted:
                continue
            print(f"[{time.perf_counter() - started:6.0f} s] {name} (load {load()[0]})",
                  flush=True)
            t0 = time.perf_counter()
            before = load()
            try:
                results[name] = steps[name]()
                results[name]["load_before"] = before
            except Exception as exc:  # one broken figure must not hide the others
                results[name + "_error"] = f"{type(exc).__name__}: {exc}"
                print(f"  {name} failed: {exc}", flush=True)
            results.setdefault("seconds", {})[name] = round(time.perf_counter() - t0, 1)
        if args.profile or "profile" in wanted:
            print(f"[{time.perf_counter() - started:6.0f} s] profile (load {load()[0]})",
                  flush=True)
            try:
                results["profile"] = bench_profile(Path(args.profile or work / "profile"))
            except Exception as exc:
                results["profile_error"] = f"{type(exc).__name__}: {exc}"
    finally:
        stop_all_started()
    lim = results.get("limits")
    comp = results.get("compute")
    if lim and comp:
        # the serial floor of one lockstep step: a round trip, one physics step, one node cycle
        step_us = (1e6 / lim["ping_pong"]["round_trips_per_s"]
                   + lim["pybullet"]["simworld_step"]["mean_us"]
                   + comp["node_core_cycle_with_buffer_p50_us"])
        # (the node cycle's p50 is nearly load-free; the others are throughputs under this load)
        lim["serial"] = {"step_us": step_us, "max_rtf": 1e6 / step_us / RATE_HZ}
    results["load_end"] = load()
    results["total_seconds"] = round(time.perf_counter() - started, 1)
    table = rows(results)
    results["table"] = [dict(zip(("figure", "measured", "limit", "ratio", "met", "load"), r))
                        for r in table]
    print()
    print(f"{results['date']}  load {results['load_start']} -> {results['load_end']}  "
          f"({os.cpu_count()} cpus, {results['total_seconds']:.0f} s)")
    print_table(table)
    if prof := results.get("profile"):
        print_profile(prof)
    Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    print(f"\nJSON: {args.json}   logs: {work}")
    if args.markdown:
        Path(args.markdown).write_text(markdown_table(table) + "\n")
    errors = [k for k in results if k.endswith("_error")]
    for key in errors:
        print(f"error in {key[:-6]}: {results[key]}", file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
