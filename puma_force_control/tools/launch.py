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
the run's file (its ``robot`` for the bag's /robot_description and /tf), and the sim (lockstep or
real time) waits until it records every topic of the three. With ``--view`` the 3D view in the browser, ``puma_view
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

Before any node starts the launcher checks what it can: the robot exists, every value has its
parameter's type (a list's elements too) and range, the ``--record`` folder does not exist yet,
the ``--view-port`` asked for is free (else it names the process holding it); and it looks at the ROS
graph for OCCUPANCY_WAIT s: nodes of the names it would start (or another puma_launch), or
publishers of the loop's topics, already on the domain belong to another run: it waits
OCCUPANT_LINGER (25) s for them to leave (a node SIGKILLed a moment ago stays in the graph
until its DDS lease ends, 20 s), then refuses naming them. At start it also removes the
``puma_launch_<pid>_*`` temporary folders of launchers that were killed (their pid is dead).

Stopping: the launcher listens to /trajectory/done (latched) with a small rclpy node of its own,
and takes only its own run's done: it gives its nodes a run id (environment PUMA_RUN_ID), which
their latched ~/ready carry, and a done counts only from the process (the publisher gid's DDS
participant, in the message's info) whose /trajectory/ready names this run; a stale run's
latched True is ignored.
When the task is done, on Ctrl-C/SIGTERM, on ``--timeout`` (wall clock) or when any node exits
first, it stops every node: SIGINT, then SIGTERM after ``--grace`` seconds, then SIGKILL after
another grace period (the recorder gets RECORDER_GRACE, 30 s, each time: it writes what it holds
and closes the bag; a bag left unclosed is rebuilt from its chunks, as ``puma_ros bag reindex``
does, and the launcher says so). Each node runs in its own process group (its own session, so a
terminal's Ctrl-C reaches only the launcher, which then stops them all) and the signals go to the
whole group, so grandchildren stop too. Every node (the container, the recorder and the view
too) dies with the launcher, however the launcher dies (SIGKILL included): each gets SIGINT from
the kernel when it does (prctl PR_SET_PDEATHSIG, Linux), and a watchdog process of the run
(tools.supervision: its own session, fed each node's process group through a pipe whose end
tells it the launcher is gone) stops their groups, SIGINT, SIGTERM, SIGKILL, ``--grace`` s apart.

A run whose task is done ends with one line of its result (steady force, force RMSE, contact
losses, peak: analysis.compute_metrics over run_data.load_run), or why it could not be computed:
from ``--record``'s bag, else from a bag of the run in its temporary directory, gone with it
(``result_bag``); ``--no-result`` leaves it out (and records nothing without ``--record``). The
line also compares the bag with the simulator's exit statistics (recorded on
/puma_sim/statistics): how many of the published /joint_states the bag holds, and the peak
contact force against the sim's max_contact_force. With a real-time scenario (a thread_priority)
the recorder runs SCHED_FIFO at the same priority (``--thread-priority``), so that the run's loops
do not starve it.

Exit status: 0 when the task is done (also when a node exits 0 and done comes within DONE_GRACE
s), 1 when a node died ("node <name> died (exit code N)"), the scenario is invalid or another
run holds the domain, 3 (EXIT_RESULT, EXIT_INCOMPLETE) when the task is done but the contact force
passed the sim's max_contact_force (its exit statistics say so, recorded or not) or the recorded
result is unsound (not computed, the bag lost more than MAX_LOST of the published
/joint_states), and when the recorder or the view stopped cleanly (exit 0: a SIGINT of its own)
before the task was done ("recorder stopped cleanly ...": the bag holds the run until then), 124
on timeout, 128 + signal number when interrupted.
"""
import argparse
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import yaml
from std_msgs.msg import Bool, String

from puma_force_control.paths import locate_config
from puma_force_control.ros_common import (
    LATCHED_QOS,
    RUN_ID_ENV,
    BackgroundNode,
    gid_bytes,
    participant_of,
    publisher_names,
)
from puma_force_control.scenario import (
    NODES,
    RECORDER,
    VIEW,
    WILDCARD,
    check_sections,
    compose,
    flatten,
    node_specs,
    read_yaml,
    task_and_law,
)
from puma_force_control.tools import supervision

CONTAINER = "puma_container"   # the three nodes in one process (--compose)
DONE_TOPIC = "/trajectory/done"
SIM_STATISTICS = "/puma_sim/statistics"
STATISTIC = re.compile(r"(\w+) ([-\d.e+]+)(?:,|$)")   # "name value" of puma_sim's statistics line
DEFAULT_VIEW_PORT = 8080
VIEW_WATCHED = "puma_view: a browser is watching"   # nodes.view.FirstBrowser's line
DONE_GRACE = 2.0  # s: after a node exits 0, how long the done message may still take to come
LOG_PREFIX = "[puma_launch]"
EXIT_DIED, EXIT_TIMEOUT = 1, 124
EXIT_RESULT = 3    # the task is done, but its recorded result is unsound (see the docstring)
EXIT_INCOMPLETE = 3   # the recorder or the view stopped by itself (exit 0) before done
MAX_LOST = 0.01    # of the published /joint_states a bag may miss before the run fails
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
    (``viewed``): the sim also waits for the recorder (the view), in lockstep and in real time,
    so that the bag (the view) holds every step from t = 0."""
    raw = read_yaml(scenario)
    composed = compose(raw, algorithm, robot, source=scenario)
    sim = composed["puma_sim"]["ros__parameters"]
    # lockstep: every node; a recorder (a view) in real time too: its clock starts once the
    # recorder records every topic, so that the bag holds the run from t = 0
    if sim.get("mode") == "lockstep" or recorded or viewed:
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
    sections = check_sections(read_yaml(params_file), params_file)
    commands = []
    if record_dir is not None:
        # ready once it records every topic of the three nodes from their first message
        recorder = [find_executable("puma_ros"), "bag", "record", "-o", str(record_dir), "--all",
                    "--node-name", RECORDER] + [a for n in NODES for a in ("--ready-for", n)]
        priority = run_priority(sections)
        if priority > 0:   # a real-time run: its loops at this priority would starve the recorder
            recorder += ["--thread-priority", str(priority)]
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


def run_priority(sections) -> int:
    """The highest thread_priority of a composed run's nodes (0: none runs real-time)."""
    common = (sections.get(WILDCARD) or {}).get("ros__parameters") or {}
    values = [((sections.get(node) or {}).get("ros__parameters") or {}).get(
        "thread_priority", common.get("thread_priority", 0)) for node in NODES]
    return max([int(v) for v in values if isinstance(v, int)] + [0])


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
    """One node process, leader of its own process group, its output pumped to Output. It gets
    SIGINT when the launcher dies, however it dies (supervision.parent_death_preexec: prctl
    PR_SET_PDEATHSIG on Linux; the run's Watchdog stops its whole group too)."""

    def __init__(self, command: NodeCommand, env: dict, output: Output, watchdog=None):
        self.name, self.grace = command.name, command.grace
        self.command = command
        self.killed = False
        self.statistics = {}   # puma_sim's exit statistics, {name: text}
        self.waited_line = threading.Event()   # command.wait_for was printed
        self.proc = subprocess.Popen(
            command.argv, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, errors="replace", start_new_session=True,
            preexec_fn=supervision.parent_death_preexec(signal.SIGINT))
        if watchdog is not None:
            watchdog.watch(self.proc.pid)
        self.pgid = self.proc.pid   # a session leader's pid is its group id
        self._pump = threading.Thread(target=self._forward, args=(output,), daemon=True)
        self._pump.start()

    def _forward(self, output: Output):
        for text in self.proc.stdout:
            output.line(f"[{self.name}]", text)
            if "statistics: " in text:   # puma_sim's exit line: its counts
                self.statistics = dict(STATISTIC.findall(text.split("statistics: ", 1)[1]))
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
    """Sets ``event`` when this run's trajectory node says True on /trajectory/done (an rclpy
    node on its own context).

    Only this run's done counts: the launcher gives its nodes a run id (RUN_ID_ENV), which the
    trajectory node's latched ~/ready carries; a done counts only from the participant (the
    gid's GUID prefix, ros_common.participant_of: the process) whose ready named this run. A
    stale node's latched True is ignored and named. ``occupants()`` looks at the graph before
    any node starts, for another run's nodes of the same names."""

    def __init__(self, event: threading.Event, domain_id=None, output=None, run_id=None):
        super().__init__("puma_launch", domain_id)
        self._event, self._output, self.run_id = event, output or Output(), run_id
        self._ours, self._theirs = set(), set()   # participants whose ready names this run/not
        self._done_from = set()                   # participants that said done
        self._ignored = set()

    def occupants(self, names, wait: float) -> list:
        """The nodes among ``names`` (and other launchers) seen on the domain within ``wait`` s
        (discovery takes a moment), as /namespace/name."""
        end = time.monotonic() + wait
        while True:
            nodes = self.node.get_node_names_and_namespaces()
            found = {f"{ns.rstrip('/')}/{name}" for name, ns in nodes if name in names}
            # endpoints are discovered before the nodes' names: a publisher of a loop topic is
            # another run's too
            for topic in OCCUPIED_TOPICS:
                for name in publisher_names(self.node, topic).values():
                    found.add(name or f"a publisher of {topic}")
            found = sorted(found)
            launchers = sum(name == self.node.get_name() for name, _ in nodes)
            if launchers > 1:
                found.append(f"{launchers - 1} other puma_launch")
            if found or time.monotonic() >= end:
                return found
            time.sleep(0.05)

    def occupants_staying(self, names, linger: float) -> list:
        """The occupants still there after up to ``linger`` s ([] as soon as they are gone)."""
        end = time.monotonic() + linger
        while True:
            found = self.occupants(names, 0.0)
            if not found or time.monotonic() >= end:
                return found
            time.sleep(0.2)

    def listen(self):
        self.node.create_subscription(String, DONE_TOPIC.rsplit("/", 1)[0] + "/ready",
                                      self._on_ready, LATCHED_QOS)
        self.node.create_subscription(Bool, DONE_TOPIC, self._on_done, LATCHED_QOS)

    @staticmethod
    def _participant(info):
        return participant_of(gid_bytes((info.get("publisher_gid") or {}).get("data")))

    def _on_ready(self, msg, info):
        try:
            run = json.loads(msg.data).get("run")
        except (ValueError, AttributeError):
            run = None
        participant = self._participant(info)
        if self.run_id is None or run == self.run_id or participant is None:
            self._ours.add(participant)
        else:
            self._theirs.add(participant)
        self._check()

    def _on_done(self, msg, info):
        if msg.data:
            self._done_from.add(self._participant(info))
            self._check()

    def _check(self):
        if self._done_from & self._ours:
            self._event.set()
        for stale in (self._done_from & self._theirs) - self._ignored:
            self._ignored.add(stale)
            self._output.info("ignored a /trajectory/done from a trajectory node of another "
                              "run (its ~/ready names another run id)")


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


# s the launcher looks at the graph for another run's nodes before starting its own (discovery
# on the loopback takes some 0.1-0.5 s; a loaded machine more)
OCCUPANCY_WAIT = 3.0
# topics only a run's own nodes publish: a publisher of one on the domain is another run's
OCCUPIED_TOPICS = ("/clock", "/joint_states", "/effort_controller/commands", DONE_TOPIC,
                   "/reference/trajectory")
# s it waits for such nodes to leave before it refuses: a node SIGKILLed a moment ago stays in
# the graph until its DDS participant's lease ends (Fast DDS: 20 s), and a campaign's next run on
# the same domain must not fail for it
OCCUPANT_LINGER = 25.0


def node_names(commands) -> set:
    """The ROS node names ``commands`` start (the container's three)."""
    names = set()
    for command in commands:
        names.update(NODES if command.name == CONTAINER else (command.name,))
    return names


def run(commands, *, env=None, domain_id=None, timeout=None, grace=5.0, output=None,
        occupancy_wait=OCCUPANCY_WAIT, linger=OCCUPANT_LINGER, check_domain=True,
        sim_statistics=None, after_done=None) -> int:
    """Start ``commands``, wait for done, a death, a signal or the timeout; stop all; exit code.
    Refuses (exit 1, naming them) when another run's nodes are on the domain (``check_domain``:
    the look at the graph; off only for a test of the done listener behind it).
    ``sim_statistics`` (a dict): filled with puma_sim's exit statistics, if it printed them. A
    command with ``hold`` outlives the done task: the others are stopped, ``after_done()`` is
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
    # a launcher started with them blocked (a Ray worker blocks SIGINT in the processes it
    # starts) would not hear them, and its nodes, inheriting the mask, would sit out the SIGINT
    # they are stopped with until the grace ran out (two node runs on Ray: 65.8 s, 37.9 s local)
    previous_mask = signal.pthread_sigmask(signal.SIG_UNBLOCK, (signal.SIGINT, signal.SIGTERM))
    env[RUN_ID_ENV] = uuid.uuid4().hex   # the nodes' ~/ready carry it (DoneListener)
    listener = DoneListener(done, domain_id if domain_id is not None else _env_domain(env),
                            output, env[RUN_ID_ENV])
    occupants = listener.occupants(node_names(commands), occupancy_wait) if check_domain else []
    if occupants and linger > 0:
        output.info(f"{', '.join(occupants)} already on the domain: waiting up to {linger:g} s "
                    "for them to leave (a node killed a moment ago stays in the graph until its "
                    "DDS lease ends)")
        occupants = listener.occupants_staying(node_names(commands), linger)
    if occupants:
        listener.close()
        for sig, handler in previous_handlers.items():
            signal.signal(sig, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, previous_mask)
        _error(f"another run holds ROS domain {_env_domain(env) or 0}: {', '.join(occupants)} "
               "already running (stop them, or use another --domain-id); nothing started")
        return EXIT_DIED
    listener.listen()
    children = []
    code, reason = EXIT_DIED, "launcher failed"
    watchdog = supervision.Watchdog(grace)
    try:
        code, reason = _start_and_wait(commands, env, output, children, done, received, timeout,
                                       watchdog)
        held = [c for c in children if c.command.hold and c.exit_code() is None]
        if code == 0 and held:
            stop_all([c for c in children if c not in held], grace, output)
            if sim_statistics is not None:   # the result line reads them
                sim_statistics.update(next((c.statistics for c in children if c.statistics), {}))
            if after_done is not None:
                after_done()
            output.info(f"task done; {', '.join(c.name for c in held)} keeps running (the "
                        "finished run with a timeline): Ctrl-C to stop")
            while not received and all(c.exit_code() is None for c in held):
                time.sleep(POLL_PERIOD)
    finally:
        output.info(f"{reason}: stopping all nodes")
        stop_all(children, grace, output)
        watchdog.release()
        for sig, handler in previous_handlers.items():
            signal.signal(sig, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, previous_mask)
        listener.close()
    statistics = next((c.statistics for c in children if c.statistics), {})
    if sim_statistics is not None:
        sim_statistics.update(statistics)
    exceeded = int(statistics.get("force_bound_exceeded_steps", 0))
    if code == 0 and exceeded:
        code, reason = EXIT_RESULT, (f"{reason}, but the contact force passed the sim's "
                                     f"max_contact_force for {exceeded} steps (peak "
                                     f"{statistics.get('peak_contact_force')} N)")
    if code == 0:
        output.info(reason)
    else:
        _error(reason)
    return code


def _start_and_wait(commands, env, output, children, done, received, timeout, watchdog=None):
    deadline = None if timeout is None else time.monotonic() + timeout
    for command in commands:
        try:
            children.append(Child(command, env, output, watchdog))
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
    return _wait(children, done, received, timeout, deadline)


def _wait(children, done, received, timeout, deadline=None):
    """(exit code, reason) of the first event that ends the run: ``timeout`` s after the start
    (``deadline``, time.monotonic(); default: from now)."""
    if deadline is None and timeout is not None:
        deadline = time.monotonic() + timeout
    while True:
        for child in children:
            if child.exit_code() is not None:
                # a node that ends by itself (a sim at its duration) may beat the latched done
                # message to the listener by a moment: give that message a chance to arrive
                if child.exit_code() == 0 and done.wait(DONE_GRACE):
                    return 0, "task done"
                if child.exit_code() == 0 and child.name in (RECORDER, VIEW):
                    # stopped cleanly (a SIGINT of its own): not a death, yet the run is not
                    # whole (a bag that ends here)
                    return EXIT_INCOMPLETE, (f"{child.name} stopped cleanly (exit code 0) before "
                                             "the task was done" + (": the bag holds the run "
                                                                    "until then" if child.name
                                                                    == RECORDER else ""))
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
                        help="no result line at the end (without --record: no recording "
                        "for it either)")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    for path in supervision.clean_stale_folders():
        print(f"{LOG_PREFIX} removed {path} (left by a launcher that was killed)", flush=True)
    with supervision.make_run_folder() as directory:
        try:
            scenario, origin, args.algorithm = find_scenario(args.scenario, args.algorithm)
            scenario = scenario.resolve()
            print(f"{LOG_PREFIX} scenario {scenario} (from {origin})", flush=True)
            viewed = args.view or args.view_port is not None
            bag = result_bag(args, directory)
            params_file = compose_file(scenario, Path(directory), args.algorithm, args.robot,
                                       recorded=bag is not None, viewed=viewed)
            check_run_file(params_file)
            port = (DEFAULT_VIEW_PORT if args.view_port is None else args.view_port) \
                if viewed else None
            if args.view_port:   # the port asked for, or none (the default may move on)
                check_port_free(args.view_port)
            if args.record and Path(args.record).exists():
                raise ValueError(f"--record {args.record}: it exists already (the recorder writes "
                                 "a new folder): remove it or choose another")
            if args.record:   # what ran, beside the bag (puma_view --bag reads the surfaces)
                record = Path(args.record)
                record.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(params_file, record.parent / f"{record.name}.run.yaml")
            view_wait = sys.stdin.isatty() if args.view_wait is None else args.view_wait
            commands = scenario_commands(params_file, bag, port, args.compose,
                                         view_wait=viewed and view_wait,
                                         view_hold=viewed and args.view_hold)
        except (OSError, ValueError, yaml.YAMLError) as exc:
            _error(str(exc))
            return EXIT_DIED
        sim_statistics = {}
        reported = []

        def report(done=True) -> int:
            """The bag rebuilt if need be, and the run's result line (once): EXIT_RESULT when it
            is unsound, else 0."""
            if reported:
                return reported[0]
            outcome = 0
            if bag is not None:
                recover_bag(bag)
            if done and bag is not None and not args.no_result:
                try:
                    line, sound = result_line(bag, params_file, sim_statistics)
                    print(f"{LOG_PREFIX} {line}", flush=True)
                    if not sound:
                        _error(f"the run's result is unsound: {line}")
                        outcome = EXIT_RESULT
                except KeyboardInterrupt:  # Ctrl-C while it reads the bag: the run is done
                    pass
            reported.append(outcome)
            return outcome

        code = run(commands, domain_id=args.domain_id, timeout=args.timeout, grace=args.grace,
                   sim_statistics=sim_statistics, after_done=report)
        # the task done (also when its force passed the sim's bound): its result line
        result = report(code in (0, EXIT_RESULT))   # after a hold, the one of after_done
        return code or result


def check_run_file(params_file: Path):
    """ValueError, before any node starts, for what the nodes would refuse one by one with a
    traceback: a robot that does not exist, a value of the wrong type (a list with an element
    of the wrong type, a string for a number) or out of its range."""
    from puma_force_control.robots import load_robot

    with open(params_file, encoding="utf-8") as f:
        sections = yaml.safe_load(f) or {}
    common = flatten((sections.get(WILDCARD) or {}).get("ros__parameters"))
    try:
        model = load_robot(common["robot"]) if "robot" in common else load_robot()
    except (FileNotFoundError, ValueError) as exc:
        raise ValueError(f"robot: {exc}") from exc
    for node, specs in node_specs().items():
        if node not in sections:
            continue
        by_name = {spec.name: spec for spec in specs}
        values = {**common, **flatten((sections[node] or {}).get("ros__parameters"))}
        for name, value in values.items():
            spec = by_name.get(name)
            reason = spec.check(spec.coerce(value), model.dof) if spec is not None else None
            if reason:
                raise ValueError(f"{params_file.name}: {node} parameter {name}: {reason}")


def check_port_free(port: int):
    """OSError naming who holds ``port`` on this machine (the view would serve elsewhere)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("127.0.0.1", int(port)))
        except OSError as exc:
            raise OSError(f"--view-port {port}: the port is taken ({port_holder(port)}): stop "
                          "it or choose another port (0: any free one)") from exc


def port_holder(port: int) -> str:
    """'pid N (name)' of the process listening on TCP ``port`` (Linux /proc), or 'by another
    user's process' when it cannot be seen."""
    inodes = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if int(fields[1].rsplit(":", 1)[1], 16) == port and fields[3] == "0A":  # LISTEN
                inodes.add(fields[9])
    for fd_dir in Path("/proc").glob("[0-9]*/fd"):
        try:
            for fd in fd_dir.iterdir():
                target = os.readlink(fd)
                if target.startswith("socket:[") and target[8:-1] in inodes:
                    pid = fd_dir.parent.name
                    name = (fd_dir.parent / "comm").read_text().strip()
                    return f"held by pid {pid} ({name})"
        except OSError:
            continue
    return "held by a process this user cannot see"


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


def result_bag(args, directory):
    """The bag a run's result line comes from: ``--record``'s, else (unless ``--no-result``) one
    in the run's temporary ``directory``, so every run ends with its result."""
    if args.record:
        return Path(args.record)
    return None if args.no_result else Path(directory) / "result_bag"


def result_line(bag, params_file, sim_statistics=None) -> tuple:
    """('result: ...' of a recorded run (``run_summary``) and the bag's check against the sim's
    statistics (``bag_check``), whether both are sound), or why there is none: never raises."""
    try:
        summary = run_summary(bag, params_file)
    except Exception as exc:  # noqa: BLE001 - the run is done; its summary must not fail it
        return f"result: not computed ({exc.__class__.__name__}: {exc})", False
    try:
        check, sound = bag_check(bag, sim_statistics)
    except Exception as exc:  # noqa: BLE001
        return f"result: {summary}; bag not checked ({exc.__class__.__name__}: {exc})", False
    return f"result: {summary}; {check}", sound


def bag_check(bag, sim_statistics=None) -> tuple:
    """(text, sound): the /joint_states in the bag against those the sim says it published (its
    exit statistics ``sim_statistics``, else its last /puma_sim/statistics in the bag:
    published_states up to its sim_time, republished ones not counted twice), and the peak
    contact force against the sim's bound."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_KILTED)
    statistics, stamps = None, set()
    with Reader(bag) as reader:
        wanted = [c for c in reader.connections if c.topic in (SIM_STATISTICS, "/joint_states")]
        for connection, _, data in reader.messages(connections=wanted):
            if connection.topic == "/joint_states":
                # the header stamp leads the CDR payload (after its 4-byte encapsulation)
                stamps.add(struct.unpack_from("<iI", data, 4))
            else:
                msg = typestore.deserialize_cdr(data, connection.msgtype)
                statistics = {kv.key: kv.value for kv in msg.values}
    if sim_statistics and "published_states" in sim_statistics:
        statistics = sim_statistics   # the last word: the bag may miss its final message
    if not statistics or "published_states" not in statistics:
        return f"the bag holds no {SIM_STATISTICS} with published_states: what it lost is " \
            "unknown", False
    end_ns = round(float(statistics["sim_time"]) * 1e9)
    published = int(statistics["published_states"]) - int(statistics.get("republished_states", 0))
    kept = min(sum(sec * 1_000_000_000 + nsec <= end_ns for sec, nsec in stamps), published)
    share = kept / published if published else 0.0
    parts = [f"the bag holds {kept} of the {published} /joint_states published until "
             f"t = {end_ns * 1e-9:.3f} s ({100.0 * share:.2f} %)"]
    sound = share >= 1.0 - MAX_LOST
    if not sound:
        parts[0] += f": LOST {published - kept}, more than {100 * MAX_LOST:g} %"
    exceeded = int(statistics.get("force_bound_exceeded_steps", 0))
    peak = statistics.get("peak_contact_force")
    if peak is not None:
        parts.append(f"peak contact force {float(peak):.4g} N" + (
            f": ABOVE the sim's max_contact_force for {exceeded} steps" if exceeded else
            " within the sim's max_contact_force"))
    return ", ".join(parts), sound and not exceeded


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
