"""The experiment report: report.md (setup, claims, groups with figures and metrics, stability
limits, thesis setup against ours), metrics.csv and figures/ (ROS-free)."""
import csv
import math
import multiprocessing
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from puma_force_control import paths, plots
from puma_force_control.analysis import SET_POINT_METRICS
from puma_force_control.control import ALGORITHMS
from puma_force_control.control.base import INNER_LOOP_GAINS, THESIS
from puma_force_control.tools import inprocess
from puma_force_control.tools.claims import (
    CHECK,
    CONTRADICTED,
    NOT_REPRODUCED,
    evaluate_claims,
)
from puma_force_control.tools.claims import summary as claim_summary

METRIC_COLUMNS = [
    ("time_to_first_contact", "first contact (s)"), ("force_rmse", "force RMSE (N)"),
    ("overshoot_percent", "overshoot (%)"), ("settling_time", "settling 2 % (s)"),
    ("steady_state_mean", "steady mean (N)"), ("steady_state_std", "steady std (N)"),
    ("peak_impact_force", "impact peak (N)"), ("peak_corner_force", "corner peak (N)"),
    ("contact_losses", "contact losses"), ("path_rmse", "path RMSE (m)"), ("diverged", "diverged"),
    ("backoffs", "back-offs"),
]
COMPARED = ("time_to_first_contact", "force_rmse", "overshoot_percent", "peak_corner_force",
            "contact_losses", "path_rmse")


def _fmt(value, digits=3):
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "-" if math.isnan(value) else f"{value:.{digits}g}"
    return str(value)


FORCE_RESOLUTION = 1e-3  # N: forces in the tables are rounded to it (a real wrist F/T resolves
#                          ~1e-2 N; a std of 4e-16 N is the float noise of a constant reading)
NA_NOTE = ("n/a: the law has no force set-point (stiffness, impedance, first-order impedance: "
           "their compliance equilibrium is F = 0, analysis.NO_FORCE_SET_POINT), so the metrics "
           "against F_D (force RMSE, overshoot, settling, steady error) do not apply.")


def _metric(metrics: dict, key):
    """A metric of RunMetrics.as_dict() for a table: n/a for the ones against F_D of a law
    without a force set-point (analysis.NO_FORCE_SET_POINT); the steady std rounded to
    FORCE_RESOLUTION."""
    if key in SET_POINT_METRICS and not metrics.get("force_set_point", True):
        return "n/a"
    value = metrics[key]
    if key == "steady_state_std" and isinstance(value, float) and math.isfinite(value):
        value = round(value / FORCE_RESOLUTION) * FORCE_RESOLUTION
        return "0" if value == 0.0 else _fmt(value)
    return _fmt(value)


def _count(n, noun):
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _slug(text):
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in text)


def _origin(origin, note):
    label = "thesis" if origin == THESIS else "added here"
    return f"**{label}**: {note}" if note else f"**{label}**"


def write_figures(group, fig_dir: Path) -> list:
    ok = [(r.spec.label, r.series) for r in group.results if r.series is not None]
    if not ok:
        return []
    figures = [fig_dir / f"{group.name}_positions.png", fig_dir / f"{group.name}_force.png"]
    plots.plot_positions(ok, figures[0], group.title)
    plots.plot_forces(ok, figures[1], group.title, axes_to_plot=group.force_axes)
    if group.compare:
        figures.append(fig_dir / f"{group.name}_comparison.png")
        plots.plot_comparison(ok, figures[-1], group.title)
    if group.drawn_path:
        discontinuous = len(group.force_axes) > 1
        for label, series in ok:
            drawn = fig_dir / f"{group.name}_{_slug(label)}_drawn.png"
            plots.plot_drawn_path(series, drawn, f"{group.title}: {label}",
                                  discontinuous=discontinuous)
            figures.append(drawn)
        followed = fig_dir / f"{group.name}_path_followed.png"
        plots.plot_path_followed(ok, followed, f"{group.title}: path followed",
                                 discontinuous=discontinuous)
        figures.append(followed)
    return figures


_FIGURE_GROUPS = ()   # the groups a forked figure worker draws: inherited by fork, not pickled


def _group_figures(index, fig_dir):
    return write_figures(_FIGURE_GROUPS[index], fig_dir)


def write_all_figures(groups, fig_dir: Path, jobs=1) -> list:
    """``write_figures`` of each group (a list per group), drawn on ``jobs`` forked processes:
    drawn one by one they took 30 s of the in-process campaign's 264 s. Fork (the groups' series
    are inherited, not pickled) only where it is safe: not beside a running Ray driver."""
    global _FIGURE_GROUPS
    ray = sys.modules.get("ray")
    if (jobs <= 1 or len(groups) < 2 or "fork" not in multiprocessing.get_all_start_methods()
            or (ray is not None and ray.is_initialized())):
        return [write_figures(group, fig_dir) for group in groups]
    _FIGURE_GROUPS = tuple(groups)
    try:
        with ProcessPoolExecutor(min(jobs, len(groups)),
                                 mp_context=multiprocessing.get_context("fork")) as pool:
            return list(pool.map(_group_figures, range(len(groups)), [fig_dir] * len(groups)))
    finally:
        _FIGURE_GROUPS = ()


def setup_section(campaign) -> list:
    if not campaign.setup:
        return []
    params = inprocess.load_params(campaign.setup_scenario) if campaign.setup_scenario else {}
    lines = ["## The setup: the thesis' where it says, ours where it is silent", "",
             f"Values as in `{campaign.setup_scenario}` (every scenario of the campaign shares "
             "them unless its group says otherwise); each labelled **thesis** (its words) or "
             "**added here** (why).", "", "| setting | value | origin |", "|---|---|---|"]
    for row in campaign.setup:
        node, _, name = row["parameter"].partition(":")
        value = (params.get(node) or {}).get(name, row.get("value", "(default)"))
        lines.append(f"| `{row['parameter']}` | {_fmt(value)} | "
                     f"{_origin(row['origin'], row.get('note', ''))} |")
    lines += ["", "The laws' gains (config/controller_<law>.yaml is generated from these):", "",
              "| gain | default | origin |", "|---|---|---|"]
    for key, spec in INNER_LOOP_GAINS.items():
        lines.append(f"| `inner_loop.{key}` | {_fmt(spec.default)} | "
                     f"{_origin(spec.origin, spec.note)} |")
    for name, law in ALGORITHMS.items():
        for key, spec in law.GAINS.items():
            default = list(spec.default) if spec.per_axis else spec.default
            lines.append(f"| `{name}.{key}` | {_fmt(default)} | {_origin(spec.origin, spec.note)} |")
    if campaign.variants:
        lines += ["", "Variants (our choices, run beside the thesis setup where they differ):", ""]
        for name, variant in campaign.variants.items():
            lines.append(f"- `{name}`: {variant.get('description', '')} Overrides: "
                         + "; ".join(f"{node}: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in
                                                             values.items())
                                     for node, values in variant["overrides"].items()))
    return lines + [""]


def claims_section(claims) -> list:
    if not claims:
        return []
    lines = ["## Claims of the thesis, checked from the data", "",
             f"{claim_summary(claims)}. Each states the thesis' words, the criterion and the "
             "numbers. **REPRODUCED**: our runs show it; **NOT REPRODUCED**: they do not, with "
             "the measured reason; **CONTRADICTED**: the statement is wrong under the thesis' own "
             "model, with the evidence; **CHECK**: holds by construction or tests our code "
             "against its own formula (not a reproduction). A run where the controller's "
             "max_contact_force back-off fired is not the law's own response: the claims it "
             "feeds name it.", "",
             "| # | claim | verdict | evidence |", "|---|---|---|---|"]
    for c in claims:
        why = ""
        if c.reason:
            why = (f" **What it checks:** {c.reason}." if c.verdict == CHECK else
                   f" **Why:** {c.reason}." if c.verdict == CONTRADICTED else
                   f" **Why not:** {c.reason}." if c.verdict == NOT_REPRODUCED else "")
        flag = (f" **Back-off fired** (max_contact_force) in: {', '.join(c.backoffs)}."
                if c.backoffs else "")
        lines.append(f"| {c.number} | {c.text} | **{c.verdict}** | {c.evidence}.{why}{flag} |")
    return lines + [""]


def group_section(group, fig_dir, rows, figures=None) -> list:
    """The group's report section; ``figures``: its figures drawn already (else drawn here)."""
    lines = [f"## {group.title}", "", f"Group `{group.name}`"
             + (f", variant `{group.variant}`" if group.variant else "") + "."
             + (f" {group.note}" if group.note else ""), ""]
    for figure in write_figures(group, fig_dir) if figures is None else figures:
        lines += [f"![{figure.stem}](figures/{figure.name})", ""]
    lines += ["| run | " + " | ".join(label for _, label in METRIC_COLUMNS) + " |",
              "|" + "---|" * (len(METRIC_COLUMNS) + 1)]
    for r in group.results:
        if r.metrics is None:
            lines.append(f"| {r.spec.label} | failed: {r.error} |")
            rows.append({"group": group.name, "run": r.spec.label, "error": r.error})
            continue
        m = r.metrics.as_dict()
        # a run where the max_contact_force back-off fired is not the law's own response
        flag = f" **(back-off fired {m['backoffs']}x)**" if m.get("backoffs") else ""
        # through the nodes puma_sim's own force guard (hold, back off) may step in: the
        # in-process backend has no such guard, so this run is not the law's response alone
        if r.details.get("force_bound"):
            flag += f" **(the sim's force guard: {r.details['force_bound']})**"
        lines.append(f"| {r.spec.label}{flag} | " + " | ".join(_metric(m, k) for k, _ in
                                                               METRIC_COLUMNS) + " |")
        rows.append({"group": group.name, "run": r.spec.label,
                     "wall_time_s": round(r.wall_time, 2), **m})
    if any(r.metrics is not None and not r.metrics.as_dict().get("force_set_point", True)
           for r in group.results):
        lines += ["", NA_NOTE]
    return lines + [""]


def stability_section(rows, fig_dir) -> list:
    if not rows:
        return []
    figure = fig_dir / "stability_limits.png"
    plots.plot_stability(rows, figure)
    lines = ["## Stability limits: predicted and measured", "",
             "Each measured limit is a bisection on the gain (in-process runs of the line task in "
             "the thesis setup, 2.5 s each, judged unstable on three contact losses after the "
             "impact or a sustained force swing: `analysis.instability`). The predictions are "
             "`puma_force_control.stability`'s: the exact sampled-data (zero-order hold) "
             "eigenvalues of the contact loop, the whole arm linearised at the bisection's start "
             "pose, each law's discrete update as coded; the critical gain is where the spectral "
             "radius crosses 1. The ratio is measured / predicted, the measured value taken as "
             "the geometric mean of the bracket; the target is 0.85-1.15 wherever the linear "
             "model applies (the column after it says where the model does not apply, and why).", "",
             f"![stability_limits](figures/{figure.name})", "",
             "| gain | control period (ms) | predicted | measured: stable at | unstable at | "
             "measured / predicted | where the linear model does not apply | probes |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        value, how = predicted_of(r)
        model, _, limits = how.partition("; ")
        predicted = _fmt(value) if not math.isnan(value) else model
        ratio = limit_ratio(r)
        probes = ", ".join(f"{_fmt(v)}{_mark(verdict)}" for v, verdict in r["probes"])
        lines.append(f"| `{r['gain']}` | {r['period'] * 1e3:g} | {predicted} | "
                     f"{_fmt(r['stable'])} | {_fmt(r['unstable'])} | "
                     f"{'-' if math.isnan(ratio) else f'{ratio:.2f}'} | {limits or '-'} | "
                     f"{probes}{' ' + r['note'] if r['note'] else ''} |")
    return lines + ["", "Probes: x unstable (contact lost repeatedly, or the force swinging), r the "
                    "modified reference out of the arm's reach (the loop ran away, or the gain "
                    "pushes the reference beyond the workspace), - no contact at the end.", ""]


def predicted_of(row) -> tuple:
    """(value, how) of a stability row's prediction (rows of before the exact theory: their
    closed form)."""
    value, how = row.get("predicted", row.get("closed_form", (float("nan"), "")))
    return float(value), str(how)


def limit_ratio(row) -> float:
    """Measured / predicted critical gain, the measured one the geometric mean of the bracket
    (the bracket's end where only one exists); nan without both."""
    value = predicted_of(row)[0]
    ends = [v for v in (row["stable"], row["unstable"]) if not math.isnan(v)]
    if math.isnan(value) or not ends or value <= 0.0:
        return float("nan")
    return math.sqrt(ends[0] * ends[-1]) / value if len(ends) == 2 else ends[0] / value


def _mark(verdict):
    if not verdict:
        return ""
    if verdict.startswith("modified reference out of reach"):
        return " r"
    return " -" if verdict.startswith("not in contact") else " x"


def comparison_section(campaign) -> list:
    by_name = {g.name: g for g in campaign.groups}
    pairs = [(by_name[g.name[: -len("_" + g.variant)]], g) for g in campaign.groups
             if g.variant and g.name.endswith("_" + g.variant)
             and g.name[: -len("_" + g.variant)] in by_name]
    if not pairs:
        return []
    lines = ["## Thesis setup against ours", "",
             "The same runs with our choices where the thesis is silent or where we changed it "
             "(the variants above). Values: thesis setup / ours.", ""]
    for thesis, ours in pairs:
        lines += [f"### {thesis.title}", "",
                  "| run | " + " | ".join(dict(METRIC_COLUMNS)[k] for k in COMPARED) + " |",
                  "|" + "---|" * (len(COMPARED) + 1)]
        theirs = {r.spec.label: r for r in ours.results}
        for r in thesis.results:
            other = theirs.get(r.spec.label)
            if r.metrics is None or other is None or other.metrics is None:
                continue
            a, b = r.metrics.as_dict(), other.metrics.as_dict()
            lines.append(f"| {r.spec.label} | " + " | ".join(
                f"{_metric(a, k)} / {_metric(b, k)}" for k in COMPARED) + " |")
        lines.append("")
    return lines


def convergence_section() -> list:
    """The physics convergence study's tables (docs/convergence.md, made by
    ``python -m puma_force_control.tools.convergence``), which chose ``physics_substeps``."""
    study = paths.share_dir() / "docs" / "convergence.md"
    if not study.is_file():
        return ["## Physics convergence", "", "The convergence study (docs/convergence.md) is not "
                "installed here: `python -m puma_force_control.tools.convergence` makes it.", ""]
    body = study.read_text().splitlines()
    # its own title becomes a section of the report, its sections subsections
    return ["## Physics convergence: the substeps the results no longer depend on", ""] + [
        ("#" + line if line.startswith("## ") else line) for line in body[1:]] + [""]


def write_report(campaign, out_dir: Path, title: str, command: str, stability_rows=(),
                 timing=None):
    """report.md, metrics.csv and figures/ for the campaign's groups (results filled in)."""
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    timing = timing or {}
    runs = {g.name: {r.spec.label: r.series for r in g.results if r.series is not None}
            for g in campaign.groups}
    claims = evaluate_claims(runs)
    n_runs = len({r.spec.key for g in campaign.groups for r in g.results})
    backend = timing.get("backend", "nodes")
    recorded = ("in lockstep mode, each run recorded to a rosbag2 (MCAP) bag, the figures and "
                "metrics computed from the bags")
    how = {"nodes": "the real nodes (puma_sim, force_controller, trajectory as three processes) "
                    + recorded,
           "composed": "the real nodes (puma_sim, force_controller, trajectory composed in one "
                       "puma_container process, puma_launch --compose) " + recorded,
           }.get(backend, "the nodes' core objects in one process (tools.inprocess, the nodes' "
                          "trajectories exactly in lockstep), without bags")
    lines = [f"# {title}", "",
             f"Made by `{command}` on {time.strftime('%Y-%m-%d %H:%M %Z')}: "
             f"{_count(n_runs, 'run')} through {how}."]
    if "total" in timing:
        rest = "stability bisections and figures" if stability_rows else "figures"
        jobs = timing.get("jobs", 1)
        parallel = "one job" if jobs == 1 else f"{jobs} parallel jobs"
        lines[-1] += (f" Wall time on this machine: {timing['total']:.0f} s in all "
                      f"({timing.get('runs', 0):.0f} s of runs, {parallel}; the rest {rest}).")
        unique = {r.spec.key: r for g in campaign.groups for r in g.results}.values()
        resumed = [r for r in unique if r.details.get("resumed")]
        if resumed:   # --resume: those runs' time is not in this invocation's
            own = sum(r.wall_time for r in resumed)
            lines[-1] += (f" {_count(len(resumed), 'run')} of these came from an earlier "
                          f"invocation (results.jsonl, --resume), not run in this one: their own "
                          f"wall times add up to {own:.0f} s ({own / jobs:.0f} s on {parallel}).")
    lines += [""]
    lines += setup_section(campaign)
    lines += convergence_section()
    lines += claims_section(claims)
    rows = []
    figures = write_all_figures(campaign.groups, fig_dir, timing.get("jobs", 1))
    for group, drawn in zip(campaign.groups, figures):
        lines += group_section(group, fig_dir, rows, drawn)
    lines += stability_section(stability_rows, fig_dir)
    lines += comparison_section(campaign)
    (out_dir / "report.md").write_text("\n".join(lines))
    with open(out_dir / "metrics.csv", "w", newline="", encoding="utf-8") as f:
        keys = ["group", "run", "wall_time_s", "error"] + [k for k, _ in METRIC_COLUMNS] + \
            ["max_force", "force_set_point"]
        writer = csv.DictWriter(f, fieldnames=keys, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return claims
