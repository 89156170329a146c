"""The physics convergence study: how many PyBullet substeps per step the results need.

PyBullet integrates with semi-implicit Euler. Under a torque held for a control period T its
position moves by T^2 u / m (N + 1) / (2 N) over N substeps instead of T^2 u / (2 m), so the
sampled loop's response inside a period, and with it every stability boundary of the force laws,
depends on N until N is large enough. This study measures, at the thesis' control period, for
N, 2N, 4N, ... substeps (``puma_sim`` ``physics_substeps``):

* the stability boundaries of the campaign's ``stability`` entries (stiffness K_F, admittance k_p
  and k_i, impedance M, hybrid k_i), bisected in-process as the campaign does (the arm starting
  at rest on the wall), with more iterations, so that the bracket is narrower than the 5 % asked;
* the steady contact force of every thesis law on the line.

The default ``physics_substeps`` is the smallest N whose boundaries move less than 5 % and whose
steady forces move less than 1 % at 2N (issue 18's rule). The output is ``convergence.md`` (the
tables and the choice) and ``convergence.json``.

    python -m puma_force_control.tools.convergence -o docs/convergence
"""
import argparse
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import yaml

from puma_force_control import paths
from puma_force_control.analysis import compute_metrics
from puma_force_control.tools import inprocess
from puma_force_control.tools.experiment import measure_limit

BOUNDARY_TOLERANCE = 0.05   # relative move of a boundary from N to 2N (issue 18)
FORCE_TOLERANCE = 0.01      # relative move of a steady force from N to 2N (issue 18)
SUBSTEPS = (1, 2, 4, 8, 16, 32)
LAWS = ("stiffness", "impedance", "admittance", "hybrid", "hybrid_impedance", "explicit_force",
        "implicit_force")


def boundary_tasks(stability: dict, period, substeps, iterations) -> list:
    return [({**entry, "iterations": iterations, "puma_sim": {"physics_substeps": n}}, period)
            for n in substeps for entry in stability["entries"]]


def steady_force(task) -> dict:
    law, n, period = task
    params = inprocess.load_params("scenarios/line.yaml", law)
    run = inprocess.run_scenario(params, {"puma_sim": {"control_period": period,
                                                       "physics_substeps": n}})
    metrics = compute_metrics(run.series)
    return {"law": law, "substeps": n, "steady_force": metrics.steady_state_mean,
            "steady_std": metrics.steady_state_std, "contact_losses": metrics.contact_losses,
            "divergences": run.divergences}


def _boundary(row) -> float:
    """The bracket's geometric middle (nan where the bisection found no bracket)."""
    return math.sqrt(row["stable"] * row["unstable"])


def _move(a, b) -> float:
    return abs(b / a - 1.0) if a and math.isfinite(a) and math.isfinite(b) else math.nan


def choose(boundaries: dict, forces: dict, substeps) -> tuple:
    """(N, per-N reasons): the smallest N whose every boundary and steady force moves less than
    the tolerances at 2N; None if no studied N qualifies."""
    reasons = {}
    for n, n2 in zip(substeps, substeps[1:]):
        # a boundary the bisection could not bracket (nan) is listed, not counted as a move
        worst_b = max((m for b in boundaries.values() if math.isfinite(m := _move(b[n], b[n2]))),
                      default=0.0)
        worst_f = max((m for f in forces.values() if math.isfinite(m := _move(f[n], f[n2]))),
                      default=0.0)
        ok = worst_b < BOUNDARY_TOLERANCE and worst_f < FORCE_TOLERANCE
        reasons[n] = (worst_b, worst_f, ok)
    for n in substeps[:-1]:
        if reasons[n][2]:
            return n, reasons
    return None, reasons


def _pct(x) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:.1f} %"


def write_report(out: Path, period, substeps, rows, force_rows, choice, reasons, wall_time,
                 iterations, load="not recorded"):
    boundaries, brackets = {}, {}
    for row in rows:
        key = (row["law"], row["gain"])
        boundaries.setdefault(key, {})[row["substeps"]] = _boundary(row)
        brackets.setdefault(key, {})[row["substeps"]] = (row["stable"], row["unstable"])
    forces = {}
    for row in force_rows:
        forces.setdefault(row["law"], {})[row["substeps"]] = row["steady_force"]
    lines = [
        "# Physics convergence study", "",
        f"Control period T = {period * 1e3:g} ms (the thesis setup), the line task, in-process "
        f"(`python -m puma_force_control.tools.convergence`), {len(rows) and len(rows[0]['probes'])} "
        f"probes a bisection ({iterations} iterations in log space), {wall_time / 60:.1f} min "
        f"(load average {load}).",
        "N is `puma_sim`'s `physics_substeps`, PyBullet steps per 1 ms step: the physics step is "
        "T / N. Rule (issue 18): the default is the smallest N whose stability boundaries move "
        f"less than {BOUNDARY_TOLERANCE:.0%} and whose steady forces move less than "
        f"{FORCE_TOLERANCE:.0%} at 2N.", "",
        "## Stability boundaries (the bracket's geometric middle; in brackets: last stable, "
        "first unstable)", "",
        "| law | gain | " + " | ".join(f"N = {n}" for n in substeps) + " |",
        "|---|---|" + "---|" * len(substeps)]
    notes = {(row["law"], row["gain"], row["substeps"]): row.get("note", "") for row in rows}
    for (law, gain), by_n in boundaries.items():
        cells = [f"{by_n[n]:.4g} ({brackets[(law, gain)][n][0]:.3g}, "
                 f"{brackets[(law, gain)][n][1]:.3g})" if math.isfinite(by_n[n]) else
                 f"no bracket: {notes[(law, gain, n)] or 'n/a'}" for n in substeps]
        lines.append(f"| {law} | {gain} | " + " | ".join(cells) + " |")
    lines += ["", "Move from N to 2N:", "",
              "| law | gain | " + " | ".join(f"{a} -> {b}" for a, b in zip(substeps, substeps[1:]))
              + " |", "|---|---|" + "---|" * (len(substeps) - 1)]
    for (law, gain), by_n in boundaries.items():
        lines.append(f"| {law} | {gain} | " + " | ".join(
            _pct(_move(by_n[a], by_n[b])) for a, b in zip(substeps, substeps[1:])) + " |")
    lines += ["", "## Steady contact force on the line (N)", "",
              "| law | " + " | ".join(f"N = {n}" for n in substeps) + " | largest move N -> 2N "
              "after the chosen N |", "|---|" + "---|" * (len(substeps) + 1)]
    for law, by_n in forces.items():
        tail = [_move(by_n[a], by_n[b]) for a, b in zip(substeps, substeps[1:])
                if choice is not None and a >= choice]
        lines.append(f"| {law} | " + " | ".join(f"{by_n[n]:.4f}" for n in substeps)
                     + f" | {_pct(max(tail, default=math.nan))} |")
    lines += ["", "## The choice", "",
              "| N | largest boundary move at 2N | largest steady-force move at 2N | meets the rule |",
              "|---|---|---|---|"]
    for n, (wb, wf, ok) in reasons.items():
        lines.append(f"| {n} | {_pct(wb)} | {_pct(wf)} | {'yes' if ok else 'no'} |")
    lines += ["", (f"**Default: `physics_substeps: {choice}`** (physics step "
                   f"{period / choice * 1e6:.0f} us at T = {period * 1e3:g} ms)." if choice else
                   "**No studied N meets the rule**: extend the study.")]
    out.mkdir(parents=True, exist_ok=True)
    (out / "convergence.md").write_text("\n".join(lines) + "\n")
    (out / "convergence.json").write_text(json.dumps(
        {"period": period, "substeps": list(substeps), "boundaries": rows, "forces": force_rows,
         "choice": choice, "wall_time": wall_time, "iterations": iterations, "load": load},
        indent=1, default=float))


def report(out: Path, period, substeps, rows, force_rows, wall_time, iterations, load):
    """Choose N from the rows and write convergence.md and .json; returns the choice."""
    boundaries, forces = {}, {}
    for row in rows:
        boundaries.setdefault((row["law"], row["gain"]), {})[row["substeps"]] = _boundary(row)
    for row in force_rows:
        forces.setdefault(row["law"], {})[row["substeps"]] = row["steady_force"]
    choice, reasons = choose(boundaries, forces, substeps)
    write_report(out, period, substeps, rows, force_rows, choice, reasons, wall_time, iterations,
                 load)
    return choice


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", default="output/convergence")
    parser.add_argument("--substeps", default=",".join(map(str, SUBSTEPS)),
                        help="N values, comma-separated, each twice the one before")
    parser.add_argument("--period", type=float, default=0.001, help="control period (s)")
    parser.add_argument("--iterations", type=int, default=8, help="bisection iterations")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--laws", default=",".join(LAWS))
    parser.add_argument("--rewrite", action="store_true",
                        help="rewrite convergence.md from the output's convergence.json (no runs)")
    args = parser.parse_args(argv)
    substeps = tuple(int(v) for v in args.substeps.split(","))
    campaign = yaml.safe_load(paths.config_file("experiments/reproduce.yaml").read_text())
    if args.rewrite:
        data = json.loads((Path(args.output) / "convergence.json").read_text())
        choice = report(Path(args.output), data["period"], tuple(data["substeps"]),
                        data["boundaries"], data["forces"], data.get("wall_time", math.nan),
                        data.get("iterations", args.iterations), data.get("load", "not recorded"))
        print(f"choice: physics_substeps {choice}; {Path(args.output) / 'convergence.md'}")
        return 0
    started = time.monotonic()
    load_start = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    tasks = boundary_tasks(campaign["stability"], args.period, substeps, args.iterations)
    force_tasks = [(law, n, args.period) for n in substeps for law in args.laws.split(",")]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        # the dearest (largest N) first, so that the pool's last runs are short
        futures = [pool.submit(measure_limit, cell) for cell in reversed(tasks)]
        force_futures = [pool.submit(steady_force, t) for t in reversed(force_tasks)]
        rows = []
        for cell, future in zip(reversed(tasks), futures):
            row = future.result()
            row["substeps"] = cell[0]["puma_sim"]["physics_substeps"]
            rows.append(row)
            print(f"N={row['substeps']:>3} {row['gain']}: stable {row['stable']:.4g}, unstable "
                  f"{row['unstable']:.4g} ({row['wall_time']:.0f} s)", flush=True)
        force_rows = []
        for future in force_futures:
            force_rows.append(future.result())
            print(f"N={force_rows[-1]['substeps']:>3} {force_rows[-1]['law']}: steady "
                  f"{force_rows[-1]['steady_force']:.4f} N", flush=True)
    rows.sort(key=lambda r: (r["gain"], r["substeps"]))
    force_rows.sort(key=lambda r: (LAWS.index(r["law"]) if r["law"] in LAWS else 99,
                                   r["substeps"]))
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    choice = report(Path(args.output), args.period, substeps, rows, force_rows,
                    time.monotonic() - started, args.iterations, f"{load_start} -> {load}")
    print(f"choice: physics_substeps {choice}; {Path(args.output) / 'convergence.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
