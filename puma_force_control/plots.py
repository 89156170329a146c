"""Figures in the thesis' style (chapter 5): positions and forces against time, the path drawn on
the surface with a line width that grows with the contact force (figs. 5.13, 5.28, 5.43, 5.59),
coloured by it on a scale. The desired force and its settling band (analysis.SETTLING_BAND) are
drawn only for laws with a force set-point (analysis.has_force_set_point)."""
import matplotlib

matplotlib.use("Agg")  # files only: no display on the machines this runs on

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from puma_force_control.analysis import SETTLING_BAND, has_force_set_point  # noqa: E402
from puma_force_control.geometry import TaskPlacement  # noqa: E402

AXIS_LABELS = ("u1", "u2", "u3")


def _legend(ax, n):
    if n > 1:
        ax.legend(fontsize=8, loc="best")


def _set_point_run(runs):
    """The first run whose law tracks F_D (its desired force is drawn), or None."""
    return next((run for _, run in runs if has_force_set_point(run)), None)


def placement_of(run) -> TaskPlacement:
    """Where the run's surfaces were: its simulator's wall and seam (its robot's task placement
    unless the run set them), from the run's recorded parameters; the thesis' without them."""
    params = (run.labels or {}).get("parameters")
    if not params:
        return THESIS_PLACEMENT
    from puma_force_control.robots import load_robot
    from puma_force_control.tools.inprocess import node_configs, robot_of
    from puma_sim.config import placement
    robot = robot_of(params)
    if robot not in _MODELS:   # a report draws many runs of one robot
        _MODELS[robot] = load_robot(robot)
    return placement(node_configs(params, _MODELS[robot])[1]["puma_sim"])


_MODELS = {}


def plot_positions(runs, path, title):
    """Tip position along u1, u2, u3 against time, one curve per run; reference dashed."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for label, run in runs:
        for k, ax in enumerate(axes):
            ax.plot(run.t, run.tip[:, k], label=label, linewidth=1.2)
    first = runs[0][1]
    for k, ax in enumerate(axes):
        ax.plot(first.t, first.reference[:, k], "k--", linewidth=0.8, label="reference")
        ax.set_ylabel(f"tip along {AXIS_LABELS[k]} (m)")
        ax.grid(True, alpha=0.3)
    wall_x = placement_of(first).wall_x
    axes[0].axhline(wall_x, color="0.5", linewidth=0.8, linestyle=":",
                    label=f"wall (u1 = {wall_x:g} m)")
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title)
    _legend(axes[0], len(runs) + 2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_forces(runs, path, title, axes_to_plot=(0,)):
    """Contact force F (applied by the tool) along the given axes against time; the desired force
    and its settling band where a run's law has a force set-point."""
    fig, axes = plt.subplots(len(axes_to_plot), 1, figsize=(8, 3.2 * len(axes_to_plot)),
                             sharex=True, squeeze=False)
    reference = _set_point_run(runs)
    for row, k in enumerate(axes_to_plot):
        ax = axes[row, 0]
        for label, run in runs:
            ax.plot(run.t, run.force[:, k], label=label, linewidth=1.2)
        desired = reference.desired_force[:, k] if reference is not None else np.zeros(1)
        if np.any(desired != 0.0):
            ax.plot(reference.t, desired, "k--", linewidth=0.8, label="desired")
            band = SETTLING_BAND * np.abs(desired)
            # +-2 % of 15 N is 0.6 N tall on a 0-30 N axis: a fill alone is invisible there, so
            # its edges are drawn too, in a colour of their own
            ax.fill_between(reference.t, desired - band, desired + band, color="tab:green",
                            alpha=0.25, linewidth=0,
                            label=f"settling band (+-{SETTLING_BAND:.0%} of F_D)")
            for edge in (desired - band, desired + band):
                ax.plot(reference.t, edge, color="tab:green", linewidth=0.6, linestyle=":")
        ax.set_ylabel(f"force along {AXIS_LABELS[k]} (N)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("time (s)")
    _legend(axes[0, 0], len(runs) + (reference is not None))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


THESIS_PLACEMENT = TaskPlacement()


def surface_coordinates(tip, discontinuous, place=THESIS_PLACEMENT):
    """Coordinates in the (unfolded) surface: planar wall (u2, u3); the corner wall continues the
    horizontal coordinate past the seam by the distance from the seam along -u1."""
    horizontal = tip[:, 1].copy()
    if discontinuous:
        on_corner = tip[:, 1] >= place.seam_y - 1e-3
        horizontal[on_corner] = place.seam_y + (place.wall_x - tip[on_corner, 0])
    return horizontal, tip[:, 2]


def plot_drawn_path(run, path, title, discontinuous=False, max_width=6.0):
    """The path 'drawn' by the tip: width proportional to the contact force, only where in contact,
    and coloured by it (the colour bar is the scale)."""
    fig, ax = plt.subplots(figsize=(6.8, 6))
    place = placement_of(run)
    h, v = surface_coordinates(run.tip, discontinuous, place)
    h_ref, v_ref = surface_coordinates(run.reference, discontinuous, place)
    ax.plot(h_ref, v_ref, "k--", linewidth=0.6, label="reference")
    force = np.linalg.norm(run.force, axis=1)
    peak = max(float(np.nanmax(force)), 1e-9)
    points = np.column_stack([h, v]).reshape(-1, 1, 2)
    segments = np.concatenate([points[:-1], points[1:]], axis=1)
    widths = max_width * force[:-1] / peak
    drawn = LineCollection(segments, linewidths=widths, cmap="viridis",
                           norm=plt.Normalize(0.0, peak))
    drawn.set_array(force[:-1])
    ax.add_collection(drawn)
    fig.colorbar(drawn, ax=ax, fraction=0.046, pad=0.04, label="contact force |F| (N)")
    if discontinuous:
        ax.axvline(place.seam_y, color="0.5", linestyle=":", linewidth=0.8, label="seam")
    ax.set_xlabel("along the surface, u2 (m)" + (" / unfolded past the seam" if discontinuous else ""))
    ax.set_ylabel("u3 (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale()
    ax.set_title(f"{title}\n(line width ~ contact force, peak {peak:.1f} N)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_comparison(runs, path, title):
    """All algorithms on one task: force along the desired direction and tangential path error."""
    fig, (ax_f, ax_e) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for label, run in runs:
        f_d = run.desired_force
        norm = np.linalg.norm(f_d, axis=1)
        n = f_d / np.where(norm > 1e-9, norm, 1.0)[:, None]
        ax_f.plot(run.t, np.einsum("ij,ij->i", run.force, n), label=label, linewidth=1.1)
        error = run.tip - run.reference
        tangential = error - np.einsum("ij,ij->i", error, n)[:, None] * n
        ax_e.plot(run.t, 1000 * np.linalg.norm(tangential, axis=1), label=label, linewidth=1.1)
    reference = _set_point_run(runs)
    if reference is not None:
        ax_f.plot(reference.t, np.linalg.norm(reference.desired_force, axis=1), "k--",
                  linewidth=0.8, label="desired")
    ax_f.set_ylabel("force along the normal (N)")
    ax_e.set_ylabel("path error along the surface (mm)")
    ax_e.set_xlabel("time (s)")
    ax_f.set_title(title)
    for ax in (ax_f, ax_e):
        ax.grid(True, alpha=0.3)
    ax_f.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_path_followed(runs, path, title, discontinuous=False):
    """The path the tip followed on the surface against the reference, from t = 0 (fig. 5.12:
    at the start the misoriented tool first moves against the circle)."""
    fig, ax = plt.subplots(figsize=(6, 6))
    for label, run in runs:
        h, v = surface_coordinates(run.tip, discontinuous)
        ax.plot(h, v, label=label, linewidth=1.0)
        ax.plot(h[0], v[0], "o", markersize=3, color=ax.lines[-1].get_color())
    h_ref, v_ref = surface_coordinates(runs[0][1].reference, discontinuous)
    ax.plot(h_ref, v_ref, "k--", linewidth=0.8, label="reference")
    ax.plot(h_ref[0], v_ref[0], "ks", markersize=4)
    ax.set_xlabel("u2 (m)" + (" / unfolded past the seam" if discontinuous else ""))
    ax.set_ylabel("u3 (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title + "\n(dots: the tip at t = 0; square: the reference's start)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_stability(rows, path):
    """Critical gain against the control period: the prediction (line) and the measured
    bracket (bar from the last stable to the first unstable probe), one panel per gain."""
    gains = list(dict.fromkeys(r["gain"] for r in rows))
    fig, axes = plt.subplots(1, len(gains), figsize=(3.2 * len(gains), 3.4), squeeze=False)
    for ax, gain in zip(axes[0], gains):
        cells = [r for r in rows if r["gain"] == gain]
        periods = np.array([r["period"] * 1e3 for r in cells])
        predicted = np.array([r.get("predicted", r.get("closed_form", (np.nan,)))[0]
                              for r in cells], float)
        if np.isfinite(predicted).any():
            ax.plot(periods, predicted, "k--", marker="^", linewidth=0.9,
                    label="predicted (exact ZOH)")
        for period, r in zip(periods, cells):
            if np.isfinite(r["stable"]):
                ax.plot([period, period], [r["stable"], r["unstable"]], color="tab:red",
                        linewidth=4, solid_capstyle="butt")
        ax.plot([], [], color="tab:red", linewidth=4, label="measured")
        ax.set_yscale("log")
        ax.set_xlabel("control period (ms)")
        ax.set_title(gain, fontsize=9)
        ax.grid(True, alpha=0.3, which="both")
        ax.legend(fontsize=7)
    axes[0, 0].set_ylabel("critical gain")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_map(axes, grid, path, title, labels, curves=(), categories=None, colorbar=None):
    """A stability map (tools.stability_map) as a heatmap: ``grid`` (ny, nx) holds class names
    (``categories``: [(name, colour)], drawn in those colours) or numbers (a colour bar labelled
    ``colorbar``; a log scale where they span over two decades). ``axes``: the map's GridAxis
    (x, then y; one for a 1-D map, drawn as a strip); ``curves``: predicted boundaries (dicts
    with ``x`` and ``y``, ``y`` None for a vertical line), drawn in black."""
    from matplotlib.colors import ListedColormap, LogNorm
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    x_edges = axes[0].edges()
    y_edges = axes[1].edges() if len(axes) > 1 else np.array([0.0, 1.0])
    fig, ax = plt.subplots(figsize=(8, 6) if len(axes) > 1 else (8, 2.6))
    handles = []
    if categories:
        names = [name for name, _ in categories]
        codes = np.array([[names.index(v) if v in names else np.nan for v in row] for row in grid])
        ax.pcolormesh(x_edges, y_edges, codes, cmap=ListedColormap([c for _, c in categories]),
                      vmin=-0.5, vmax=len(names) - 0.5, edgecolors="white", linewidth=0.3)
        handles = [Patch(color=colour, label=name) for name, colour in categories]
    else:
        values = np.ma.masked_invalid(np.asarray(grid, float))
        finite = values.compressed()
        norm = (LogNorm(vmin=finite.min(), vmax=finite.max())
                if finite.size and finite.min() > 0 and finite.max() > 100 * finite.min() else None)
        mesh = ax.pcolormesh(x_edges, y_edges, values, cmap="viridis", norm=norm)
        fig.colorbar(mesh, ax=ax, label=colorbar)
    for curve in curves:
        if curve["y"] is None:
            ax.axvline(float(curve["x"][0]), color="k", linewidth=1.6)
        else:
            ax.plot(curve["x"], curve["y"], color="k", linewidth=1.6)
    if curves:
        handles.append(Line2D([], [], color="k", linewidth=1.6, label="predicted boundary"))
    ax.set_xlim(x_edges[0], x_edges[-1])
    ax.set_ylim(y_edges[0], y_edges[-1])
    from matplotlib.ticker import NullFormatter
    if axes[0].log:
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
    if len(axes) > 1:
        if axes[1].log:
            ax.set_yscale("log")
            ax.yaxis.set_minor_formatter(NullFormatter())
        ax.set_ylabel(labels[1])
    else:
        ax.set_yticks([])
    ax.set_xlabel(labels[0])
    ax.set_title(title, fontsize=10)
    if handles and categories:
        ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    elif handles:   # the colour bar stands to the right
        ax.legend(handles=handles, fontsize=8, loc="lower left", framealpha=0.8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
