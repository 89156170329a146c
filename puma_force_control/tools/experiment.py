"""puma_experiment: run scenarios through the real nodes (or in-process), and report.

    puma_experiment SCENARIO.yaml [--algorithm LAW] [--robot ROBOT] [--sweep NODE:PARAM=V1,V2,...]
                    [-o OUT] [--jobs N]
    puma_experiment reproduce [--robot ROBOT] [-o OUT] [--jobs N] [--only GROUP ...]
                    [--backend nodes|composed|inprocess]
    puma_experiment demo [-o OUT]

Backends: ``nodes`` (default): each run is ``puma_launch SCENARIO --record BAG`` in lockstep mode
on its own ROS_DOMAIN_ID, and the metrics and figures come from the recorded bag alone;
``composed``: the same with the three loop nodes in one puma_container process (``puma_launch
--compose``: no DDS hop between them, the recorder still a process of its own);
``inprocess``: the same core objects without ROS (tools.inprocess), which in lockstep give the
nodes' trajectories exactly (test/test_inprocess_equality.py). OUT gets ``report.md``,
``metrics.csv``, ``figures/`` and ``runs/<group>/<run>/`` (params, log, bag).

A campaign file (config/experiments/*.yaml) has ``groups`` (a scenario, with the group's
``algorithm``, run once per value of a swept parameter, once per named set of overrides (which may
name their own ``scenario`` and ``algorithm``), or once per law of ``algorithms``: a list, or
``thesis`` for every registered law of the thesis' comparison), optional ``variants``
(named overrides a group applies to all its runs, e.g. our setup next to the thesis'), a
``setup`` list (the settings the report labels thesis / added here) and ``stability`` (the gains
whose critical value is measured by bisection, in-process, next to the exact sampled-data
prediction of ``stability``). Runs with
identical parameters are run once and shared between groups.
"""
import argparse
import copy
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from puma_force_control import scenario as scenario_file
from puma_force_control.analysis import compute_metrics
from puma_force_control.control import ALGORITHMS
from puma_force_control.control.base import THESIS
from puma_force_control.paths import config_file
from puma_force_control.tools import inprocess
from puma_force_control.tools.claims import summary as claim_summary
from puma_force_control.tools.run_data import LateRecording, load_run

DOMAIN_BASE = 102          # experiment domains start above the test suite's (1..90)
# lockstep state 0 waits for the controller, the trajectory node and the recorder (puma_launch
# --record names it recorder; it announces itself once it records every topic of puma_sim), so
# the bag holds every step from t = 0
RECORDED_START = {"lockstep_wait_for": ["force_controller", "trajectory", "recorder"]}
RUN_TIMEOUT = 180.0        # s of wall time for one run
LAUNCH_GRACE = 60.0        # s past RUN_TIMEOUT before a launcher that has not exited is killed
BACKENDS = ("nodes", "composed", "inprocess")
NODE_BACKENDS = ("nodes", "composed")   # recorded runs of the real nodes (composed: puma_launch --compose)
# a sweep of more runs asks for --yes first (it prints the count and the estimated time)
SWEEP_CONFIRM_RUNS = 50
# s of wall time per run beyond its sim time, and wall per sim second, of a lockstep run
# through the real nodes on a 2-core machine (start-up, discovery, the bag's close): the
# estimate only
RUN_OVERHEAD, WALL_PER_SIM_SECOND = 12.0, 4.0


@dataclass
class RunSpec:
    group: str
    label: str
    params: dict                       # the full ros2 params file content
    directory: Path = None

    @property
    def key(self) -> str:
        """Identical parameters as the nodes see them, identical run (lockstep is
        deterministic): a swept value equal to the default is the default's run."""
        return yaml.safe_dump(inprocess.merged(self.params), sort_keys=True)


@dataclass
class RunResult:
    spec: RunSpec
    exit_code: int
    wall_time: float
    series: object = None
    metrics: object = None
    error: str = ""
    details: dict = field(default_factory=dict)   # e.g. a map cell's class (tools.engine)


@dataclass
class Group:
    name: str
    title: str
    runs: list
    compare: bool = False
    drawn_path: bool = False
    force_axes: tuple = (0,)
    variant: str = ""
    note: str = ""
    results: list = field(default_factory=list)


@dataclass
class Campaign:
    groups: list
    variants: dict = field(default_factory=dict)    # name: {description, overrides}
    setup: list = field(default_factory=list)       # {parameter, origin, note}
    setup_scenario: str = ""                        # where the setup's values are read
    stability: dict = field(default_factory=dict)
    robot: str = None                               # None: the scenarios' (the thesis PUMA)


def load_scenario(name, algorithm=None, robot=None) -> dict:
    """A scenario file composed for ``algorithm`` and ``robot`` (puma_force_control.scenario)."""
    return scenario_file.compose(scenario_file.load(name), algorithm, robot, source=name)


def with_overrides(params: dict, overrides: dict) -> dict:
    """A copy of a params file with {node: {parameter: value}} set."""
    out = copy.deepcopy(params)
    for node, values in (overrides or {}).items():
        out.setdefault(node, {}).setdefault("ros__parameters", {}).update(values)
    return out


def parse_sweep(text):
    """'force_controller:stiffness.k_f=0.0001,0.001' -> (node, parameter, [values])."""
    try:
        target, values = text.split("=", 1)
        node, parameter = target.split(":", 1)
    except ValueError:
        raise ValueError(f"--sweep {text!r}: expected NODE:PARAMETER=V1,V2,...") from None
    parsed = [yaml.safe_load(v) for v in values.split(",") if v.strip()]
    if not parsed:
        raise ValueError(f"--sweep {text!r}: no values")
    if any(isinstance(v, float) for v in parsed):
        # '0,0.001' is a double sweep: ROS refuses an integer for a double parameter
        parsed = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in parsed]
    return node, parameter, parsed


def sweep_runs(group_name, params, node, parameter, values, label=None):
    label = label or (parameter + "={}")
    return [RunSpec(group_name, label.format(v), with_overrides(params, {node: {parameter: v}}))
            for v in values]


def campaign_groups(path) -> list:
    return load_campaign(path).groups


def load_campaign(path, robot=None) -> Campaign:
    """A campaign file (config/experiments/*.yaml), its runs on ``robot`` (default: the
    scenarios', the thesis PUMA)."""
    with open(config_file(path), encoding="utf-8") as f:
        raw = yaml.safe_load(f)
    variants = raw.get("variants") or {}
    groups = []
    for g in raw["groups"]:
        if robot and g.get("robots") and robot not in g["robots"]:
            continue   # written for other robots (e.g. a PUMA start pose): left out
        runs = []

        def scenario(overrides=None, g=g):
            overrides = dict(overrides or {})
            name = overrides.pop("scenario", None) or g["scenario"]
            law = overrides.pop("algorithm", None) or g.get("algorithm")
            return with_overrides(load_scenario(name, law, robot), overrides)

        if "sweep" in g:
            s = g["sweep"]
            runs = sweep_runs(g["name"], scenario(), s["node"], s["parameter"], s["values"],
                              s.get("label"))
        for label, overrides in (g.get("runs") or {}).items():
            runs.append(RunSpec(g["name"], label, scenario(overrides)))
        laws = g.get("algorithms") or []
        if laws == "thesis":  # every registered law of the thesis' comparison
            laws = [name for name, law in ALGORITHMS.items() if law.ORIGIN == THESIS]
        for law in laws:
            runs.append(RunSpec(g["name"], law, scenario({"algorithm": law})))
        shared = g.get("overrides") or {}
        variant = g.get("variant", "")
        if variant:
            if variant not in variants:
                raise ValueError(f"group {g['name']}: unknown variant {variant!r}")
            shared = _merge(shared, variants[variant]["overrides"])
        for run in runs:
            run.params = with_overrides(run.params, shared)
        groups.append(Group(g["name"], g.get("title", g["name"]), runs, bool(g.get("compare")),
                            bool(g.get("drawn_path")), tuple(g.get("force_axes", (0,))),
                            variant, g.get("note", "")))
    names = [g.name for g in groups]
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        raise ValueError(f"{path}: groups named twice: {', '.join(sorted(duplicates))}")
    return Campaign(groups, variants, raw.get("setup") or [], raw.get("setup_scenario", ""),
                    raw.get("stability") or {}, robot)


def _merge(a: dict, b: dict) -> dict:
    """{node: {param: value}} b over a."""
    out = {node: dict(values) for node, values in (a or {}).items()}
    for node, values in (b or {}).items():
        out.setdefault(node, {}).update(values)
    return out


def task_timeline(params: dict):
    """(path_start, path_end, switch_time or None, end) of a scenario's trajectory section."""
    _, task_params, task = inprocess.task_of(inprocess.merged(params))
    switch = task_params.switch_time if task_params.task == "discontinuous_circle" else None
    return task.path_start_time, task.path_end_time, switch, task.end_time


def _launcher():
    candidate = Path(sys.executable).parent / "puma_launch"
    return [str(candidate)] if candidate.exists() else [sys.executable, "-m", "puma_force_control.tools.launch"]


def _labels(spec: RunSpec) -> dict:
    return {"run": spec.label, "parameters": inprocess.merged(spec.params)}


_LAUNCHERS = set()            # the puma_launch processes of node runs in flight
_LAUNCHERS_LOCK = threading.Lock()


def stop_launchers(kill=False):
    """SIGINT (``kill``: SIGKILL) to every node run's puma_launch in flight: an interrupted
    campaign's (engine.stop_workers); each launcher stops its own nodes."""
    with _LAUNCHERS_LOCK:
        launchers = [p for p in _LAUNCHERS if p.poll() is None]
    for proc in launchers:
        try:
            proc.send_signal(signal.SIGKILL if kill else signal.SIGINT)
        except ProcessLookupError:
            pass


FORCE_BOUND_LINE = "passed the sim's max_contact_force"   # puma_launch's EXIT_RESULT reason
EXIT_RESULT = 3   # tools.launch.EXIT_RESULT (not imported: launch pulls in rclpy)


def execute(spec: RunSpec, domain_id: int, compose=False) -> RunResult:
    """One run through the real nodes: params file -> puma_launch --record -> metrics
    (``compose``: the three loop nodes as one puma_container process). A run whose contact
    force passed the sim's bound (puma_launch exit 3 with that reason) is a result, flagged in
    ``details["force_bound"]`` (by analyze, from its launch.log); a bag whose recording began
    late (LateRecording) is run again once, and said."""
    try:
        return _execute_once(spec, domain_id, compose, retry=True)
    except LateRecording as exc:
        print(f"{spec.group}/{spec.label}: {exc}; running it again", flush=True)
        result = _execute_once(spec, domain_id, compose, retry=False)
        result.details["rerun"] = str(exc)
        return result


def _execute_once(spec: RunSpec, domain_id: int, compose, retry) -> RunResult:
    spec.directory.mkdir(parents=True, exist_ok=True)
    params_file = spec.directory / "params.yaml"
    params = with_overrides(spec.params, {"puma_sim": RECORDED_START})
    params_file.write_text(yaml.safe_dump(params, sort_keys=False))
    bag = spec.directory / "bag"
    if bag.exists():
        shutil.rmtree(bag)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain_id),
               PYTHONUNBUFFERED="1")
    start = time.monotonic()
    with open(spec.directory / "launch.log", "w", encoding="utf-8") as log:
        # (in the terminal's process group: Ctrl-C reaches the launcher, which stops its nodes)
        # --no-result: the campaign computes the metrics itself (the line costs ~3 s a run)
        proc = subprocess.Popen(
            _launcher() + [str(params_file), "--record", str(bag), "--timeout", str(RUN_TIMEOUT),
                           "--no-result"] + (["--compose"] if compose else []),
            env=env, stdout=log, stderr=subprocess.STDOUT)
        with _LAUNCHERS_LOCK:
            _LAUNCHERS.add(proc)
        try:
            code = proc.wait(RUN_TIMEOUT + LAUNCH_GRACE)
        except subprocess.TimeoutExpired:   # stuck after its own --timeout (seen: in its
            proc.kill()                     # node's destroy after "task done")
            code = proc.wait()
        finally:
            with _LAUNCHERS_LOCK:
                _LAUNCHERS.discard(proc)
    result = RunResult(spec, code, time.monotonic() - start)
    if code == EXIT_RESULT and _force_bound_reason(spec.directory):
        result.exit_code = 0   # the task ran to its end: the bag is whole (analyze flags it)
    elif code != 0:
        result.error = f"puma_launch exited {code} (see {spec.directory / 'launch.log'})"
        return result
    return analyze(spec, result, raise_late=retry)


def _force_bound_reason(run_dir: Path) -> str:
    """The launcher's reason (launch.log) when the task was done but the force passed the sim's
    bound; "" if it did not (or there is no log)."""
    log_file = run_dir / "launch.log"
    if not log_file.is_file():
        return ""
    for line in reversed(log_file.read_text(encoding="utf-8", errors="replace").splitlines()):
        if FORCE_BOUND_LINE in line:
            return line.split("but ", 1)[-1].strip()
    return ""


def analyze(spec: RunSpec, result: RunResult = None, raise_late=False) -> RunResult:
    """Metrics of a recorded run, from its bag alone (``raise_late``: a LateRecording is raised,
    for the caller to run it again, instead of reported)."""
    result = result or RunResult(spec, 0, 0.0)
    try:
        path_start, path_end, switch, end = task_timeline(spec.params)
        result.series = load_run(spec.directory / "bag", path_start, path_end, switch,
                                 labels=_labels(spec), end_time=end)
        result.metrics = compute_metrics(result.series)
        bound = _force_bound_reason(spec.directory)
        if bound:
            result.details["force_bound"] = bound
    except Exception as exc:  # a broken run is reported, the campaign goes on
        if raise_late and isinstance(exc, LateRecording):
            raise
        result.error = f"analysis failed: {exc}"
    return result


def execute_inprocess(spec: RunSpec) -> RunResult:
    """One run of the same core objects without ROS (no bag)."""
    start = time.monotonic()
    result = RunResult(spec, 0, 0.0)
    try:
        params = inprocess.merged(spec.params)
        run = inprocess.run_scenario(params, labels=_labels(spec),
                                     duration=_sim_duration(params))
        result.series = run.series
        result.series.extra["ik_failures"] = run.ik_failures
        result.metrics = compute_metrics(run.series)
    except Exception as exc:  # reported, the campaign goes on
        result.exit_code, result.error = 1, f"in-process run failed: {exc}"
    result.wall_time = time.monotonic() - start
    return result


def _sim_duration(params):
    """What a lockstep launch simulates: to the trajectory's end (the launcher stops on done)."""
    _, _, task = inprocess.task_of(params)
    sim = float(params["puma_sim"].get("duration", 0.0))
    return min(task.end_time, sim) if sim > 0.0 else task.end_time


def run_all(groups, out_dir: Path, jobs: int, domain_base: int = DOMAIN_BASE, from_bags=False,
            backend="nodes", engine=None, resume=False):
    """Run every distinct spec once (identical parameters share a run) on ``engine`` (default:
    the local pools), streamed to OUT/results.jsonl; fills group.results."""
    from puma_force_control.tools.engine import Engine, run_specs
    specs = [spec for g in groups for spec in g.runs]
    for spec in specs:
        spec.directory = out_dir / "runs" / spec.group / _slug(spec.label)
    unique = {}
    for spec in specs:
        unique.setdefault(spec.key, spec)
    todo = list(unique.values())
    total = len(todo)
    engine = engine or Engine("local", jobs, domain_base)
    results, elapsed = run_specs(todo, out_dir, engine, backend, from_bags, resume)
    by_key = {r.spec.key: r for r in results}
    for g in groups:
        g.results = [_shared(by_key[spec.key], spec) for spec in g.runs]
    print(f"{total} runs ({len(specs) - total} shared) in {elapsed:.1f} s with {engine.jobs} "
          f"parallel job(s), backend {backend}, engine {engine.kind}", flush=True)
    return [r for g in groups for r in g.results], elapsed


def _shared(result: RunResult, spec: RunSpec) -> RunResult:
    """The result of an identical run, as this group's (its own label)."""
    if result.spec is spec:
        return result
    out = copy.copy(result)
    out.spec = spec
    if result.series is not None:
        out.series = copy.copy(result.series)
        out.series.labels = {**result.series.labels, "run": spec.label}
    return out


def _slug(text):
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in text)


# -- stability limits -------------------------------------------------------------------------

def stability_cells(config: dict) -> list:
    """(entry, period) pairs of a campaign's ``stability`` section."""
    return [(entry, float(period)) for entry in config.get("entries", [])
            for period in config.get("periods", [0.001, 0.002, 0.003])]


def measure_limit(cell, duration=2.5):
    """Bisect one gain at one control period, each probe a full in-process run of the
    entry's scenario judged by analysis.instability. Returns a dict for the report."""
    from puma_force_control.analysis import holds_contact, instability
    from puma_force_control.stability import bisect
    entry, period = cell
    params = inprocess.load_params(entry["scenario"], entry.get("law"), entry.get("robot"))
    node, parameter = entry["gain"].split(":", 1) if ":" in entry["gain"] else (
        "force_controller", entry["gain"])
    # the contact loop's stability, not the approach: the arm starts at rest on the wall where
    # the path begins, pressing it with ``start_force`` (F_D for the laws that track it: else
    # their large gains drive the reference out of reach before the first contact, a workspace
    # limit rather than a stability one)
    on_wall = on_surface_start(params, float(entry.get("start_force", 0.0)))
    probes = []

    def stable(value):
        run = inprocess.run_scenario(params, {
            "puma_sim": {"control_period": period, "initial_joint_positions": on_wall,
                         **entry.get("puma_sim", {})},
            node: {parameter: float(value)}, "trajectory": {"duration": duration}})
        # stable: the target stays reachable, no sustained loss of contact or oscillation, and
        # the tip presses the wall at the end; a probe that never touched the wall
        # (analysis.NO_CONTACT) is not stable: it says nothing of the contact loop, and the
        # bisection takes it as a failed probe (the gain's side of the boundary is unknown there)
        verdict = (f"modified reference out of reach ({run.ik_failures} cycles)"
                   if run.ik_failures else instability(run.series)) or (
            "" if holds_contact(run.series) else "not in contact at the end")
        probes.append((value, verdict))
        return not verdict

    start = time.monotonic()
    try:
        good, bad = bisect(stable, float(entry["low"]), float(entry["high"]),
                           iterations=int(entry.get("iterations", 5)),
                           increasing=entry.get("increasing", True))
        outcome = {"stable": good, "unstable": bad, "note": ""}
    except ValueError as exc:
        outcome = {"stable": float("nan"), "unstable": float("nan"), "note": str(exc)}
    return {"law": entry.get("law", parameter.split(".")[0]), "gain": entry["gain"],
            "period": period, **outcome, "probes": probes,
            "predicted": predicted(entry, period, params),
            "wall_time": time.monotonic() - start}


def on_surface_start(params, force=0.0) -> list:
    """Joint angles with the tip pressed into the wall by ``force`` / k_SE where the task's path
    begins, in the task's orientation (the IK branch of the default start)."""
    from puma_force_control.geometry import CONTACT_STIFFNESS
    model, _, task = inprocess.task_of(params)
    start = task.sample(0.0)
    offset = float(params["trajectory"].get("surface_offset", 0.0))
    normal = task.force(0.0) / max(float((task.force(0.0) ** 2).sum()) ** 0.5, 1e-9)
    depth = force / CONTACT_STIFFNESS - offset
    q = model.ik(start.position + depth * normal, start.rotation, model.initial_joint_positions)
    return [float(v) for v in q]


def wall_pose(params, start_force=0.0):
    """(model, q, normal) of the stability runs' start (``on_surface_start``), the normal along
    the task's desired force; None where the task has no force direction."""
    model, _, task = inprocess.task_of(params)
    force = task.force(0.0)
    if not float((force ** 2).sum()) > 0.0:
        return None
    return model, on_surface_start(params, start_force), force


def predicted(entry, period, params, k_se=None, arm=None) -> tuple:
    """(value, how) of the entry's predicted critical gain (``stability.critical_gain``: the
    exact sampled-data eigenvalues of the contact loop, the whole arm linearised where the
    bisection starts), or (nan, why there is none). ``k_se`` defaults to the scenario's k_SE
    (sensor and environment in series), ``arm`` to ``wall_pose`` of the entry's start force."""
    from puma_force_control import geometry, stability
    if entry["gain"] not in stability.PREDICTED_GAINS:
        return float("nan"), entry.get("no_prediction", "no prediction")
    if arm is None:
        arm = wall_pose(params, float(entry.get("start_force", 0.0)))
    if k_se is None:
        sim = params["puma_sim"]
        k_se = stability.series_stiffness(
            float(sim.get("sensor_stiffness", geometry.SENSOR_STIFFNESS)),
            float(sim.get("environment_stiffness", geometry.ENVIRONMENT_STIFFNESS)))
    value, how = stability.critical_gain(entry["gain"], params["force_controller"], period,
                                         k_se, arm=arm)
    return (value, how) if how else (float("nan"), entry.get("no_prediction", "no prediction"))


def run_stability(config: dict, jobs: int, robot=None) -> list:
    if robot:
        config = {**config, "entries": [{**e, "robot": robot} for e in config.get("entries", [])]}
    cells = stability_cells(config)
    if not cells:
        return []
    started = time.monotonic()
    duration = float(config.get("duration", 2.5))
    from puma_force_control.tools.engine import sigterm_as_interrupt, stop_workers
    with sigterm_as_interrupt(), ProcessPoolExecutor(max_workers=jobs) as pool:
        try:
            rows = list(pool.map(measure_limit, cells, [duration] * len(cells)))
        except BaseException:   # Ctrl-C, SIGTERM: the bisections in flight stop too
            stop_workers(pool)
            raise
    print(f"stability: {len(cells)} bisections ({sum(len(r['probes']) for r in rows)} runs) in "
          f"{time.monotonic() - started:.1f} s", flush=True)
    return rows


# -- entry point -------------------------------------------------------------------------------

def default_jobs():
    # one run per core: a lockstep run waits on DDS much of the time, so two runs on 2 cores
    # finish the reproduce campaign 1.4x sooner than one (docs/benchmarks.md, figure 5)
    return os.cpu_count() or 1


def domain_base_default():
    """The user's exported ROS_DOMAIN_ID, else DOMAIN_BASE: the campaign's workers use it and
    the ones after it."""
    exported = os.environ.get("ROS_DOMAIN_ID", "").strip()
    return int(exported) if exported.isdigit() else DOMAIN_BASE


def make_engine(args):
    """The engine the arguments name; --engine ray with --address and no --jobs: one job per CPU
    of the cluster."""
    from puma_force_control.tools.engine import Engine, ray_init, ray_jobs
    base = args.domain_base if args.domain_base is not None else domain_base_default()
    run_engine = Engine(args.engine, args.jobs or default_jobs(), base, args.address)
    if args.engine == "ray" and args.address and not args.jobs:
        ray_init(run_engine)   # connected for the whole command; the runs reuse it
        run_engine.jobs = ray_jobs(run_engine.jobs)
    return run_engine


def _writable(out_dir: Path):
    """OSError naming ``-o`` if the output folder cannot be made or written."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / ".puma_experiment_write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise OSError(f"-o {out_dir}: cannot write there ({exc.strerror or exc})") from exc


def parse_args(argv=None):
    parser = argparse.ArgumentParser(
        prog="puma_experiment", description="Run scenarios through the real nodes and report.")
    parser.add_argument("target", help="a scenario file, 'reproduce' (thesis chapters 5-6), "
                                       "'demo' or 'map' (a stability map of SCENARIO)")
    parser.add_argument("--algorithm", help="a scenario's law (default: the scenario's)")
    parser.add_argument("--robot", help="the robot (puma560_thesis, xarm6, panda or a model "
                        "file; default: the scenarios')")
    parser.add_argument("--sweep", action="append", default=[], metavar="NODE:PARAM=V1,V2",
                        help="run the scenario once per value (one sweep)")
    parser.add_argument("--yes", action="store_true", help="run a sweep of more than "
                        f"{SWEEP_CONFIRM_RUNS} values without asking")
    parser.add_argument("-o", "--output", help="output folder (default output/<target>)")
    parser.add_argument("--jobs", type=int, default=None,
                        help="runs in parallel, each on its own ROS_DOMAIN_ID (default: one per core)")
    parser.add_argument("--only", nargs="+", metavar="GROUP", help="reproduce: only these groups")
    parser.add_argument("--backend", choices=BACKENDS, default=None,
                        help="nodes: the real nodes over DDS as three processes, recorded "
                             "(default; a map's: inprocess); composed: the same nodes in one "
                             "puma_container process (puma_launch --compose), recorded; "
                             "inprocess: the same core objects without ROS, the same "
                             "trajectories, no bags")
    parser.add_argument("--no-stability", action="store_true",
                        help="reproduce: skip the stability bisections")
    parser.add_argument("--from-bags", action="store_true",
                        help="do not run: recompute the report from the bags already in the output folder")
    parser.add_argument("--domain-base", type=int, default=None,
                        help=f"ROS_DOMAIN_ID of the first worker, the others follow (default: the "
                             f"exported ROS_DOMAIN_ID, else {DOMAIN_BASE}); give two campaigns on "
                             f"one machine different bases")
    from puma_force_control.tools import engine, stability_map
    engine.add_arguments(parser)
    stability_map.add_arguments(parser)
    return parser.parse_args(argv)


def main(argv=None) -> int:
    """puma_experiment; bad input, an unwritable folder, an unreachable Ray cluster and Ctrl-C
    end with one line, not a traceback."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print("puma_experiment: interrupted (Ctrl-C)", file=sys.stderr)
        return 130
    except (ValueError, OSError, yaml.YAMLError) as exc:
        print(f"puma_experiment: error: {exc}", file=sys.stderr)
        return 2


def estimated_time(runs, jobs: int, samples=5) -> float:
    """Rough wall time (s) of ``runs`` through the real nodes on ``jobs`` parallel jobs, from the
    sim time of a few of them (composing every run's file would take long for a big sweep)."""
    if not runs:
        return 0.0
    picked = runs[::max(1, len(runs) // samples)][:samples]
    sims = []
    for spec in picked:
        try:
            sims.append(_sim_duration(inprocess.merged(spec.params)))
        except (KeyError, ValueError, TypeError):   # the run refuses it itself, named
            sims.append(0.0)
    per_run = RUN_OVERHEAD + WALL_PER_SIM_SECOND * sum(sims) / len(sims)
    return per_run * len(runs) / max(1, jobs)


def confirm_sweep(runs, jobs: int, yes: bool, backend="nodes"):
    """Prints the run count and the estimated time; ValueError above SWEEP_CONFIRM_RUNS without
    ``yes``."""
    estimate = estimated_time(runs, jobs) if backend in NODE_BACKENDS else None
    print(f"{len(runs)} runs" + (f", about {estimate / 60:.0f} min with {jobs} job(s)"
                                 if estimate is not None else ""), flush=True)
    if len(runs) > SWEEP_CONFIRM_RUNS and not yes:
        raise ValueError(f"the sweep has {len(runs)} runs (more than {SWEEP_CONFIRM_RUNS}): "
                         "add --yes to run them all")


def _connected_engine(args):
    try:
        return make_engine(args)
    except (ConnectionError, RuntimeError, TimeoutError) as exc:
        where = f" --address {args.address}" if getattr(args, "address", None) else ""
        raise OSError(f"--engine {args.engine}{where}: cannot connect "
                      f"({exc.__class__.__name__}: {str(exc).splitlines()[0] if str(exc) else ''})"
                      ) from exc


def _main(argv=None) -> int:
    from puma_force_control.tools.report import write_report

    args = parse_args(argv)
    if args.target == "map":
        from puma_force_control.tools import stability_map
        return stability_map.main(args, argv)
    args.backend = args.backend or "nodes"
    out_dir = Path(args.output or Path("output") / Path(args.target).stem)
    _writable(out_dir)
    run_engine = _connected_engine(args)
    jobs = run_engine.jobs
    started = time.monotonic()
    if args.target in ("reproduce", "demo"):
        name = "experiments/reproduce.yaml" if args.target == "reproduce" else "experiments/demo.yaml"
        campaign = load_campaign(name, args.robot)
        if args.only:
            unknown = set(args.only) - {g.name for g in campaign.groups}
            if unknown:
                print(f"puma_experiment: no group {', '.join(sorted(unknown))}", file=sys.stderr)
                return 2
            campaign.groups = [g for g in campaign.groups if g.name in args.only]
        title = ("Reproducing Dede (2003), chapters 5 and 6" if args.target == "reproduce"
                 else "Demo: admittance control on the circle")
        if args.robot:
            title += f", on the {args.robot}"
    else:
        params = load_scenario(args.target, args.algorithm, args.robot)
        name = Path(args.target).stem + (f"_{args.algorithm}" if args.algorithm else "")
        if len(args.sweep) > 1:
            print("puma_experiment: one --sweep at a time", file=sys.stderr)
            return 2
        if args.sweep:
            node, parameter, values = parse_sweep(args.sweep[0])
            runs = sweep_runs(name, params, node, parameter, values)
            confirm_sweep(runs, jobs, args.yes, args.backend)
        else:
            runs = [RunSpec(name, name, params)]
        campaign = Campaign([Group(name, name, runs, drawn_path=True)])
        title = f"Experiment {name}"
    base = args.domain_base if args.domain_base is not None else domain_base_default()
    if args.backend in NODE_BACKENDS and not args.from_bags:
        print(f"ROS domains {base}..{base + jobs - 1}, loopback only", flush=True)
    results, runs_time = run_all(campaign.groups, out_dir, jobs, base, args.from_bags,
                                 args.backend, run_engine, args.resume)
    stability_rows = [] if args.no_stability or args.only else run_stability(
        campaign.stability, jobs, campaign.robot)
    command = "puma_experiment " + " ".join(argv if argv is not None else sys.argv[1:])
    claims = write_report(campaign, out_dir, title, command, stability_rows,
                          {"runs": runs_time, "total": time.monotonic() - started,
                           "jobs": jobs, "backend": args.backend})
    failed = [r for r in results if r.error]
    print(f"report: {out_dir / 'report.md'}  figures: {out_dir / 'figures'}"
          + (f"  bags: {out_dir / 'runs'}" if args.backend in NODE_BACKENDS else ""))
    if claims:
        print(f"claims: {claim_summary(claims)}")
    print(f"total wall time {time.monotonic() - started:.0f} s")
    if failed:
        print(f"{len(failed)} run(s) failed:", *(f"  {r.spec.group}/{r.spec.label}: {r.error}" for r in failed),
              sep="\n", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
