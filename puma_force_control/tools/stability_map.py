"""Stability maps: a scenario run once per cell of a 1-D or 2-D parameter grid, each cell judged.

    puma_experiment map scenarios/line.yaml --algorithm stiffness \\
        --grid force_controller:stiffness.k_f=0.001:0.1:16:log \\
        --grid puma_sim:control_period=0.001:0.004:4 -o output/map_kf

``--grid NODE:PARAM=LO:HI:N[:log]`` is one axis (N values from LO to HI, evenly or, with
``log``, geometrically spaced); the first is the map's x, the second its y. Each cell is one run
(default backend inprocess) of the scenario with the axes' values set, cut to ``--duration`` s
(the trajectory's duration; default DEFAULT_DURATION, or the path's end if later) and, with
``--start wall`` (default), started at rest on the wall where the path begins, pressed in by the
desired force over the cell's own contact stiffness: the contact loop's stability rather than the
approach's, as the campaign's stability bisections (experiment.measure_limit) judge it.

Each cell is classified (``classify``): **diverged** (the modified reference left the arm's reach,
the physics diverged and was reset, or the force went non-finite or above 1e4 N), **bouncing**
(bounded but not stable: repeated contact losses after the impact, a sustained force oscillation,
or the tip off the wall at the end; ``analysis.instability`` and ``holds_contact``), **stable**,
**no contact** (never touched) or **failed** (the run raised). Where one axis is a gain with a
predicted limit (``stability.critical_gain``, the exact sampled-data eigenvalues of the contact
loop, the whole arm linearised where the law's F_D presses the task's path start: stiffness K_F,
admittance k_p and k_i, hybrid k_p and k_i, impedance M) the predicted boundary is drawn over the
map, as a function of the other axis (the period, the contact stiffness k_SE of sensor and
environment, wn, the law's other gains all enter it).

Output: OUT/map.md (figures, the boundary predicted against measured, the grid of classes and of
the metric), OUT/map.csv (one row per cell), OUT/figures/map_class.png and map_<metric>.png,
OUT/results.jsonl (``--resume`` goes on from it). The grid, the classification and the report
are plain functions (no ROS); ``main`` is the shell.
"""
import csv
import math
import sys
import time
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from puma_force_control import analysis, stability
from puma_force_control.analysis import RunMetrics
from puma_force_control.tools import inprocess

NODES = inprocess.NODES
STABLE, BOUNCING, DIVERGED, NO_CONTACT, FAILED = ("stable", "bouncing", "diverged", "no contact",
                                                  "failed")
CLASSES = (STABLE, BOUNCING, DIVERGED, NO_CONTACT, FAILED)
CODES = {STABLE: "S", BOUNCING: "B", DIVERGED: "D", NO_CONTACT: "-", FAILED: "F"}
COLOURS = {STABLE: "#4daf4a", BOUNCING: "#ff7f00", DIVERGED: "#e41a1c", NO_CONTACT: "#bdbdbd",
           FAILED: "#404040"}
DEFAULT_DURATION = 2.5    # s: 0.35 s of CPU a cell in-process, the full line 2.4x that
DEFAULT_METRIC = "steady_error_percent"
# a cell's own figures, beside RunMetrics' fields
DETAILS = ("steady_error_percent", "bounces", "ik_failures", "divergences")
METRICS = tuple(f.name for f in fields(RunMetrics)) + DETAILS
GRID_FORMAT = "NODE:PARAM=LO:HI:N[:log]"
BOUNDARY_POINTS = 200


@dataclass(frozen=True)
class GridAxis:
    node: str
    parameter: str
    values: tuple
    log: bool = False

    @property
    def name(self) -> str:
        return f"{self.node}:{self.parameter}"

    def edges(self) -> np.ndarray:
        """Cell edges (for a heatmap): midpoints between values, geometric on a log axis."""
        v = np.log(self.values) if self.log else np.asarray(self.values, float)
        mid = (v[1:] + v[:-1]) / 2.0
        out = np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])
        return np.exp(out) if self.log else out

    def dense(self, n=BOUNDARY_POINTS) -> np.ndarray:
        lo, hi = self.edges()[[0, -1]]
        return np.geomspace(lo, hi, n) if self.log else np.linspace(lo, hi, n)


def parse_grid(text: str, known: dict = None) -> GridAxis:
    """'force_controller:stiffness.k_f=0.001:0.1:16:log' -> GridAxis. ``known``: {node: names}
    of the declared parameters, to refuse a misspelt one. ValueError with the reason."""
    def bad(why):
        return ValueError(f"--grid {text!r}: {why} (expected {GRID_FORMAT})")
    target, sep, spec = text.partition("=")
    node, colon, parameter = target.strip().partition(":")
    if not sep or not colon or not parameter.strip():
        raise bad("no NODE:PARAM=")
    node, parameter = node.strip(), parameter.strip()
    if node not in NODES:
        raise bad(f"unknown node {node!r}, one of {', '.join(NODES)}")
    if known is not None and parameter not in known.get(node, ()):
        raise bad(f"{node} has no parameter {parameter!r}")
    parts = [p.strip() for p in spec.split(":")]
    if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] not in ("log", "lin")):
        raise bad("the range is LO:HI:N, optionally :log")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise bad(f"LO and HI must be numbers, got {parts[0]!r} and {parts[1]!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
        raise bad(f"bad range {parts[0]}..{parts[1]}: LO must be below HI")
    try:
        n = int(parts[2])
    except ValueError:
        n = 0
    if n < 2 or str(n) != parts[2]:
        raise bad(f"N must be an integer >= 2, got {parts[2]!r}")
    log = len(parts) == 4 and parts[3] == "log"
    if log and lo <= 0.0:
        raise bad(f"a log grid needs LO > 0, got {parts[0]}")
    values = np.geomspace(lo, hi, n) if log else np.linspace(lo, hi, n)
    return GridAxis(node, parameter, tuple(float(f"{v:.12g}") for v in values), log)


def declared_parameters():
    """{node: parameter names} the nodes declare (their ParameterSpecs)."""
    from puma_force_control.scenario import STANDARD_PARAMETERS, node_specs
    return {node: {spec.name for spec in specs} | set(STANDARD_PARAMETERS)
            for node, specs in node_specs().items()}


def check_axes(axes, flat: dict):
    """Refuse, before any run, values the nodes would refuse that a grid easily produces: a
    control period that is not a whole number of physics steps, a gain outside its law's range
    (or the inner loop's)."""
    from puma_force_control.control import ALGORITHMS
    from puma_force_control.control.base import INNER_LOOP_GAINS
    from puma_sim.world import steps_per_control
    rate = float(flat["puma_sim"].get("rate_hz", 1000.0))
    gains = {f"{law}.{key}": spec for law, cls in ALGORITHMS.items()
             for key, spec in cls.GAINS.items() if not spec.per_axis}
    gains.update({f"inner_loop.{key}": spec for key, spec in INNER_LOOP_GAINS.items()})
    for axis in axes:
        for value in axis.values:
            if axis.name == "puma_sim:control_period":
                steps_per_control(value, rate)   # ValueError with the reason
            spec = gains.get(axis.parameter) if axis.node == "force_controller" else None
            reason = spec.check(value) if spec is not None else None
            if reason:
                raise ValueError(f"--grid {axis.name}: {reason}")


# -- cells ---------------------------------------------------------------------------------------

def cell_indices(axes) -> list:
    """(i, j) of every cell, x fastest; j = 0 on a 1-D map."""
    ny = len(axes[1].values) if len(axes) > 1 else 1
    return [(i, j) for j in range(ny) for i in range(len(axes[0].values))]


def cell_overrides(axes, index) -> dict:
    out = {}
    for axis, k in zip(axes, index):
        out.setdefault(axis.node, {})[axis.parameter] = axis.values[k]
    return out


def contact_stiffness(sim: dict) -> float:
    from puma_force_control import geometry
    return stability.series_stiffness(
        float(sim.get("sensor_stiffness", geometry.SENSOR_STIFFNESS)),
        float(sim.get("environment_stiffness", geometry.ENVIRONMENT_STIFFNESS)))


def control_period(sim: dict) -> float:
    return float(sim.get("control_period", 0.0)) or 1.0 / float(sim.get("rate_hz", 1000.0))


def wall_start(flat: dict, force=None) -> list:
    """experiment.on_surface_start for a cell: pressed in by ``force`` (default the task's
    desired force) over the cell's own k_SE."""
    from puma_force_control.geometry import CONTACT_STIFFNESS
    from puma_force_control.tools.experiment import on_surface_start
    if force is None:
        force = float(inprocess.task_parameters(flat["trajectory"]).desired_force)
    # on_surface_start divides by the default k_SE
    return on_surface_start(flat, force * CONTACT_STIFFNESS / contact_stiffness(flat["puma_sim"]))


def map_specs(raw: dict, axes, duration: float, start="wall", start_force=None, group="map"):
    """One RunSpec per cell (``cell_indices`` order) of the params file ``raw``: the axes' values,
    the trajectory cut at ``duration`` s, the start on the wall (``start="wall"``)."""
    from puma_force_control.tools.experiment import RunSpec, with_overrides
    starts, specs = {}, []
    for index in cell_indices(axes):
        overrides = cell_overrides(axes, index)
        overrides.setdefault("trajectory", {})["duration"] = float(duration)
        # the simulator past the task's end: the launcher stops the nodes on done
        overrides.setdefault("puma_sim", {})["duration"] = float(duration) + 1.0
        params = with_overrides(raw, overrides)
        if start == "wall":
            flat = inprocess.merged(params)
            key = (contact_stiffness(flat["puma_sim"]), repr(sorted(flat["trajectory"].items())),
                   inprocess.robot_of(flat))
            if key not in starts:
                starts[key] = wall_start(flat, start_force)
            params = with_overrides(params, {"puma_sim": {"initial_joint_positions": starts[key]}})
        label = " ".join([",".join(f"{k:02d}" for k in index[:len(axes)])] +
                         [f"{a.parameter}={a.values[k]:.4g}" for a, k in zip(axes, index)])
        specs.append(RunSpec(group, label, params))
    return specs


# -- classification ------------------------------------------------------------------------------

def classify(series, ik_failures=0, divergences=0, error="") -> tuple:
    """(class, reason) of one run (CLASSES; the module's docstring says what each means)."""
    if error:
        return FAILED, error
    if ik_failures:
        return DIVERGED, f"modified reference out of reach ({ik_failures} cycles)"
    if divergences:
        return DIVERGED, f"the physics diverged ({divergences} resets)"
    verdict = analysis.instability(series)
    if verdict == "diverged":
        return DIVERGED, "the force went non-finite or above 1e4 N"
    if not analysis.contact_episodes(series):
        return NO_CONTACT, "never touched the wall"
    flights = len(analysis.bounces(series))
    if verdict:
        return BOUNCING, verdict + (f", {flights} bounce(s)" if flights else "")
    if not analysis.holds_contact(series):
        return BOUNCING, f"off the wall at the end ({flights} bounce(s))"
    return STABLE, ""


def cell_details(result) -> dict:
    """A finished cell's class and figures (written to results.jsonl, so a map resumes)."""
    series = result.series
    if series is None:
        return {"class": FAILED, "reason": result.error or "no series", "bounces": 0,
                "steady_error_percent": float("nan"), "ik_failures": 0, "divergences": 0}
    ik, div = (int(series.extra.get(k, 0)) for k in ("ik_failures", "divergences"))
    cls, reason = classify(series, ik, div, result.error)
    desired = float(np.linalg.norm(series.desired_force[-1]))
    steady = result.metrics.steady_state_mean if result.metrics is not None else float("nan")
    error = 100.0 * abs(steady - desired) / desired if desired > 0 else float("nan")
    return {"class": cls, "reason": reason, "bounces": len(analysis.bounces(series)),
            "steady_error_percent": float(error), "ik_failures": ik, "divergences": div}


def metric_value(result, name) -> float:
    if name in result.details:
        return float(result.details[name])
    if result.metrics is None:
        return float("nan")
    return float(result.metrics.as_dict()[name])


# -- predicted boundary --------------------------------------------------------------------------

def critical_value(gain: str, flat: dict, arm=None, guess=None) -> tuple:
    """(value, how) of ``gain``'s predicted critical value in the flat params ``flat`` (``arm``:
    the linearisation pose, ``experiment.wall_pose``, computed when not given; ``guess``: a
    neighbour's value, ``stability.critical_value``)."""
    from puma_force_control.tools.experiment import wall_pose
    law = stability.PREDICTED_GAINS.get(gain, ("",))[0]
    if flat["force_controller"].get("algorithm") != law:
        return float("nan"), ""
    if arm is None:
        arm = wall_pose(flat, _press(flat))
    return stability.critical_gain(gain, flat["force_controller"],
                                   control_period(flat["puma_sim"]),
                                   contact_stiffness(flat["puma_sim"]), arm=arm, guess=guess)


def _press(flat) -> float:
    """The force the linearisation pose presses the wall with: the task's |F_D|."""
    _, _, task = inprocess.task_of(flat)
    return float(np.linalg.norm(task.force(0.0)))


def boundaries(raw: dict, axes) -> list:
    """The predicted boundary for each axis that is a gain with a prediction: dicts of ``gain``
    (its axis index), ``how``, and points ``x``, ``y`` in the map's coordinates (``y`` None on a
    1-D map), the other axis swept densely (the arm linearised once, at the base scenario's
    pose)."""
    from puma_force_control.tools.experiment import wall_pose, with_overrides
    out = []
    for k, axis in enumerate(axes):
        if axis.node != "force_controller" or axis.parameter not in stability.PREDICTED_GAINS:
            continue
        base = inprocess.merged(raw)
        arm = wall_pose(base, _press(base))
        if len(axes) == 1:
            value, how = critical_value(axis.parameter, base, arm)
            if how:
                out.append({"gain": k, "how": how, "x": np.array([value]), "y": None})
            continue
        other = axes[1 - k]
        along = other.dense()
        values, how = [], ""
        for v in along:
            flat = inprocess.merged(with_overrides(raw, {other.node: {other.parameter: float(v)}}))
            value, how = critical_value(axis.parameter, flat, arm,
                                        values[-1] if values else None)
            values.append(value)
        if how:
            values = np.array(values)
            xy = (values, along) if k == 0 else (along, values)
            out.append({"gain": k, "how": how, "x": xy[0], "y": xy[1]})
    return out


def measured_boundary(axes, classes: dict, k: int) -> list:
    """Along axis ``k`` (a gain, stable at its low end), for each value of the other axis: (other
    value, last stable value before the first non-stable one, first non-stable value, its
    class); nan where there is none. ``classes``: {(i, j): class}."""
    rows = []
    others = range(len(axes[1 - k].values)) if len(axes) > 1 else [0]
    for o in others:
        last, first, cls = float("nan"), float("nan"), ""
        for g, value in enumerate(axes[k].values):
            c = classes[(g, o) if k == 0 else (o, g)]
            if c == STABLE:
                last = value
            else:
                first, cls = value, c
                break
        rows.append((axes[1 - k].values[o] if len(axes) > 1 else float("nan"), last, first, cls))
    return rows


# -- report --------------------------------------------------------------------------------------

def _fmt(value):
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.3g}"
    return str(value)


def grid_of(axes, cells: dict) -> np.ndarray:
    """{(i, j): value} -> (ny, nx) array (rows: y)."""
    nx, ny = len(axes[0].values), len(axes[1].values) if len(axes) > 1 else 1
    return np.array([[cells[(i, j)] for i in range(nx)] for j in range(ny)], dtype=object)


def write_map(out_dir: Path, scenario: str, axes, results, metric: str, command: str,
              info: dict, raw: dict) -> dict:
    """map.md, map.csv and figures/ of a finished map; returns {class: count}."""
    from puma_force_control import plots
    out_dir = Path(out_dir)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    indices = cell_indices(axes)
    by_index = dict(zip(indices, results))
    classes = {ix: r.details.get("class", FAILED) for ix, r in by_index.items()}
    values = {ix: metric_value(r, metric) for ix, r in by_index.items()}
    counts = {c: sum(1 for v in classes.values() if v == c) for c in CLASSES}
    curves = boundaries(raw, axes)
    labels = [_axis_label(a) for a in axes]
    class_fig, metric_fig = fig_dir / "map_class.png", fig_dir / f"map_{metric}.png"
    title = f"{Path(scenario).stem}: {info['duration']:g} s cells"
    plots.plot_map(axes, grid_of(axes, classes), class_fig, title, labels, curves,
                   categories=[(c, COLOURS[c]) for c in CLASSES if counts[c]])
    plots.plot_map(axes, grid_of(axes, values).astype(float), metric_fig,
                   f"{title}: {metric}", labels, curves, colorbar=metric)
    with open(out_dir / "map.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow([a.name for a in axes] + ["class", "reason"] + list(METRICS)
                        + ["wall_time_s", "error"])
        for ix in indices:
            r = by_index[ix]
            writer.writerow([a.values[k] for a, k in zip(axes, ix)]
                            + [classes[ix], r.details.get("reason", "")]
                            + [metric_value(r, m) for m in METRICS]
                            + [round(r.wall_time, 3), r.error])
    lines = [f"# Stability map: `{scenario}`", "",
             f"Made by `{command}` on {time.strftime('%Y-%m-%d %H:%M %Z')}: {len(indices)} cells "
             f"({' x '.join(str(len(a.values)) for a in axes)}), backend {info['backend']}, engine "
             f"{info['engine']}, {info['jobs']} job(s); {info['runs']} run here in "
             f"{info['seconds']:.0f} s ({info['resumed']} taken from results.jsonl).", "",
             f"Each cell: the scenario with the axes' values, cut to {info['duration']:g} s of sim "
             "time (the trajectory's duration), "
             + ("started at rest on the wall where the path begins, pressed in by "
                f"{info['start_force']} over the cell's own contact stiffness."
                if info["start"] == "wall" else "started as the scenario starts (approach included).")
             + " Classes: **stable**; **bouncing** (repeated contact losses after the impact, a "
             "sustained force swing, or off the wall at the end); **diverged** (the modified "
             "reference out of the arm's reach, a physics divergence, or the force non-finite or "
             "above 1e4 N); **no contact**; **failed** (the run raised).", "",
             "Axes: " + "; ".join(f"x = `{axes[0].name}`" if k == 0 else f"y = `{a.name}`"
                                  for k, a in enumerate(axes))
             + ". Counts: " + ", ".join(f"{c} {n}" for c, n in counts.items() if n) + ".", "",
             f"![classes](figures/{class_fig.name})", "", f"![{metric}](figures/{metric_fig.name})",
             ""]
    lines += _boundary_section(axes, curves, classes)
    lines += _grid_table("Classes (S stable, B bouncing, D diverged, - no contact, F failed)",
                         axes, {ix: CODES[c] for ix, c in classes.items()})
    lines += _grid_table(f"`{metric}`", axes, {ix: _fmt(v) for ix, v in values.items()})
    (out_dir / "map.md").write_text("\n".join(lines))
    return counts


def _axis_label(axis) -> str:
    return f"{axis.name}" + (" (log)" if axis.log else "")


def _boundary_section(axes, curves, classes) -> list:
    lines = ["## Predicted boundary against measured", ""]
    if not curves:
        names = ", ".join(f"`{g}`" for g in stability.PREDICTED_GAINS)
        return lines + [f"No prediction for these axes (there is one for {names}, each on its "
                        "own law's scenario; `puma_force_control.stability`).", ""]
    for curve in curves:
        k = curve["gain"]
        gain = axes[k]
        lines += [f"`{gain.parameter}`, predicted: {curve['how']} (`stability.critical_gain`), "
                  "drawn as the black line; measured: the last stable cell before the first "
                  "unstable one along it.", ""]
        if len(axes) == 1:
            lines += [f"Predicted {_fmt(float(curve['x'][0]))}.", ""]
        other = axes[1 - k].parameter if len(axes) > 1 else ""
        lines += [f"| {other} | predicted | last stable | first not stable |", "|---|---|---|---|"]
        dense_other = curve["y"] if k == 0 else curve["x"]
        dense_gain = curve["x"] if k == 0 else curve["y"]
        for o, last, first, cls in measured_boundary(axes, classes, k):
            predicted = (float(curve["x"][0]) if len(axes) == 1 else
                         float(np.interp(o, dense_other, dense_gain)))
            lines.append(f"| {_fmt(o)} | {_fmt(predicted)} | {_fmt(last)} | "
                         f"{_fmt(first)}{' (' + cls + ')' if cls else ''} |")
        lines.append("")
    return lines


def _grid_table(title, axes, cells: dict) -> list:
    x = axes[0]
    lines = [f"## {title}", "", f"Rows: {axes[1].parameter if len(axes) > 1 else '-'}; "
             f"columns: {x.parameter}.", "",
             "| | " + " | ".join(_fmt(v) for v in x.values) + " |",
             "|---|" + "---|" * len(x.values)]
    ys = axes[1].values if len(axes) > 1 else [float("nan")]
    for j, y in enumerate(ys):
        lines.append(f"| {_fmt(y)} | " + " | ".join(str(cells[(i, j)])
                                                   for i in range(len(x.values))) + " |")
    return lines + [""]


# -- shell ---------------------------------------------------------------------------------------

def add_arguments(parser):
    """map's arguments on puma_experiment's parser."""
    parser.add_argument("scenario", nargs="?", help="map: the scenario file")
    parser.add_argument("--grid", action="append", default=[], metavar=GRID_FORMAT,
                        help="map: one axis (twice: x then y), N values from LO to HI (log: "
                             "geometric)")
    parser.add_argument("--metric", default=DEFAULT_METRIC, choices=METRICS,
                        help=f"map: the figure drawn beside the classes (default {DEFAULT_METRIC})")
    parser.add_argument("--duration", type=float, default=None,
                        help=f"map: seconds of sim time per cell (the trajectory's duration; "
                             f"default {DEFAULT_DURATION}, or the path's end if later)")
    parser.add_argument("--start", choices=("wall", "scenario"), default="wall",
                        help="map: cells start at rest on the wall where the path begins "
                             "(default), or as the scenario starts")
    parser.add_argument("--start-force", type=float, default=None,
                        help="map, --start wall: the force pressing the tip in at the start "
                             "(default the desired force)")


def default_duration(raw: dict) -> float:
    from puma_force_control.tools.experiment import task_timeline
    _, path_end, _, end = task_timeline(raw)
    return min(end, max(DEFAULT_DURATION, path_end))


def main(args, argv=None) -> int:
    from puma_force_control.tools.engine import run_specs
    from puma_force_control.tools.experiment import _slug, load_scenario, make_engine, task_timeline

    def refuse(why):
        print(f"puma_experiment map: {why}", file=sys.stderr)
        return 2
    if not args.scenario:
        return refuse("name the scenario: puma_experiment map SCENARIO --grid ...")
    if len(args.grid) not in (1, 2):
        return refuse(f"one or two --grid {GRID_FORMAT}")
    try:
        raw = load_scenario(args.scenario, args.algorithm, args.robot)
        known = declared_parameters()
        axes = [parse_grid(g, known) for g in args.grid]
        if len(axes) == 2 and axes[0].name == axes[1].name:
            raise ValueError(f"--grid {axes[0].name} twice")
        check_axes(axes, inprocess.merged(raw))
        duration = args.duration if args.duration is not None else default_duration(raw)
        if duration <= 0.0:
            raise ValueError(f"--duration {duration}: must be > 0")
        specs = map_specs(raw, axes, duration, args.start, args.start_force)
        task_timeline(specs[0].params)   # a duration before the path's end is refused here
    except (ValueError, OSError) as exc:
        return refuse(str(exc))
    backend = args.backend or "inprocess"
    name = Path(args.scenario).stem + (f"_{args.algorithm}" if args.algorithm else "")
    out_dir = Path(args.output or Path("output") / f"map_{name}")
    for spec in specs:
        spec.directory = out_dir / "runs" / spec.group / _slug(spec.label)
    engine = make_engine(args)
    started = time.monotonic()
    print(f"map of {args.scenario}: {len(specs)} cells of {duration:g} s, backend {backend}, "
          f"engine {engine.kind}, {engine.jobs} job(s)", flush=True)
    try:
        results, seconds = run_specs(specs, out_dir, engine, backend, resume=args.resume,
                                     annotate=cell_details, save_series=False, keep_series=False)
    except KeyboardInterrupt:
        return 130
    resumed = sum(1 for r in results if r.details.get("resumed"))
    flat = inprocess.merged(raw)
    force = args.start_force if args.start_force is not None else \
        inprocess.task_parameters(flat["trajectory"]).desired_force
    info = {"backend": backend, "engine": engine.kind, "jobs": engine.jobs,
            "duration": duration, "start": args.start, "start_force": f"{force:g} N",
            "seconds": seconds, "runs": len(results) - resumed, "resumed": resumed}
    command = "puma_experiment " + " ".join(argv if argv is not None else sys.argv[1:])
    counts = write_map(out_dir, args.scenario, axes, results, args.metric, command, info, raw)
    print(f"map: {out_dir / 'map.md'}  ({', '.join(f'{c} {n}' for c, n in counts.items() if n)}; "
          f"{time.monotonic() - started:.0f} s)", flush=True)
    return 1 if counts[FAILED] else 0
