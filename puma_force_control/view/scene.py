"""The page: a viser server with the 3D scene and the panel, drawn from data.Frame (ROS-free).

The scene: the arm (the robot's URDF through viser's URDF helper, posed by the frame's joints),
the surfaces (boxes, draw.surface_box), the contact force as an arrow at the tip with its value
beside it, the reference path (grey) and the drawn path coloured by |F| (draw.force_colours),
both as chunked line segments so that an update sends only what changed. The panel: the time,
|F| and F_D as numbers (DOM elements with ids, for people and for tests: ``puma-view-time``,
``puma-view-force``, ``puma-view-desired``, ``puma-view-law``), the colour bar, two live plots
(the force along F_D against |F_D|; the tip position error), and either the live controls (a
dropdown of the laws, the active law's gains as sliders over their declared ranges, the sim's
reset; through a ``Controls`` object) or the bag's timeline (play / pause, a time slider, the
speed).

``render(frame)`` is called from one thread (the view's loop, at most 30 times a second); the
panel's callbacks run in viser's threads.
"""
import html
import threading
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
import viser
import yourdfpy
from viser.extras import ViserUrdf

from puma_force_control.rotations import matrix_to_quaternion
from puma_force_control.view import draw
from puma_force_control.view.origin import checking_origins

PATH_CHUNK = 250               # points per chunk of the drawn and reference paths
PLOT_EVERY = 3                 # plots get every third scene update
IDLE_PERIOD = 0.5              # s between updates while no browser has the page open
SPEEDS = ("0.1", "0.25", "0.5", "1", "2", "4")
REFERENCE_COLOUR = (120, 120, 120)
ARROW_COLOUR = (220, 40, 40)
SURFACE_COLOUR = (170, 185, 210)
# px: both plots and the panel above them fit a 1400 x 900 window (issue 22)
FORCE_PLOT_HEIGHT, ERROR_PLOT_HEIGHT = 170, 140
LOG_STEP = 0.01                # a gain slider's step in decades


@dataclass(frozen=True)
class Gain:
    """A gain the panel offers as a slider: the controller's parameter and its descriptor."""

    name: str            # "<law>.<gain>"
    value: float
    low: float
    high: float
    description: str = ""


class Controls:
    """What the live panel asks of the running nodes (nodes/view.py implements it over ROS).
    Each call returns '' when done, else the reason shown in the panel."""

    laws: tuple = ()

    def set_algorithm(self, name: str) -> str:
        raise NotImplementedError

    def gains(self, law: str) -> list:
        """[Gain] of ``law`` as the controller declares them (empty if unknown)."""
        raise NotImplementedError

    def set_gain(self, name: str, value: float) -> str:
        raise NotImplementedError

    def reset(self) -> str:
        raise NotImplementedError


def load_urdf(source) -> yourdfpy.URDF:
    """A URDF with its meshes: a path, or the text of a description (``/robot_description``,
    whose mesh paths are file:// URLs or absolute paths)."""
    def mesh_path(fname, directory=None):   # yourdfpy passes the name as fname=
        if fname.startswith("file://"):
            return fname[len("file://"):]
        if directory is not None and not Path(fname).is_absolute():
            return str(Path(directory) / fname)
        return fname

    if isinstance(source, Path):
        return yourdfpy.URDF.load(str(source), filename_handler=partial(
            mesh_path, directory=source.parent))
    import io

    return yourdfpy.URDF.load(io.StringIO(source), filename_handler=mesh_path)


def log_slider_range(value: float, low: float, high: float) -> tuple:
    """(from, to) in decades (log10) of a gain's logarithmic slider: a decade each side of
    ``value`` within the declared range [low, high] (its positive part), so that the current
    value sits mid-slider (the thesis' kp 0.0008 in [0, 1] would sit at the left end of a linear
    one); for a value <= 0, the three decades below ``high``. The number box beside it takes any
    value of the range, 0 too."""
    top = np.log10(high) if high > 0 else 0.0
    if value > 0:
        centre = float(np.log10(value))
        lo, hi = centre - 1.0, min(centre + 1.0, top)
        if low > 0:
            lo = max(lo, float(np.log10(low)))
    else:
        lo, hi = top - 3.0, top
    if hi - lo < 2 * LOG_STEP:   # the value at an end of a narrow range: still a usable slider
        lo = hi - 1.0
    return float(lo), float(hi)


def from_decades(x: float) -> float:
    """The gain at slider position ``x`` (decades), to 3 significant digits (a slider moves in
    steps of LOG_STEP decades: more digits would be noise)."""
    return float(f"{10.0 ** x:.3g}")


def slider_step(value: float, low: float, high: float) -> float:
    """A step fine enough for ``value`` (a hundredth of its order of magnitude; a millionth of
    the range for 0) and at most 10^6 steps over the range; the slider's number field takes any
    value in between."""
    span = high - low
    fine = 10.0 ** (np.floor(np.log10(abs(value))) - 2) if value else 0.0
    return float(max(fine, span / 1e6)) if span > 0 else 1.0


class ViewScene:
    """The page of one view. ``controls``: live (a Controls); ``timeline``: bag mode (an object
    with ``start``, ``end``, ``toggle()``, ``seek(t)``, ``set_speed(s)``, ``playing``)."""

    def __init__(self, config, urdf, placement, title_lines, controls=None, timeline=None,
                 server=None):
        self.config = config
        self.refused_origins = []
        if server is None:
            with checking_origins(config.get("allowed_origins", ()), config["host"],
                                  refused=self._refused):
                server = viser.ViserServer(host=config["host"], port=config["port"],
                                           verbose=False)
        self.server = server
        self.controls, self.timeline = controls, timeline
        self._lock = threading.Lock()
        self._frames = 0
        self._joint_order = None
        self._last_joints = None
        self._path_chunks = draw.Chunks(PATH_CHUNK)
        self._reference_chunks = draw.Chunks(PATH_CHUNK)
        self._gain_handles = []
        self._law = None        # the law the panel shows (its dropdown value and gains)
        self._active = None     # the controller's active law, as last reported
        self._plot_range = None
        self._surfaces = []
        self._sent = {}
        self._last_render = -float("inf")
        self._build_scene(urdf, placement)
        self._build_panel(title_lines)

    def _refused(self, origin):
        self.refused_origins.append(origin)
        print(f"puma_view: refused a websocket from the page origin {origin} (not this view's; "
              "allowed_origins lets more in)", flush=True)

    @property
    def url(self) -> str:
        host = self.server.get_host()
        return f"http://{'127.0.0.1' if host in ('0.0.0.0', '') else host}:{self.server.get_port()}"

    def close(self, timeout=1.0):
        """Stop the server, waiting at most ``timeout`` s: with a browser connected viser's stop
        waits ~5 s for the websocket's closing handshake (measured 4.5-6.5 s), which a node that
        exits need not do; the rest goes on in a daemon thread, and the sockets close with the
        process."""
        closer = threading.Thread(target=self.server.stop, name="viser stop", daemon=True)
        closer.start()
        closer.join(timeout)

    # -- the scene --------------------------------------------------------------------------------

    def _build_scene(self, urdf, placement):
        scene = self.server.scene
        scene.set_up_direction("+z")
        scene.add_grid("/ground", width=2.0, height=2.0, position=(0.0, 0.0, -0.6),
                       cell_size=0.1)
        self.robot = ViserUrdf(self.server, urdf, root_node_name="/robot")
        self._urdf = urdf
        self._actuated = self.robot.get_actuated_joint_names()
        # the frames of the moving joints: only they change (ViserUrdf.update_cfg sets every
        # joint's frame, two messages each); the helper keeps them in its private lists
        joints = getattr(self.robot, "_joint_map_values", None)
        frames = getattr(self.robot, "_joint_frames", None)
        self._moving = None if joints is None or frames is None else [
            (joint, frame) for joint, frame in zip(joints, frames) if joint.type != "fixed"]
        self.arrow = scene.add_arrows("/force/arrow", points=np.zeros((1, 2, 3)),
                                      colors=ARROW_COLOUR, shaft_radius=0.004,
                                      head_radius=0.01, head_length=0.025, visible=False)
        self.label = scene.add_label("/force/label", "", visible=False, anchor="bottom-left")
        # from the side and above, the wall on the right: the arm, the tip and the wall in view
        centre = np.array([placement.wall_x, placement.centre_y, placement.centre_z])
        self.server.initial_camera.look_at = tuple(float(v) for v in 0.6 * centre)
        self.server.initial_camera.position = (float(centre[0]) * 0.4, float(centre[1]) - 1.3,
                                               float(centre[2]) + 0.5)

    def set_surfaces(self, surfaces, source: str):
        """Draw ``surfaces`` (geometry.Surface), replacing any drawn before; ``source`` says
        where their parameters came from."""
        with self._lock:
            for handle in self._surfaces:
                handle.remove()
            self._surfaces = []
            for surface in surfaces:
                box = draw.surface_box(surface)
                self._surfaces.append(self.server.scene.add_box(
                    f"/surfaces/{box.name}", dimensions=box.size, position=box.centre,
                    wxyz=box.wxyz, color=SURFACE_COLOUR, opacity=0.55))
            names = ", ".join(s.name for s in surfaces) or "none"
            self.surfaces_note.content = self._note_html(f"surfaces: {names} ({source})")

    @staticmethod
    def _note_html(text):
        """A note that folds anywhere (a long path has no spaces to break at)."""
        return (f'<div style="padding: 0 0.5em; font-size: 0.85em; overflow-wrap: anywhere">'
                f'{html.escape(text)}</div>')

    def _pose_arm(self, joints):
        if joints is None or joints == self._last_joints:
            return
        cfg = np.array([joints.get(name, 0.0) for name in self._actuated])
        self._last_joints = joints
        if self._moving is None:
            self.robot.update_cfg(cfg)
            return
        self._urdf.update_cfg(cfg)
        for joint, frame in self._moving:
            T = self._urdf.get_transform(joint.child, joint.parent)
            x, y, z, w = matrix_to_quaternion(T[:3, :3])
            frame.wxyz = (w, x, y, z)
            frame.position = T[:3, 3]

    def _set(self, handle, name, value):
        """Set a property only when it changes (each set is a message to every browser)."""
        key = (id(handle), name)
        if self._sent.get(key) != value:
            self._sent[key] = value
            setattr(handle, name, value)

    @property
    def watched(self) -> bool:
        """Whether a browser has the page open."""
        return bool(self.server.get_clients())

    def due(self) -> bool:
        """Whether to draw now: always while a browser watches, every IDLE_PERIOD otherwise
        (the page a browser then opens is at most that old, until the next update)."""
        return self.watched or time.monotonic() - self._last_render >= IDLE_PERIOD

    def _draw_chunks(self, prefix, chunks, points, forces=None):
        """The changed chunks of a path: coloured by ``forces`` (|F| per point), else grey."""
        draw_now, removed = chunks.update(points, forces)
        for index, (part, part_forces) in draw_now.items():
            colours = None if part_forces is None else draw.force_colours(
                part_forces, self.config["force_colour_max"])
            segs, seg_colours = draw.segments(part, colours)
            self.server.scene.add_line_segments(
                f"{prefix}/{index}", points=segs,
                colors=seg_colours if seg_colours is not None else REFERENCE_COLOUR,
                thickness=4.0 if seg_colours is not None else 1.5, thickness_units="screen")
        for index in removed:
            self.server.scene.remove_by_name(f"{prefix}/{index}")

    # -- the panel --------------------------------------------------------------------------------

    def _build_panel(self, title_lines):
        gui = self.server.gui
        gui.configure_theme(control_width="large")
        gui.add_markdown("  \n".join(title_lines))
        self.surfaces_note = gui.add_html(self._note_html("surfaces: not known yet"))
        self.readout = gui.add_html(self._readout_html(None, None, None, None))
        if self.controls is not None:
            self._build_controls()
        if self.timeline is not None:
            self._build_timeline()
        gui.add_html(draw.colour_bar_html(self.config["force_colour_max"]))
        window = self.config["window"]
        self.force_plot = gui.add_uplot(
            data=(np.zeros(2), np.zeros(2), np.zeros(2)),
            series=({"label": "t (s)"},
                    {"label": "F along F_D (N)", "stroke": "#d62728", "width": 2},
                    {"label": "|F_D| (N)", "stroke": "#1f77b4", "dash": [6, 4], "width": 2}),
            title=f"force, last {window:g} s", scales={"x": {"time": False}},
            height=FORCE_PLOT_HEIGHT)
        self.error_plot = gui.add_uplot(
            data=(np.zeros(2), np.zeros(2)),
            series=({"label": "t (s)"},
                    {"label": "|tip - reference| (mm)", "stroke": "#2ca02c", "width": 2}),
            title=f"tip position error, last {window:g} s", scales={"x": {"time": False}},
            height=ERROR_PLOT_HEIGHT)

    def _readout_html(self, t, force, desired, law):
        def number(value, digits):
            return "-" if value is None else f"{value:.{digits}f}"

        return (f'<div style="padding: 0 0.5em">t = <span id="puma-view-time">{number(t, 3)}'
                f'</span> s &nbsp; |F| = <b><span id="puma-view-force">{number(force, 2)}'
                f'</span> N</b> &nbsp; F_D = <span id="puma-view-desired">'
                f'{number(desired, 1)}</span> N<br>law: <span id="puma-view-law">'
                f'{html.escape(law or "-")}</span></div>')

    def _build_controls(self):
        gui = self.server.gui
        self.controls_folder = gui.add_folder("Controls")
        with self.controls_folder:
            self.law_dropdown = gui.add_dropdown("law", tuple(self.controls.laws))
            self.status = gui.add_html(self._status_html(""))
            self.gains_folder = gui.add_folder("gains")
            reset = gui.add_button("Reset the sim")
        self.law_dropdown.on_update(self._on_law)
        reset.on_click(lambda event: self._show_status(self.controls.reset(), "reset"))

    def _status_html(self, text, ok=True):
        colour = "inherit" if ok else "#c0392b"
        return (f'<div id="puma-view-status" style="padding: 0 0.5em; color: {colour}">'
                f'{html.escape(text)}</div>')

    def _show_status(self, reason, what):
        self.status.content = self._status_html(reason or f"{what}: done", ok=not reason)

    def _on_law(self, event):
        if event.client is None:   # set by the view itself (the controller's active law)
            return
        name = self.law_dropdown.value
        self.status.content = self._status_html(f"law {name}: asking the controller")
        reason = self.controls.set_algorithm(name)
        if reason and self._law is not None:
            self.law_dropdown.value = self._law   # the controller kept its law
        elif not reason:
            self._use_law(name)   # its gains shown before the page says done
        self._show_status(reason, f"law {name}")

    def _follow_law(self, active):
        """The panel follows the controller's active law when that changes (another client, a
        plugin, the command line), not whenever it differs from the panel: a law just picked on
        the page is shown before the controller reports it (at its next joint state), and the
        old report must not turn the dropdown back and rebuild the gains meanwhile."""
        if active and active != self._active:
            self._active = active
            self._use_law(active)

    def _use_law(self, law):
        """Show ``law`` in the dropdown and its gains: each a logarithmic slider (a decade each
        side of its value, log_slider_range) and a number box for an exact value. Only a new
        law rebuilds the gains; the dropdown is never rebuilt (its value is set in place)."""
        with self._lock:
            controls = self.controls
            if law == self._law or controls is None:
                return
            self._law = law
        # the controller's answers take seconds on a busy machine: asked outside the lock and
        # outside the render's atomic block (which holds every message to the page meanwhile)
        gains = controls.gains(law)
        with self._lock, self.server.atomic():   # the page gets the new gains in one go
            if law != self._law or self.controls is None:   # another law, or the run ended
                return
            if law in self.law_dropdown.options:
                self.law_dropdown.value = law   # (viser sends only a changed value)
            for handle in self._gain_handles:
                handle.remove()
            self._gain_handles = []
            gui = self.server.gui
            with self.gains_folder:
                for gain in gains:
                    short = gain.name.split(".", 1)[1]
                    hint = f"{gain.name}: {gain.description} [{gain.low:g}, {gain.high:g}]"
                    lo, hi = log_slider_range(gain.value, gain.low, gain.high)
                    number = gui.add_number(
                        short, initial_value=gain.value, min=gain.low, max=gain.high,
                        step=slider_step(gain.value, gain.low, gain.high), hint=hint)
                    # its own box shows the position in decades: labelled so
                    slider = gui.add_slider(
                        f"log10 {short}", min=lo, max=hi, step=LOG_STEP,
                        initial_value=round(float(np.clip(np.log10(gain.value), lo, hi)), 2)
                        if gain.value > 0 else lo,
                        marks=tuple((x, f"{10.0 ** x:.2g}") for x in (lo, (lo + hi) / 2, hi)),
                        hint=hint + "; the slider moves in decades")
                    number.on_update(partial(self._on_gain, gain, number, slider, False))
                    slider.on_update(partial(self._on_gain, gain, number, slider, True))
                    self._gain_handles += [number, slider]

    def _on_gain(self, gain, number, slider, from_slider, event):
        if event.client is None:   # the view's own echo of the other widget
            return
        value = from_decades(slider.value) if from_slider else float(number.value)
        if from_slider:
            number.value = value
        elif value > 0:
            slider.value = float(np.clip(np.log10(value), slider.min, slider.max))
        self.status.content = self._status_html(f"{gain.name} = {value:g}: asking the controller")
        reason = self.controls.set_gain(gain.name, value)
        self._show_status(reason, f"{gain.name} = {value:g}")

    def _build_timeline(self, order=None):
        gui, timeline = self.server.gui, self.timeline
        self.timeline_folder = gui.add_folder("Timeline", order=order)
        with self.timeline_folder:
            self.play_button = gui.add_button("Pause" if timeline.playing else "Play")
            self.time_slider = gui.add_slider(
                "time (s)", min=float(timeline.start), max=float(max(timeline.end,
                                                                     timeline.start + 1e-3)),
                step=0.001, initial_value=float(timeline.start))
            self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1")
        self.play_button.on_click(lambda event: self._toggle())
        self.time_slider.on_update(
            lambda event: event.client is not None and timeline.seek(event.target.value))
        self.speed.on_update(lambda event: timeline.set_speed(float(event.target.value)))

    def show_timeline(self, timeline, note):
        """The live page turns into a finished run's (the run is done): the controls give way
        to ``timeline`` (as in bag mode), and ``note`` says so."""
        with self._lock:
            order = None
            if self.controls is not None:
                order = self.controls_folder.order
                self.controls_folder.remove()
                self.controls = None
            self.timeline = timeline
            self._build_timeline(order)
            self.server.gui.add_html(self._note_html(note), order=order)

    def _toggle(self):
        self.timeline.toggle()
        self._play_label()

    def _play_label(self):
        """Pause while playing; Replay at the end (a play there starts from the beginning)."""
        timeline = self.timeline
        label = "Pause" if timeline.playing else (
            "Replay" if timeline.time() >= timeline.end else "Play")
        self._set(self.play_button, "label", label)

    # -- one update -------------------------------------------------------------------------------

    def render(self, frame):
        """Draw ``frame`` (data.Frame): its messages go to the browsers together."""
        self._last_render = time.monotonic()
        with self.server.atomic():
            self._render(frame)
        if self.controls is not None:
            self._follow_law(frame.algorithm)

    def _render(self, frame):
        self._frames += 1
        self._pose_arm(frame.joints)
        force = None
        if frame.tip is not None and frame.force is not None:
            arrow = draw.force_arrow(frame.tip, frame.force, self.config["force_scale"])
            force = arrow.magnitude
            if arrow.visible:
                self.arrow.points = np.array([[arrow.start, arrow.end]])
                self.label.position = arrow.label_position
            self._set(self.label, "text", f"{arrow.magnitude:.1f} N")
            self._set(self.arrow, "visible", arrow.visible)
            self._set(self.label, "visible", arrow.visible)
        self._set(self.readout, "content", self._readout_html(
            frame.t, force, float(np.linalg.norm(frame.desired)), frame.algorithm))
        self._draw_chunks("/path", self._path_chunks, frame.path, frame.path_force)
        self._draw_chunks("/reference", self._reference_chunks, frame.reference)
        if self._frames % PLOT_EVERY == 1 and len(frame.plot_t) >= 2:
            self.force_plot.data = (frame.plot_t, frame.plot_force, frame.plot_desired)
            y_range = draw.force_plot_range(frame.plot_force, frame.plot_desired)
            if y_range != self._plot_range:   # a new range redraws the plot: only on change
                self._plot_range = y_range
                self.force_plot.scales = {"x": {"time": False},
                                          "y": {"auto": False, "range": list(y_range)}}
            self.error_plot.data = (frame.plot_t, frame.plot_error)
        if self.timeline is not None:
            if abs(self.time_slider.value - frame.t) > 1e-4:
                self.time_slider.value = float(frame.t)
            self._play_label()
