"""Figures in the thesis' style (chapter 5): positions and forces against time, the path drawn on
the surface with a line width that grows with the contact force (figs. 5.13, 5.28, 5.43, 5.59)."""
import matplotlib

matplotlib.use("Agg")  # files only: no display on the machines this runs on

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from puma_force_control.geometry import SEAM_Y, WALL_X  # noqa: E402

AXIS_LABELS = ("u1", "u2", "u3")


def _legend(ax, n):
    if n > 1:
        ax.legend(fontsize=8, loc="best")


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
    axes[0].axhline(WALL_X, color="0.5", linewidth=0.8, linestyle=":")
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title)
    _legend(axes[0], len(runs) + 1)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_forces(runs, path, title, axes_to_plot=(0,)):
    """Contact force F (applied by the tool) along the given axes against time."""
    fig, axes = plt.subplots(len(axes_to_plot), 1, figsize=(8, 3.2 * len(axes_to_plot)),
                             sharex=True, squeeze=False)
    for row, k in enumerate(axes_to_plot):
        ax = axes[row, 0]
        for label, run in runs:
            ax.plot(run.t, run.force[:, k], label=label, linewidth=1.2)
        desired = runs[0][1].desired_force[:, k]
        if np.any(desired != 0.0):
            ax.plot(runs[0][1].t, desired, "k--", linewidth=0.8, label="desired")
        ax.set_ylabel(f"force along {AXIS_LABELS[k]} (N)")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("time (s)")
    _legend(axes[0, 0], len(runs) + 1)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def surface_coordinates(tip, discontinuous):
    """Coordinates in the (unfolded) surface: planar wall (u2, u3); the corner wall continues the
    horizontal coordinate past the seam by the distance from the seam along -u1."""
    horizontal = tip[:, 1].copy()
    if discontinuous:
        on_corner = tip[:, 1] >= SEAM_Y - 1e-3
        horizontal[on_corner] = SEAM_Y + (WALL_X - tip[on_corner, 0])
    return horizontal, tip[:, 2]


def plot_drawn_path(run, path, title, discontinuous=False, max_width=6.0):
    """The path 'drawn' by the tip: width proportional to the contact force, only where in contact."""
    fig, ax = plt.subplots(figsize=(6, 6))
    h, v = surface_coordinates(run.tip, discontinuous)
    h_ref, v_ref = surface_coordinates(run.reference, discontinuous)
    ax.plot(h_ref, v_ref, "k--", linewidth=0.6, label="reference")
    force = np.linalg.norm(run.force, axis=1)
    peak = max(float(np.nanmax(force)), 1e-9)
    points = np.column_stack([h, v]).reshape(-1, 1, 2)
    segments = np.concatenate([points[:-1], points[1:]], axis=1)
    widths = max_width * force[:-1] / peak
    ax.add_collection(LineCollection(segments, linewidths=widths, colors="tab:blue"))
    if discontinuous:
        ax.axvline(SEAM_Y, color="0.5", linestyle=":", linewidth=0.8, label="seam")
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
    ax_f.plot(runs[0][1].t, np.linalg.norm(runs[0][1].desired_force, axis=1), "k--",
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
    """Critical gain against the control period: the closed form (line) and the measured
    bracket (bar from the last stable to the first unstable probe), one panel per gain."""
    gains = list(dict.fromkeys(r["gain"] for r in rows))
    fig, axes = plt.subplots(1, len(gains), figsize=(3.2 * len(gains), 3.4), squeeze=False)
    for ax, gain in zip(axes[0], gains):
        cells = [r for r in rows if r["gain"] == gain]
        periods = np.array([r["period"] * 1e3 for r in cells])
        closed = np.array([r["closed_form"][0] for r in cells])
        if np.isfinite(closed).any():
            ax.plot(periods, closed, "k--", marker="^", linewidth=0.9, label="closed form")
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
