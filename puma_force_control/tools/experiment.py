"""puma_experiment: run scenarios through the real nodes, record them, and report.

    puma_experiment SCENARIO.yaml [--sweep NODE:PARAM=V1,V2,...] [-o OUT] [--jobs N]
    puma_experiment reproduce [-o OUT] [--jobs N] [--only GROUP ...]
    puma_experiment demo [-o OUT]

Each run is a ``puma_launch SCENARIO --record BAG`` in lockstep mode on its own ROS_DOMAIN_ID; the
metrics and figures are computed from the recorded bag alone. OUT gets ``report.md``,
``metrics.csv``, ``figures/`` and ``runs/<group>/<run>/`` (params, log, bag).
"""
import argparse
import copy
import queue
import csv
import math
import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from puma_force_control import plots
from puma_force_control.analysis import compute_metrics
from puma_force_control.paths import config_file
from puma_force_control.tools.claims import evaluate_claims
from puma_force_control.tools.run_data import load_run
from puma_force_control.trajectory import TaskParameters, task_from_parameters

DOMAIN_BASE = 102          # experiment domains start above the test suite's (1..90)
# lockstep state 0 waits for the controller, the trajectory node and the recorder (puma_launch
# --record names it recorder; it announces itself once it records every topic of puma_sim), so
# the bag holds every step from t = 0
RECORDED_START = {"lockstep_wait_for": ["force_controller", "trajectory", "recorder"]}
RUN_TIMEOUT = 180.0        # s of wall time for one run


@dataclass
class RunSpec:
    group: str
    label: str
    params: dict                       # the full ros2 params file content
    directory: Path = None


@dataclass
class RunResult:
    spec: RunSpec
    exit_code: int
    wall_time: float
    series: object = None
    metrics: object = None
    error: str = ""


@dataclass
class Group:
    name: str
    title: str
    runs: list
    compare: bool = False
    drawn_path: bool = False
    force_axes: tuple = (0,)
    results: list = field(default_factory=list)


def load_scenario(name) -> dict:
    with open(config_file(name), encoding="utf-8") as f:
        return yaml.safe_load(f)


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


def sweep_runs(group_name, params, node, parameter, values):
    return [RunSpec(group_name, f"{parameter}={v}", with_overrides(params, {node: {parameter: v}}))
            for v in values]


def campaign_groups(path) -> list:
    """Groups of a campaign file (config/experiments/*.yaml)."""
    with open(config_file(path), encoding="utf-8") as f:
        raw = yaml.safe_load(f)
    groups = []
    for g in raw["groups"]:
        runs = []
        if "sweep" in g:
            s = g["sweep"]
            runs = sweep_runs(g["name"], load_scenario(g["scenario"]), s["node"], s["parameter"], s["values"])
        for label, overrides in (g.get("runs") or {}).items():
            runs.append(RunSpec(g["name"], label, with_overrides(load_scenario(g["scenario"]), overrides)))
        for label, scenario in (g.get("runs_from_scenarios") or {}).items():
            runs.append(RunSpec(g["name"], label, load_scenario(scenario)))
        groups.append(Group(g["name"], g.get("title", g["name"]), runs, bool(g.get("compare")),
                            bool(g.get("drawn_path")), tuple(g.get("force_axes", (0,)))))
    return groups


def task_timeline(params: dict):
    """(path_start, path_end, switch_time or None) of a scenario's trajectory section."""
    section = (params.get("trajectory") or {}).get("ros__parameters", {})
    fields = TaskParameters.__dataclass_fields__
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in section.items() if k in fields}
    task_params = TaskParameters(**values)
    task = task_from_parameters(task_params)
    switch = task_params.switch_time if task_params.task == "discontinuous_circle" else None
    return task.path_start_time, task.path_end_time, switch


def _launcher():
    candidate = Path(sys.executable).parent / "puma_launch"
    return [str(candidate)] if candidate.exists() else [sys.executable, "-m", "puma_force_control.tools.launch"]


def execute(spec: RunSpec, domain_id: int) -> RunResult:
    """One run through the real nodes: params file -> puma_launch --record -> metrics."""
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
        code = subprocess.run(
            _launcher() + [str(params_file), "--record", str(bag), "--timeout", str(RUN_TIMEOUT)],
            env=env, stdout=log, stderr=subprocess.STDOUT).returncode
    result = RunResult(spec, code, time.monotonic() - start)
    if code != 0:
        result.error = f"puma_launch exited {code} (see {spec.directory / 'launch.log'})"
        return result
    return analyze(spec, result)


def analyze(spec: RunSpec, result: RunResult = None) -> RunResult:
    """Metrics of a recorded run, from its bag alone."""
    result = result or RunResult(spec, 0, 0.0)
    try:
        path_start, path_end, switch = task_timeline(spec.params)
        result.series = load_run(spec.directory / "bag", path_start, path_end, switch,
                                 labels={"run": spec.label})
        result.metrics = compute_metrics(result.series)
    except Exception as exc:  # a broken run is reported, the campaign goes on
        result.error = f"analysis failed: {exc}"
    return result


def run_all(groups, out_dir: Path, jobs: int, domain_base: int = DOMAIN_BASE, from_bags=False):
    specs = [spec for g in groups for spec in g.runs]
    for spec in specs:
        spec.directory = out_dir / "runs" / spec.group / _slug(spec.label)
    total, done = len(specs), [0]
    started = time.monotonic()
    domains = queue.Queue()  # one ROS domain per worker: concurrent runs never share one
    for k in range(jobs):
        domains.put(domain_base + k)

    def work(index_spec):
        index, spec = index_spec
        if from_bags:
            result = analyze(spec)
        else:
            domain = domains.get()
            try:
                result = execute(spec, domain)
            finally:
                domains.put(domain)
        done[0] += 1
        status = "ok" if not result.error else result.error
        print(f"[{done[0]:>3}/{total}] {spec.group} / {spec.label}: {result.wall_time:.1f} s, {status}",
              flush=True)
        return result

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        results = list(pool.map(work, enumerate(specs)))
    by_spec = {id(r.spec): r for r in results}
    for g in groups:
        g.results = [by_spec[id(spec)] for spec in g.runs]
    print(f"{total} runs in {time.monotonic() - started:.1f} s with {jobs} parallel job(s)", flush=True)
    return results


def _slug(text):
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in text)


def _fmt(value, digits=3):
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.{digits}g}"
    return str(value)


METRIC_COLUMNS = [
    ("time_to_first_contact", "first contact (s)"), ("force_rmse", "force RMSE (N)"),
    ("overshoot_percent", "overshoot (%)"), ("settling_time", "settling 2 % (s)"),
    ("steady_state_mean", "steady mean (N)"), ("steady_state_std", "steady std (N)"),
    ("peak_impact_force", "impact peak (N)"), ("peak_corner_force", "corner peak (N)"),
    ("contact_losses", "contact losses"), ("path_rmse", "path RMSE (m)"), ("diverged", "diverged"),
]


def write_figures(group: Group, fig_dir: Path) -> list:
    ok = [(r.spec.label, r.series) for r in group.results if r.series is not None]
    if not ok:
        return []
    figures = []
    pos = fig_dir / f"{group.name}_positions.png"
    plots.plot_positions(ok, pos, group.title)
    force = fig_dir / f"{group.name}_force.png"
    plots.plot_forces(ok, force, group.title, axes_to_plot=group.force_axes)
    figures += [pos, force]
    if group.compare:
        cmp = fig_dir / f"{group.name}_comparison.png"
        plots.plot_comparison(ok, cmp, group.title)
        figures.append(cmp)
    if group.drawn_path:
        for label, series in ok:
            drawn = fig_dir / f"{group.name}_{_slug(label)}_drawn.png"
            plots.plot_drawn_path(series, drawn, f"{group.title}: {label}",
                                  discontinuous=len(group.force_axes) > 1)
            figures.append(drawn)
    return figures


def write_report(groups, out_dir: Path, title: str, command: str):
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    lines = [f"# {title}", "", f"Made by `{command}` on {time.strftime('%Y-%m-%d %H:%M %Z')}.",
             "Every run is the real nodes (puma_sim, force_controller, trajectory) in lockstep mode, "
             "recorded to a rosbag2 (MCAP) bag; the figures and metrics are computed from the bags.",
             ""]
    rows = []
    for group in groups:
        lines += [f"## {group.title}", "", f"Group `{group.name}`.", ""]
        for figure in write_figures(group, fig_dir):
            lines += [f"![{figure.stem}](figures/{figure.name})", ""]
        header = "| run | " + " | ".join(label for _, label in METRIC_COLUMNS) + " |"
        lines += [header, "|" + "---|" * (len(METRIC_COLUMNS) + 1)]
        for r in group.results:
            if r.metrics is None:
                lines.append(f"| {r.spec.label} | failed: {r.error} |")
                rows.append({"group": group.name, "run": r.spec.label, "error": r.error})
                continue
            m = r.metrics.as_dict()
            lines.append(f"| {r.spec.label} | " + " | ".join(_fmt(m[k]) for k, _ in METRIC_COLUMNS) + " |")
            rows.append({"group": group.name, "run": r.spec.label, "wall_time_s": round(r.wall_time, 2), **m})
        lines.append("")
    claims = evaluate_claims({g.name: g for g in groups})
    if claims:
        lines += ["## Claims of the thesis, checked from the data", "",
                  "| # | claim | result | evidence |", "|---|---|---|---|"]
        for claim in claims:
            lines.append(f"| {claim.number} | {claim.text} | **{'PASS' if claim.passed else 'FAIL'}** | "
                         f"{claim.evidence} |")
        lines.append("")
    (out_dir / "report.md").write_text("\n".join(lines))
    with open(out_dir / "metrics.csv", "w", newline="", encoding="utf-8") as f:
        keys = ["group", "run", "wall_time_s", "error"] + [k for k, _ in METRIC_COLUMNS] + ["max_force"]
        writer = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return claims


def default_jobs():
    # one run per core: a lockstep run waits on DDS much of the time, so two runs on 2 cores
    # finish the reproduce campaign 1.4x sooner than one (docs/benchmarks.md, figure 5)
    return os.cpu_count() or 1


def parse_args(argv=None):
    parser = argparse.ArgumentParser(
        prog="puma_experiment", description="Run scenarios through the real nodes and report.")
    parser.add_argument("target", help="a scenario file, 'reproduce' (thesis chapter 5) or 'demo'")
    parser.add_argument("--sweep", action="append", default=[], metavar="NODE:PARAM=V1,V2",
                        help="run the scenario once per value (one sweep)")
    parser.add_argument("-o", "--output", help="output folder (default output/<target>)")
    parser.add_argument("--jobs", type=int, default=None,
                        help="runs in parallel, each on its own ROS_DOMAIN_ID (default: one per core)")
    parser.add_argument("--only", nargs="+", metavar="GROUP", help="reproduce: only these groups")
    parser.add_argument("--from-bags", action="store_true",
                        help="do not run: recompute the report from the bags already in the output folder")
    parser.add_argument("--domain-base", type=int, default=DOMAIN_BASE,
                        help=f"ROS_DOMAIN_ID of the first worker, the others follow (default "
                             f"{DOMAIN_BASE}); give two campaigns on one machine different bases")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    jobs = args.jobs or default_jobs()
    if args.target == "reproduce":
        groups = campaign_groups("experiments/reproduce.yaml")
        if args.only:
            groups = [g for g in groups if g.name in args.only]
        title = "Reproducing Dede (2003), chapter 5"
    elif args.target == "demo":
        groups = campaign_groups("experiments/demo.yaml")
        title = "Demo: admittance control on the circle"
    else:
        params = load_scenario(args.target)
        name = Path(args.target).stem
        if len(args.sweep) > 1:
            print("puma_experiment: one --sweep at a time", file=sys.stderr)
            return 2
        if args.sweep:
            node, parameter, values = parse_sweep(args.sweep[0])
            runs = sweep_runs(name, params, node, parameter, values)
        else:
            runs = [RunSpec(name, name, params)]
        groups = [Group(name, name, runs, drawn_path=True)]
        title = f"Experiment {name}"
    out_dir = Path(args.output or Path("output") / Path(args.target).stem)
    out_dir.mkdir(parents=True, exist_ok=True)
    results = run_all(groups, out_dir, jobs, args.domain_base, args.from_bags)
    claims = write_report(groups, out_dir, title, "puma_experiment " + " ".join(argv or sys.argv[1:]))
    failed = [r for r in results if r.error]
    print(f"report: {out_dir / 'report.md'}  figures: {out_dir / 'figures'}  bags: {out_dir / 'runs'}")
    if claims:
        print(f"claims: {sum(c.passed for c in claims)} of {len(claims)} hold in this simulation")
    if failed:
        print(f"{len(failed)} run(s) failed:", *(f"  {r.spec.group}/{r.spec.label}: {r.error}" for r in failed),
              sep="\n", file=sys.stderr)
        return 1
    return 0
