"""puma_launch: run one scenario as plain processes (ROS launch is not available).

    puma_launch SCENARIO.yaml [--algorithm LAW] [--robot ROBOT] [--compose] [--domain-id N]
                              [--record DIR] [--view] [--view-port PORT] [--[no-]view-wait]
                              [--[no-]view-hold] [--timeout S] [--grace S]


SCENARIO is a standard ros2 params file (a path, or a name under config/ such as
``scenarios/circle.yaml``: the current directory's config/ first, then the installed share; the
launcher prints which file it uses) with one section per node: ``puma_sim``, ``force_controller``
and ``trajectory`` (optionally ``recorder``, ``puma_view``, and ``/**`` for every node); a name
``scenarios/<task>_<law>.yaml`` that is no file means ``scenarios/<task>.yaml --algorithm <law>``.
``--algorithm`` picks the law (default: the file's), ``--robot`` the robot (default: the file's,
else the thesis PUMA);
puma_force_control.scenario composes the run's params file from them: the law's
config/controller_<law>.yaml beneath the scenario, the robot in ``/**``, every parameter name
checked against the nodes' specs. Each node runs as ``<console script> --ros-args --params-file
RUN.yaml`` with that one file (with ``--record DIR`` kept as ``DIR.run.yaml`` beside the bag); with
``--compose`` the three run as nodes of one ``puma_container`` process instead (tools.container:
the same topics and parameters). With ``--record DIR`` the recorder ``puma_ros bag record -o DIR
--all --node-name recorder --ready-for NODE ...`` (the three nodes) runs as a fourth process with
the run's file (its ``robot`` for the bag's /robot_description and /tf), and a lockstep sim waits
until it records every topic of the three. With ``--view`` the 3D view in the browser, ``puma_view
--ros-args --params-file RUN.yaml -p port:=PORT`` (default 8080), runs beside them (it prints the
page's URL; the robot comes from ``/**``), and a lockstep sim also waits for it, so that the view
draws the run from t = 0. ``--view-wait`` (the default when stdin is a terminal) starts the
three nodes only once a browser has the page open (the view prints "a browser is watching"), so
that the run is watched from t = 0. After the task the view keeps serving the finished run (the
page with a timeline, as ``puma_view --bag``) until Ctrl-C, the other nodes stopped
(``--no-view-hold``: the launcher stops it with them). Every section is checked before anything
starts: a section that names no node of the scenario (a typo), or one that is not a mapping with
``ros__parameters``, is refused naming it. Console scripts are taken from the launcher's own
directory (bin/ of a pip install, lib/puma_force_control/ of colcon), then from the directory of
the running Python, then from PATH.

Every output line of a node is printed as ``[name] line``, interleaved as it arrives.

Stopping: the launcher listens to /trajectory/done (latched) with a small rclpy node of its own.
When the task is done, on Ctrl-C/SIGTERM, on ``--timeout`` (wall clock) or when any node exits
first, it stops every node: SIGINT, then SIGTERM after ``--grace`` seconds, then SIGKILL after
another grace period (the recorder gets RECORDER_GRACE, 30 s, each time: it writes what it holds
and closes the bag; a bag left unclosed is rebuilt from its chunks, as ``puma_ros bag reindex``
does, and the launcher says so). Each node runs in its own process group (its own session, so a
terminal's Ctrl-C reaches only the launcher, which then stops them all) and the signals go to the
whole group, so grandchildren stop too; only a process that starts a session of its own, or a
SIGKILL of the launcher itself, escapes this.

With ``--record``, a run whose task is done ends with one line of its result from the bag
(steady force, force RMSE, contact losses: analysis.compute_metrics over run_data.load_run), or
why it could not be computed; ``--no-result`` leaves it out.

Exit status: 0 when the task is done (also when a node exits 0 and done comes within DONE_GRACE
s), 1 when a node died ("node <name> died (exit code N)") or the scenario is invalid, 124 on
timeout, 128 + signal number when interrupted.
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import yaml
from std_msgs.msg import Bool

from puma_force_control.paths import locate_config
from puma_force_control.ros_common import LATCHED_QOS, BackgroundNode
from puma_force_control.scenario import (
    NODES,
    RECORDER,
    VIEW,
    check_sections,
    compose,
    task_and_law,
)

CONTAINER = "puma_container"   # the three nodes in one process (--compose)
DONE_TOPIC = "/trajectory/done"
DEFAULT_VIEW_PORT = 8080
VIEW_WATCHED = "puma_view: a browser is watching"   # nodes.view.FirstBrowser's line
DONE_GRACE = 2.0  # s: after a node exits 0, how long the done message may still take to come
LOG_PREFIX = "[puma_launch]"
EXIT_DIED, EXIT_TIMEOUT = 1, 124
POLL_PERIOD = 0.05  # s


# s between the signals to the recorder: on its stop it writes what it still holds and closes
# the bag, which on a loaded machine can take longer than a node's exit; a SIGKILL loses the
# bag's index (the launcher then rebuilds it: recorder.reindex)
RECORDER_GRACE = 30.0


@dataclass(frozen=True)
class NodeCommand:
    name: str
    argv: list
    grace: float = None   # s between its stop signals; None: the launcher's --grace
    wait_for: str = None  # start the later commands once this one printed a line with this
    hold: bool = False    # kept running after the task is done, until a signal


def find_executable(name: str) -> str:
    for directory in (Path(sys.argv[0]).resolve().parent, Path(sys.executable).parent):
        candidate = directory / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError(f"no executable {name!r} beside the launcher nor on PATH")
    return found


def compose_file(scenario: Path, directory: Path, algorithm=None, robot=None,
                 recorded=False, viewed=False) -> Path:
    """The run's params file (scenario.compose) written into ``directory``; ``recorded``
    (``viewed``): a lockstep sim also waits for the recorder (the view), so that the bag (the
    view) holds every step from t = 0."""
    with open(scenario, encoding="utf-8") as f:
        raw = yaml.safe_load(f) or {}
    composed = compose(raw, algorithm, robot, source=scenario)
    sim = composed["puma_sim"]["ros__parameters"]
    if sim.get("mode") == "lockstep":
        waits = list(sim.get("lockstep_wait_for") or [])
        for wanted, name in ((recorded, RECORDER), (viewed, VIEW)):
            if wanted and name not in waits:
                waits.append(name)
        sim["lockstep_wait_for"] = waits
    path = Path(directory) / f"{scenario.stem}.run.yaml"
    path.write_text(f"# composed by puma_launch from {scenario}\n"
                    + yaml.safe_dump(composed, sort_keys=False))
    return path


def scenario_commands(params_file: Path, record_dir=None, view_port=None, compose=False,
                      view_wait=False, view_hold=False) -> list:
    """The processes of a composed params file, recorder (and view) first so they see every topic
    appear; ``view_port``: with puma_view serving on that port (``view_wait``: the nodes start
    once a browser watches; ``view_hold``: it serves the finished run after the task);
    ``compose``: the three nodes as one puma_container process."""
    with open(params_file, encoding="utf-8") as f:
        check_sections(yaml.safe_load(f) or {}, params_file)
    commands = []
    if record_dir is not None:
        # ready once it records every topic of the three nodes from their first message
        recorder = [find_executable("puma_ros"), "bag", "record", "-o", str(record_dir), "--all",
                    "--node-name", RECORDER] + [a for n in NODES for a in ("--ready-for", n)]
        # the run's file: the recorder reads its own section and /** (the robot, for the bag's
        # /robot_description and /tf)
        commands.append(NodeCommand(RECORDER, recorder + _params_args([params_file]),
                                    grace=RECORDER_GRACE))
    if view_port is not None:
        commands.append(NodeCommand(
            VIEW, [find_executable(VIEW)] + _params_args([params_file])
            + ["-p", f"port:={int(view_port)}", "-p", f"hold:={str(bool(view_hold)).lower()}"],
            wait_for=VIEW_WATCHED if view_wait else None, hold=view_hold))
    if compose:
        return commands + [NodeCommand(CONTAINER, [find_executable(CONTAINER)]
                                       + _params_args([params_file]))]
    for name in NODES:
        commands.append(NodeCommand(name, [find_executable(name)] + _params_args([params_file])))
    return commands


def _params_args(files) -> list:
    args = ["--ros-args"]
    for path in files:
        args += ["--params-file", str(path)]
    return args


class Output:
    """Prefixes and interleaves the lines of every node (one lock: no line is cut by another)."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stdout
        self.lock = threading.Lock()

    def line(self, prefix: str, text: str):
        text = text.rstrip("\n")
        with self.lock:
            self.stream.write(f"{prefix} {text}\n")
            self.stream.flush()

    def info(self, text: str):
        self.line(LOG_PREFIX, text)


class Child:
    """One node process, leader of its own process group, its output pumped to Output."""

    def __init__(self, command: NodeCommand, env: dict, output: Output):
        self.name, self.grace = command.name, command.grace
        self.command = command
        self.killed = False
        self.waited_line = threading.Event()   # command.wait_for was printed
        self.proc = subprocess.Popen(
            command.argv, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, errors="replace", start_new_session=True)
        self.pgid = self.proc.pid   # a session leader's pid is its group id
        self._pump = threading.Thread(target=self._forward, args=(output,), daemon=True)
        self._pump.start()

    def _forward(self, output: Output):
        for text in self.proc.stdout:
            output.line(f"[{self.name}]", text)
            if self.command.wait_for and self.command.wait_for in text:
                self.waited_line.set()

    def exit_code(self):
        return self.proc.poll()

    def group_alive(self) -> bool:
        self.proc.poll()    # reap the leader, else its zombie keeps the group "alive"
        try:
            os.killpg(self.pgid, 0)
        except ProcessLookupError:
            return False
        return True

    def signal(self, sig):
        try:
            os.killpg(self.pgid, sig)
        except ProcessLookupError:
            pass

    def finish(self, timeout: float):
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:   # unkillable (e.g. stuck in the kernel): leave it
            pass
        self._pump.join(2.0)


class DoneListener(BackgroundNode):
    """Sets ``event`` when /trajectory/done says True (an rclpy node on its own context)."""

    def __init__(self, event: threading.Event, domain_id=None):
        super().__init__("puma_launch", domain_id)
        self.node.create_subscription(
            Bool, DONE_TOPIC, lambda msg: event.set() if msg.data else None, LATCHED_QOS)


def stop_all(children, grace: float, output: Output):
    """SIGINT every group, then SIGTERM, then SIGKILL, each after ``grace`` seconds (a child's
    own ``grace`` where it has one)."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        alive = [c for c in children if c.group_alive()]
        if not alive:
            break
        if sig != signal.SIGINT:
            output.info(f"{', '.join(c.name for c in alive)} still running: {sig.name}")
        now = time.monotonic()
        deadlines = [now + (grace if c.grace is None else c.grace) for c in alive]
        for child in alive:
            child.signal(sig)
            child.killed = sig == signal.SIGKILL
        while any(c.group_alive() and time.monotonic() < d for c, d in zip(alive, deadlines)):
            time.sleep(POLL_PERIOD)
    for child in children:
        child.finish(grace)


def run(commands, *, env=None, domain_id=None, timeout=None, grace=5.0, output=None,
        after_done=None) -> int:
    """Start ``commands``, wait for done, a death, a signal or the timeout; stop all; exit code.
    A command with ``hold`` outlives the done task: the others are stopped, ``after_done()`` is
    called, and it runs on until a signal (or its own exit)."""
    output = output or Output()
    env = dict(os.environ if env is None else env)
    env.setdefault("PYTHONUNBUFFERED", "1")   # node logs arrive line by line
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    done = threading.Event()
    received = []
    previous_handlers = {sig: signal.signal(sig, lambda signum, _: received.append(signum))
                         for sig in (signal.SIGINT, signal.SIGTERM)}
    listener = DoneListener(done, domain_id if domain_id is not None else _env_domain(env))
    children = []
    code, reason = EXIT_DIED, "launcher failed"
    try:
        code, reason = _start_and_wait(commands, env, output, children, done, received, timeout,
                                       grace)
        held = [c for c in children if c.command.hold and c.exit_code() is None]
        if code == 0 and held:
            stop_all([c for c in children if c not in held], grace, output)
            if after_done is not None:
                after_done()
            output.info(f"task done; {', '.join(c.name for c in held)} keeps running (the "
                        "finished run with a timeline): Ctrl-C to stop")
            while not received and all(c.exit_code() is None for c in held):
                time.sleep(POLL_PERIOD)
    finally:
        output.info(f"{reason}: stopping all nodes")
        stop_all(children, grace, output)
        for sig, handler in previous_handlers.items():
            signal.signal(sig, handler)
        listener.close()
    if code == 0:
        output.info(reason)
    else:
        _error(reason)
    return code


def _start_and_wait(commands, env, output, children, done, received, timeout, grace=5.0):
    deadline = None if timeout is None else time.monotonic() + timeout
    for command in commands:
        try:
            children.append(Child(command, env, output))
        except OSError as exc:
            return EXIT_DIED, f"cannot start {command.name}: {exc}"
        output.info(f"started {command.name} (pid {children[-1].proc.pid}): "
                    f"{' '.join(command.argv)}")
        if command.wait_for:
            output.info(f"waiting for {command.name}: '{command.wait_for}' before starting the "
                        "others (--no-view-wait: do not wait)")
            child = children[-1]
            while not child.waited_line.wait(POLL_PERIOD):
                if child.exit_code() is not None:
                    return EXIT_DIED, f"node {child.name} died (exit code {child.exit_code()})"
                if received:
                    return 128 + received[0], f"interrupted by {signal.Signals(received[0]).name}"
                if deadline is not None and time.monotonic() > deadline:
                    return EXIT_TIMEOUT, f"timed out after {timeout} s"
    return _wait(children, done, received,
                 None if deadline is None else max(0.0, deadline - time.monotonic()))


def _wait(children, done, received, timeout):
    """(exit code, reason) of the first event that ends the run."""
    deadline = None if timeout is None else time.monotonic() + timeout
    while True:
        for child in children:
            if child.exit_code() is not None:
                # a node that ends by itself (a sim at its duration) may beat the latched done
                # message to the listener by a moment: give that message a chance to arrive
                if child.exit_code() == 0 and done.wait(DONE_GRACE):
                    return 0, "task done"
                return EXIT_DIED, f"node {child.name} died (exit code {child.exit_code()})"
        if done.is_set():
            return 0, "task done"
        if received:
            return 128 + received[0], f"interrupted by {signal.Signals(received[0]).name}"
        if deadline is not None and time.monotonic() > deadline:
            return EXIT_TIMEOUT, f"timed out after {timeout} s"
        done.wait(POLL_PERIOD)


def _env_domain(env):
    value = env.get("ROS_DOMAIN_ID", "").strip()
    return int(value) if value else None


def _error(text: str):
    print(f"{LOG_PREFIX} error: {text}", file=sys.stderr, flush=True)


def parse_args(argv=None):
    parser = argparse.ArgumentParser(prog="puma_launch", description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", help="ros2 params file, a path or a name under config/ "
                        "(e.g. scenarios/circle.yaml; scenarios/circle_admittance.yaml: the "
                        "circle with admittance)")
    parser.add_argument("--algorithm", help="the control law (default: the scenario's, else "
                        "admittance)")
    parser.add_argument("--robot", help="the robot's model file (puma560_thesis, xarm6, panda or "
                        "a path; default: the scenario's, else puma560_thesis)")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID for every node")
    parser.add_argument("--record", metavar="DIR", help="also record all topics into DIR")
    parser.add_argument("--compose", action="store_true",
                        help="run puma_sim, force_controller and trajectory as nodes of one "
                        "process (puma_container): the same topics and parameters, no "
                        "cross-process hop")
    parser.add_argument("--view", action="store_true", help="also run puma_view, the 3D view "
                        "in the browser (it prints the URL)")
    parser.add_argument("--view-port", type=int, metavar="PORT", help="with --view: the page's "
                        f"port (default {DEFAULT_VIEW_PORT}; 0: any free one)")
    parser.add_argument("--view-wait", action=argparse.BooleanOptionalAction, default=None,
                        help="with --view: start the run once a browser has the page open "
                        "(default: when stdin is a terminal)")
    parser.add_argument("--view-hold", action=argparse.BooleanOptionalAction, default=True,
                        help="with --view: after the task, keep serving the finished run (a "
                        "timeline) until Ctrl-C (default: yes)")
    parser.add_argument("--timeout", type=float, help="stop after this many wall-clock seconds")
    parser.add_argument("--grace", type=float, default=5.0,
                        help="seconds between SIGINT, SIGTERM and SIGKILL (default 5)")
    parser.add_argument("--no-result", action="store_true",
                        help="with --record: no result line from the bag at the end")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="puma_launch_") as directory:
        try:
            scenario, origin, args.algorithm = find_scenario(args.scenario, args.algorithm)
            scenario = scenario.resolve()
            print(f"{LOG_PREFIX} scenario {scenario} (from {origin})", flush=True)
            viewed = args.view or args.view_port is not None
            params_file = compose_file(scenario, Path(directory), args.algorithm, args.robot,
                                       recorded=args.record is not None, viewed=viewed)
            port = (DEFAULT_VIEW_PORT if args.view_port is None else args.view_port) \
                if viewed else None
            if args.record:   # what ran, beside the bag (puma_view --bag reads the surfaces)
                record = Path(args.record)
                record.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(params_file, record.parent / f"{record.name}.run.yaml")
            view_wait = sys.stdin.isatty() if args.view_wait is None else args.view_wait
            commands = scenario_commands(params_file, args.record, port, args.compose,
                                         view_wait=viewed and view_wait,
                                         view_hold=viewed and args.view_hold)
        except (OSError, ValueError, yaml.YAMLError) as exc:
            _error(str(exc))
            return EXIT_DIED
        reported = []

        def report(done=True):
            """The bag rebuilt if need be, and the run's result line (once)."""
            if reported:
                return
            reported.append(True)
            if args.record:
                recover_bag(Path(args.record))
            if done and args.record and not args.no_result:
                try:
                    print(f"{LOG_PREFIX} {result_line(args.record, params_file)}", flush=True)
                except KeyboardInterrupt:  # Ctrl-C while it reads the bag: the run is done
                    pass

        code = run(commands, domain_id=args.domain_id, timeout=args.timeout, grace=args.grace,
                   after_done=report)
        report(code == 0)
        return code


def find_scenario(name, algorithm):
    """(path, where it was found, algorithm): the file ``name``, or for a name such as
    ``scenarios/circle_admittance.yaml`` that is not a file, its task's scenario with that law."""
    try:
        path, origin = locate_config(name)
        return path, origin, algorithm
    except FileNotFoundError:
        shorthand = task_and_law(name)
        if shorthand is None:
            raise
    task_file, law = shorthand
    if algorithm not in (None, law):
        raise ValueError(f"{name} names the law {law}, --algorithm {algorithm}: choose one")
    path, origin = locate_config(task_file)
    return path, f"{origin}, as {task_file} --algorithm {law}", law


def recover_bag(bag: Path):
    """A bag left without metadata.yaml (its recorder killed before it closed it): rebuilt from
    its complete chunks, as ``puma_ros bag reindex`` does, and said so."""
    from puma_force_control.tools.recorder import reindex

    if not bag.is_dir() or (bag / "metadata.yaml").exists():
        return
    try:
        counts = reindex(bag, log=lambda line: print(f"{LOG_PREFIX} {line}", flush=True))
    except (OSError, ValueError) as exc:
        _error(f"the recorder did not close {bag}, and it cannot be rebuilt: {exc}")
        return
    print(f"{LOG_PREFIX} the recorder did not close {bag}: rebuilt from its "
          f"{sum(counts.values())} readable messages (puma_ros bag reindex)", flush=True)


def result_line(bag, params_file) -> str:
    """'result: ...' of a recorded run (``run_summary``), or why there is none: never raises."""
    try:
        return "result: " + run_summary(bag, params_file)
    except Exception as exc:  # noqa: BLE001 - the run is done; its summary must not fail it
        return f"result: not computed ({exc.__class__.__name__}: {exc})"


def run_summary(bag, params_file) -> str:
    """Steady force, force RMSE and contact losses of a recorded run, as the experiment runner
    computes them (its task timeline, analysis.compute_metrics over run_data.load_run)."""
    from puma_force_control.analysis import compute_metrics, has_force_set_point
    from puma_force_control.tools import inprocess
    from puma_force_control.tools.experiment import task_timeline
    from puma_force_control.tools.run_data import load_run

    with open(params_file, encoding="utf-8") as f:
        sections = yaml.safe_load(f) or {}
    path_start, path_end, switch, end = task_timeline(sections)
    series = load_run(bag, path_start, path_end, switch, end_time=end,
                      labels={"parameters": inprocess.merged(sections)})
    m = compute_metrics(series)
    algorithm = series.labels["parameters"]["force_controller"].get("algorithm", "the law")
    rmse = (f"force RMSE {m.force_rmse:.3g} N" if has_force_set_point(series)
            else f"force RMSE n/a ({algorithm} has no force set-point)")
    return (f"steady force {m.steady_state_mean:.3g} N (std {m.steady_state_std:.2g}), {rmse}, "
            f"{m.contact_losses} contact losses, first contact at {m.time_to_first_contact:.3g} "
            f"s, peak {m.max_force:.3g} N" + (", DIVERGED" if m.diverged else ""))


if __name__ == "__main__":
    sys.exit(main())
