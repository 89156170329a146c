"""Geometry and colours of the view, ROS-free and viser-free: plain numbers for the scene.

* ``force_colours``: |F| -> RGB on one colour scale (``COLOUR_STOPS``, viridis' look), which the
  drawn path and the page's colour bar (``colour_bar_html``) share;
* ``force_arrow``: the contact force as an arrow from the tip (start, end) and where its label goes;
* ``surface_box``: a geometry.Surface (a box face) as a box's centre, size and orientation;
* ``force_plot_range``: the force plot's y range, never narrower than a minimum span;
* ``segments``: a polyline as line segments (N - 1, 2, 3) with per-point colours;
* ``Chunks``: a growing polyline cut into fixed chunks, so that a scene update re-sends only the
  chunks that changed (the last one, as a path grows), not the whole path.
"""
from dataclasses import dataclass

import numpy as np

from puma_force_control.rotations import matrix_to_quaternion

# (position on the scale 0..1, RGB 0..255): viridis' look in six stops
COLOUR_STOPS = ((0.0, (68, 1, 84)), (0.2, (65, 68, 135)), (0.4, (42, 120, 142)),
                (0.6, (34, 168, 132)), (0.8, (122, 209, 81)), (1.0, (253, 231, 37)))
MIN_ARROW_FORCE = 0.05   # N: below it no arrow is drawn (no contact)


def force_colours(force_magnitude, top: float) -> np.ndarray:
    """(N, 3) uint8 colours of the magnitudes (N), 0 N at the bottom of the scale, ``top`` N and
    above at its top."""
    s = np.clip(np.asarray(force_magnitude, float) / top, 0.0, 1.0)
    positions = [p for p, _ in COLOUR_STOPS]
    rgb = np.array([c for _, c in COLOUR_STOPS], float)
    return np.column_stack([np.interp(s, positions, rgb[:, k]) for k in range(3)]).round() \
        .astype(np.uint8)


def colour_bar_html(top: float, label="|F| of the drawn path", ticks=4) -> str:
    """A horizontal colour bar with its scale, the same stops as ``force_colours``."""
    gradient = ", ".join(f"rgb{tuple(c)} {100 * p:.0f}%" for p, c in COLOUR_STOPS)
    values = "".join(f"<span>{top * k / ticks:g}</span>" for k in range(ticks + 1))
    return (f'<div style="font-size: 0.8em; padding: 0 0.5em">{label} (N)'
            f'<div style="height: 0.8em; border-radius: 2px; '
            f'background: linear-gradient(to right, {gradient})"></div>'
            f'<div style="display: flex; justify-content: space-between">{values}</div></div>')


@dataclass(frozen=True)
class Arrow:
    start: np.ndarray     # (3,) world, m
    end: np.ndarray
    label_position: np.ndarray
    magnitude: float      # N
    visible: bool


def force_arrow(tip, force, scale: float) -> Arrow:
    """The force the tool applies to the environment as an arrow from the tip, ``scale`` m per
    N (it points into the surface it presses); hidden below MIN_ARROW_FORCE."""
    tip = np.asarray(tip, float)
    force = np.asarray(force, float)
    magnitude = float(np.linalg.norm(force))
    end = tip + scale * force
    return Arrow(start=tip, end=end, label_position=end + 0.01 * np.array([0.0, 0.0, 1.0]),
                 magnitude=magnitude, visible=magnitude >= MIN_ARROW_FORCE)


MIN_FORCE_SPAN = 2.0        # N: the force plot spans at least this ...
MIN_FORCE_SPAN_FRACTION = 0.1   # ... and this fraction of |F_D|


def force_plot_range(force, desired) -> tuple:
    """(low, high) N of the force plot over the shown samples of the force and |F_D|: their
    extent, widened about its middle to at least the larger of 10 % of |F_D| and 2 N (a 0.05 N
    ripple about 15 N must not fill the plot), rounded out to a step of a tenth of the span
    (so that the range changes, and the plot is redrawn, only now and then)."""
    values = np.concatenate([np.ravel(force), np.ravel(desired)])
    values = values[np.isfinite(values)]
    if not len(values):
        return (0.0, MIN_FORCE_SPAN)
    low, high = float(values.min()), float(values.max())
    span = max(high - low, MIN_FORCE_SPAN,
               MIN_FORCE_SPAN_FRACTION * float(np.max(np.abs(np.ravel(desired)), initial=0.0)))
    middle = 0.5 * (low + high)
    low, high = min(low, middle - span / 2), max(high, middle + span / 2)
    step = 10.0 ** np.floor(np.log10(span / 10.0))
    return (float(np.floor(low / step) * step), float(np.ceil(high / step) * step))


@dataclass(frozen=True)
class Box:
    name: str
    centre: np.ndarray    # (3,) world, m
    size: tuple           # along the box's x (the normal), y (tangent_u), z (tangent_v)
    wxyz: tuple           # orientation (viser's quaternion order)


def surface_box(surface) -> Box:
    """The box of a geometry.Surface: its face at ``point`` (outward normal toward the robot),
    the extents in the face, ``thickness`` behind it."""
    point, normal, u, v = (np.asarray(a, float) for a in surface.arrays())
    (u0, u1), (v0, v1) = surface.extent_u, surface.extent_v
    centre = (point - 0.5 * surface.thickness * normal + 0.5 * (u0 + u1) * u
              + 0.5 * (v0 + v1) * v)
    x, y, z, w = matrix_to_quaternion(np.column_stack([normal, u, v]))
    return Box(name=surface.name, centre=centre, size=(surface.thickness, u1 - u0, v1 - v0),
               wxyz=(float(w), float(x), float(y), float(z)))


def segments(points, colours=None):
    """A polyline (N, 3) as segments (N - 1, 2, 3), and its colours (N, 3) per point as
    (N - 1, 2, 3) (None without)."""
    points = np.asarray(points, float)
    segs = np.stack([points[:-1], points[1:]], axis=1)
    if colours is None:
        return segs, None
    colours = np.asarray(colours)
    return segs, np.stack([colours[:-1], colours[1:]], axis=1)


class Chunks:
    """A polyline drawn as chunks of ``size`` points (each overlapping the next by one point):
    ``update(points, values)`` -> (chunks to (re)draw {index: (points, values)}, indices to
    remove); ``values`` (per point, e.g. |F|) are cut like the points. A chunk is redrawn when
    its span or its end points changed: the path may grow, shrink (a scrub back) or be replaced
    (a new run, another decimation); the cost is per chunk, not per point."""

    def __init__(self, size=200):
        if size < 2:
            raise ValueError("a chunk needs at least two points")
        self.size = size
        self._sent = {}   # index -> (first, last, end points)

    def update(self, points, values=None):
        points = np.asarray(points, float)
        n = len(points)
        step = self.size - 1
        count = 0 if n < 2 else (n - 2) // step + 1
        draw = {}
        for index in range(count):
            first, last = index * step, min(index * step + self.size, n)
            key = (first, last, points[first].tobytes(), points[last - 1].tobytes())
            if self._sent.get(index) != key:
                draw[index] = (points[first:last],
                               None if values is None else np.asarray(values)[first:last])
                self._sent[index] = key
        removed = sorted(i for i in self._sent if i >= count)
        for index in removed:
            del self._sent[index]
        return draw, removed
