"""Reference generators of the thesis' tasks (chapter 5), ROS-free.

Units: m, s, rad, N; every vector is in ``world`` (thesis frame 0).

Tasks (parameter ``task``), geometry from :mod:`puma_force_control.geometry`:

The tasks are placed by ``wall_x``, ``centre_y``, ``centre_z``, ``seam_y`` and ``tool_roll_deg``
(geometry.TaskPlacement: the robot model file's ``task`` section, which the simulator's surfaces
use too; the defaults are the thesis PUMA's: the wall x = 0.6 m, centred on the shoulder):

* ``line``: on the wall from the centre + (-0.1, 0.05) towards the centre + (0.15, -0.05) in
  (u2, u3), a diagonal so that u2 and u3 both move as in the thesis' figures; ``line_length``
  shortens or extends it.
* ``circle``: radius ``radius`` about the centre on the wall, starting at the top and going first
  towards -u2.
* ``discontinuous_circle``: the same circle centred on the seam (wall_x, seam_y, centre_z) and
  folded over the inside corner: the first half on the wall (y <= seam_y, desired F along +u1),
  the second half on the corner wall y = seam_y (x <= wall_x, desired F along +u2). It starts at the
  top of the seam, so both seam crossings are at the seam; the second one is at ``switch_time``
  (3 s as in the thesis). Each half has its own minimum-jerk profile: a path that turns a 90 deg
  corner can keep a continuous velocity only by stopping there, so the tip is at rest at the seam.

Timeline, by ``profile``:

* ``thesis`` (default): the reference of a Simulink clock-driven model. The path runs at constant
  rate from t = 0 with the task's orientation, while the robot starts wherever
  ``initial_joint_positions`` puts it (off the path and misoriented by default, as in fig. 5.12:
  the faster wrist then first moves the tip against the path). The line runs at ``speed``; the
  circle and the discontinuous circle take half a circle per ``switch_time`` (3 s, the thesis'
  timing; sin/cos of t), and the discontinuous circle turns the corner at speed (its velocity
  turns by 90 deg at the seam). After the path the reference holds its end until ``duration``.
  ``approach_time`` and ``align_during_approach`` do not apply.
* ``smooth`` (added here): an approach phase (``approach_time``) from the initial tip pose
  (forward kinematics of ``initial_joint_positions``) to the start of the path ON the surface
  (the force laws press further in), the path phase, then a hold at the path's end until
  ``duration``. Every phase runs its geometry with a minimum-jerk (quintic) progress, so velocity
  and acceleration are continuous and zero at every phase boundary. The mean speed along the path
  is ``speed`` (line, circle); the discontinuous circle's speed follows from ``switch_time``
  instead, and its reference stops at the seam (a path that turns a 90 deg corner keeps a
  continuous velocity only by stopping there).

Orientation: on the planar wall the tool axis z6 points into the wall along +u1 (R = rot_y(pi/2)
rot_z(tool_roll): with no roll x6 = -u3, y6 = u2, z6 = u1). On the discontinuous surface the tool
is held along the corner bisector (u1 + u2)/sqrt(2) throughout (added here: with the tool along +u2
at the seam the wrist would sit at x = 0.6 m, within 2 mm of the arm's full stretch, the elbow
singularity, and the force laws press further in than the reference). In the smooth profile the
approach slerps from the initial orientation to the task's one; with ``align_during_approach``
false the reference holds the task's orientation from t = 0 instead.

``surface_offset`` puts the path that far behind the surface along its normal(s). The laws without
a force set-point (stiffness, impedance) press only through such an overrun of the reference into
the surface (thesis section 5.1: "the overrun into the surface is limited as K_F rises"); their
scenarios use 5 mm. The force-tracking laws run the path on the surface (offset 0).

Desired force F (what the tool applies to the environment): ``desired_force`` along the surface
normal into the surface from t = 0, since the thesis presses from the start (an admittance law then
pushes towards the wall already in free motion). ``force_profile``: constant, ramp (0 to
``desired_force`` over ``force_ramp_time``), sine (``desired_force`` + ``force_amplitude`` *
sin(2 pi ``force_frequency`` t)) or step (``desired_force``, then ``force_step_value`` from
``force_step_time`` on: the set-point change of chapter 6).

:class:`ReferenceStream` decides what the trajectory node publishes from the simulation time alone
(docs/architecture.md, "Reference streaming"), so the data never depend on message timing.
"""
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from puma_force_control.geometry import DESIRED_FORCE, TaskPlacement
from puma_force_control.rotations import matrix_exp, matrix_log, rot_y, rot_z

TASKS = ("line", "circle", "discontinuous_circle")
PROFILES = ("thesis", "smooth")
FORCE_PROFILES = ("constant", "ramp", "sine", "step")

U1, U2, U3 = np.eye(3)
# the line from the centre, in (u2, u3)
LINE_FROM, LINE_TO = np.array([0.0, -0.1, 0.05]), np.array([0.0, 0.15, -0.05])
WALL_ORIENTATION = rot_y(math.pi / 2)                           # z6 = u1 (no roll)


def wall_orientation(params) -> np.ndarray:
    """The hand on the planar wall: z6 = u1, turned by the tool's roll about it."""
    return WALL_ORIENTATION @ rot_z(math.radians(params.tool_roll_deg))


def corner_orientation(params) -> np.ndarray:
    """The hand on the discontinuous surface: z6 = (u1 + u2)/sqrt(2), the corner bisector."""
    return rot_z(math.pi / 4) @ wall_orientation(params)


def centre(params) -> np.ndarray:
    return np.array([params.wall_x, params.centre_y, params.centre_z])


@dataclass(frozen=True)
class TaskParameters:
    """The trajectory node's task parameters, with the thesis' values as defaults."""

    task: str = "line"
    profile: str = "thesis"          # thesis | smooth
    duration: float = 0.0            # s, end of the task; 0: hold_time after the path's end
    approach_time: float = 1.0       # s
    hold_time: float = 1.0           # s, used only when duration is 0
    speed: float = 0.15              # m/s, mean speed along the path (line, circle)
    switch_time: float = 3.0         # s, seam crossing of discontinuous_circle
    line_length: float = float(np.linalg.norm(LINE_TO - LINE_FROM))
    radius: float = 0.1
    desired_force: float = DESIRED_FORCE
    force_profile: str = "constant"
    force_ramp_time: float = 1.0     # s
    force_amplitude: float = 5.0     # N
    force_frequency: float = 1.0     # Hz
    force_step_time: float = 4.0     # s
    force_step_value: float = 10.0   # N
    surface_offset: float = 0.0      # m, the path lies this far behind the surface(s)
    align_during_approach: bool = True
    # the start pose (rad); empty: the robot model's start
    initial_joint_positions: tuple = ()
    # the task placement (geometry.TaskPlacement), the thesis PUMA's by default
    wall_x: float = TaskPlacement.wall_x
    centre_y: float = TaskPlacement.centre_y
    centre_z: float = TaskPlacement.centre_z
    seam_y: float = TaskPlacement.seam_y
    tool_roll_deg: float = TaskPlacement.tool_roll_deg


@dataclass(frozen=True, eq=False)
class ReferencePoint:
    """Desired tip pose and its rates at one instant (R = C06; angular rates in world axes)."""

    position: np.ndarray
    rotation: np.ndarray
    linear_velocity: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray
    angular_acceleration: np.ndarray


def constant_rate(tau: float):
    """Progress s(tau) = tau (and its derivatives) from tau = 0, held at 1 from tau = 1 on: the
    path starts and stops at full speed (the thesis' clock-driven reference)."""
    if tau <= 0.0:
        return 0.0, (1.0 if tau == 0.0 else 0.0), 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    return tau, 1.0, 0.0


def minimum_jerk(tau: float):
    """Progress s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its first two derivatives, clamped."""
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    return (tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2),
            30.0 * tau ** 2 * (1.0 - tau) ** 2,
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))


class Line:
    """Straight segment, parametrised by progress lam in [0, 1]."""

    def __init__(self, start, end):
        self.start = np.asarray(start, float)
        self.delta = np.asarray(end, float) - self.start
        self.length = float(np.linalg.norm(self.delta))

    def derivatives(self, lam: float):
        """p(lam), dp/dlam, d2p/dlam2."""
        return self.start + lam * self.delta, self.delta, np.zeros(3)


class Arc:
    """Circular arc c + r (cos phi a + sin phi b), phi from angle_start to angle_end."""

    def __init__(self, centre, radius, axis_a, axis_b, angle_start, angle_end):
        self.centre = np.asarray(centre, float)
        self.radius = radius
        self.axis_a, self.axis_b = np.asarray(axis_a, float), np.asarray(axis_b, float)
        self.angle_start = angle_start
        self.sweep = angle_end - angle_start
        self.length = abs(self.sweep) * radius

    def derivatives(self, lam: float):
        phi = self.angle_start + lam * self.sweep
        radial = math.cos(phi) * self.axis_a + math.sin(phi) * self.axis_b
        tangential = -math.sin(phi) * self.axis_a + math.cos(phi) * self.axis_b
        return (self.centre + self.radius * radial,
                self.radius * self.sweep * tangential,
                -self.radius * self.sweep ** 2 * radial)


@dataclass(frozen=True, eq=False)
class Segment:
    """A path run from t_start over duration with the progress ``progress`` (minimum_jerk or
    constant_rate); the hand orientation slerps from rotation_start to rotation_end with the same
    progress."""

    t_start: float
    duration: float
    path: object
    rotation_start: np.ndarray
    rotation_end: np.ndarray
    progress: object = minimum_jerk

    @property
    def t_end(self) -> float:
        return self.t_start + self.duration

    @cached_property
    def rotation_vector(self) -> np.ndarray:
        """w with R(s) = exp(s w) R_start, in world axes: omega = w ds/dt."""
        return matrix_log(self.rotation_end @ self.rotation_start.T)

    def sample(self, t: float) -> ReferencePoint:
        s, ds, dds = self.progress((t - self.t_start) / self.duration)
        rate, rate_dot = ds / self.duration, dds / self.duration ** 2
        p, dp, ddp = self.path.derivatives(s)
        w = self.rotation_vector
        # most segments keep the hand orientation: no matrix exponential then
        rotation = (matrix_exp(s * w) @ self.rotation_start if w.any()
                    else self.rotation_start.copy())
        return ReferencePoint(
            position=p, rotation=rotation,
            linear_velocity=dp * rate, angular_velocity=w * rate,
            linear_acceleration=ddp * rate ** 2 + dp * rate_dot, angular_acceleration=w * rate_dot)


@dataclass(frozen=True)
class ForceProfile:
    kind: str = "constant"
    magnitude: float = DESIRED_FORCE
    ramp_time: float = 1.0
    amplitude: float = 0.0
    frequency: float = 1.0
    step_time: float = math.inf
    step_value: float = DESIRED_FORCE

    def magnitude_at(self, t: float) -> float:
        if self.kind == "ramp":
            return self.magnitude * min(1.0, max(0.0, t / self.ramp_time))
        if self.kind == "sine":
            return self.magnitude + self.amplitude * math.sin(2.0 * math.pi * self.frequency * t)
        if self.kind == "step" and t >= self.step_time:
            return self.step_value
        return self.magnitude


@dataclass(frozen=True, eq=False)
class Task:
    """A task's reference: contiguous segments (held after the last) and the desired force F."""

    name: str
    segments: tuple
    force_directions: tuple     # ((t_from, unit vector), ...) from t = 0, in time order
    force_profile: ForceProfile
    end_time: float
    path_start_time: float = 0.0   # s: the end of the approach (0 in the thesis profile)

    @property
    def path_end_time(self) -> float:
        return self.segments[-1].t_end

    def sample(self, t: float) -> ReferencePoint:
        current = self.segments[0]
        for segment in self.segments:
            if segment.t_start <= t:
                current = segment
        return current.sample(t)

    def force(self, t: float) -> np.ndarray:
        direction = self.force_directions[0][1]
        for t_from, d in self.force_directions:
            if t_from <= t:
                direction = d
        return direction * self.force_profile.magnitude_at(t)


def _line_phases(params: TaskParameters):
    """(path, duration) of each path phase, the hand orientation, the force directions."""
    direction = (LINE_TO - LINE_FROM) / np.linalg.norm(LINE_TO - LINE_FROM)
    start = centre(params) + LINE_FROM + params.surface_offset * U1
    line = Line(start, start + params.line_length * direction)
    return [(line, line.length / params.speed)], wall_orientation(params), ((0.0, U1),)


def _circle_phases(params: TaskParameters):
    arc = Arc(centre(params) + params.surface_offset * U1, params.radius, U2, U3, math.pi / 2,
              math.pi / 2 + 2 * math.pi)
    # thesis: half a circle per switch_time, as on its discontinuous surface
    duration = (2.0 * params.switch_time if params.profile == "thesis"
                else arc.length / params.speed)
    return [(arc, duration)], wall_orientation(params), ((0.0, U1),)


def _discontinuous_circle_phases(params: TaskParameters):
    if params.profile == "thesis":
        half_time = params.switch_time  # the path starts at t = 0
    elif params.switch_time <= params.approach_time:
        raise ValueError(f"switch_time {params.switch_time} s must come after the approach "
                         f"({params.approach_time} s)")
    else:
        half_time = params.switch_time - params.approach_time
    # Unfolded, the circle lies on the wall; its half beyond the seam (u2 offset > 0) is turned
    # onto the corner wall, where that offset runs along -u1.
    # surface_offset moves the seam line into both walls, so the folded path stays continuous
    seam = np.array([params.wall_x, params.seam_y, params.centre_z])
    seam = seam + params.surface_offset * (U1 + U2)
    on_wall = Arc(seam, params.radius, U2, U3, math.pi / 2, 3 * math.pi / 2)
    on_corner = Arc(seam, params.radius, -U1, U3, 3 * math.pi / 2, 5 * math.pi / 2)
    return ([(on_wall, half_time), (on_corner, half_time)], corner_orientation(params),
            ((0.0, U1), (params.switch_time, U2)))


_PHASE_BUILDERS = {
    "line": _line_phases,
    "circle": _circle_phases,
    "discontinuous_circle": _discontinuous_circle_phases,
}


def _check(params: TaskParameters):
    if params.task not in TASKS:
        raise ValueError(f"unknown task {params.task!r}: expected one of {', '.join(TASKS)}")
    if params.profile not in PROFILES:
        raise ValueError(f"unknown profile {params.profile!r}: expected one of "
                         f"{', '.join(PROFILES)}")
    if params.force_profile not in FORCE_PROFILES:
        raise ValueError(f"unknown force_profile {params.force_profile!r}: "
                         f"expected one of {', '.join(FORCE_PROFILES)}")
    if not 0.0 <= params.surface_offset <= 0.05:
        raise ValueError(f"surface_offset must be in [0, 0.05] m, got {params.surface_offset}")
    for name in ("approach_time", "speed", "radius", "line_length", "force_ramp_time",
                 "switch_time"):
        if not getattr(params, name) > 0.0:
            raise ValueError(f"{name} must be > 0, got {getattr(params, name)}")


def build_task(params: TaskParameters, initial_position, initial_rotation) -> Task:
    """The task of ``params`` starting from the given tip pose (position, C06)."""
    _check(params)
    phases, orientation, force_directions = _PHASE_BUILDERS[params.task](params)
    if params.profile == "thesis":
        segments, progress, t = [], constant_rate, 0.0
    else:
        start = phases[0][0].derivatives(0.0)[0]
        initial_rotation = np.asarray(initial_rotation, float)
        segments = [Segment(
            0.0, params.approach_time, Line(initial_position, start),
            initial_rotation if params.align_during_approach else orientation, orientation)]
        progress, t = minimum_jerk, segments[-1].t_end
    for path, duration in phases:
        segments.append(Segment(t, duration, path, orientation, orientation, progress))
        t += duration
    path_end = segments[-1].t_end
    end_time = params.duration if params.duration > 0.0 else path_end + params.hold_time
    if end_time < path_end - 1e-9:
        raise ValueError(
            f"duration {params.duration} s ends before the path does ({path_end:.3f} s)")
    profile = ForceProfile(params.force_profile, params.desired_force, params.force_ramp_time,
                           params.force_amplitude, params.force_frequency,
                           params.force_step_time, params.force_step_value)
    path_start = 0.0 if params.profile == "thesis" else params.approach_time
    return Task(params.task, tuple(segments), force_directions, profile, end_time, path_start)


def task_from_parameters(params: TaskParameters, model=None) -> Task:
    """The task of ``params`` starting from the tip pose of ``params.initial_joint_positions``
    (empty: the start of ``model``, a robot model, by default the thesis PUMA's)."""
    if model is None:
        from puma_force_control.robots import load_robot
        model = load_robot()
    q = np.asarray(params.initial_joint_positions or model.initial_joint_positions, float)
    position, rotation = model.fk(q)
    return build_task(params, position, rotation)


@dataclass(frozen=True)
class StreamSettings:
    """Reference streaming of docs/architecture.md (s of sim time)."""

    publish_period: float = 0.05
    point_spacing: float = 0.01
    horizon: float = 0.2


@dataclass(frozen=True, eq=False)
class Batch:
    """What to publish at one tick: wrench samples (before) and one horizon of points."""

    forces: list        # [(t_ns, F (3,)), ...]
    points: list        # [(t_ns, ReferencePoint), ...]; a single point means "hold"; may be empty
    done: bool          # sim time reached the task's end
    holds_end: bool = False   # the last point is the task's end, held from then on

    def horizons(self) -> list:
        """The horizons to send, in order: the points, then (``holds_end``) the end point alone,
        the "hold" that covers every time after the task."""
        if not self.points:
            return []
        if self.holds_end and len(self.points) > 1:
            return [self.points, self.points[-1:]]
        return [self.points]


class ReferenceStream:
    """Horizons of a task on the sim-time grid (times in integer nanoseconds, exact stamps).

    Every ``publish_period`` of sim time (StreamSettings): points every ``point_spacing`` from
    the current time rounded down to that grid, covering ``horizon`` (clipped at the task's
    end), and the wrench samples of the point times not sent yet. The horizon that reaches the
    end also holds it (``holds_end``): a consumer is covered past the end before sim time gets
    there, so a lockstep simulator whose /clock ticks less often than it steps never waits for
    the tick at the end. At the first tick at or after the end: done.
    """

    def __init__(self, task: Task, settings: StreamSettings = StreamSettings()):
        self.task = task
        self.period_ns = _to_ns(settings.publish_period)
        self.spacing_ns = _to_ns(settings.point_spacing)
        self.horizon_ns = _to_ns(settings.horizon)
        self.end_ns = _to_ns(task.end_time)
        self._next_tick_ns = 0
        self._last_force_ns = -1
        self._last_times = []
        self.finished = False

    def tick(self, now_ns: int):
        """The batch due at sim time now_ns, or None if nothing is due."""
        if self.finished or now_ns < self._next_tick_ns:
            return None
        self.finished = now_ns >= self.end_ns
        if self._last_times and self._last_times[-1] == self.end_ns:
            return Batch(forces=[], points=[], done=True)   # the end is held already
        times = [self.end_ns] if self.finished else self._horizon_times(now_ns)
        self._next_tick_ns = (self.end_ns if times[-1] == self.end_ns
                              else (now_ns // self.period_ns + 1) * self.period_ns)
        new_times = [t for t in times if t > self._last_force_ns]
        self._last_force_ns = max(self._last_force_ns, times[-1])
        self._last_times = times
        return self._batch(times, new_times)

    def replay(self):
        """The last batch again with all its wrench samples (for a subscriber that just joined)."""
        return self._batch(self._last_times, self._last_times) if self._last_times else None

    def _horizon_times(self, now_ns: int) -> list:
        first = now_ns // self.spacing_ns * self.spacing_ns
        grid = range(first, min(first + self.horizon_ns, self.end_ns) + 1, self.spacing_ns)
        times = [t for t in grid if t < self.end_ns]
        if first + self.horizon_ns >= self.end_ns:
            times.append(self.end_ns)
        return times

    def _batch(self, times, force_times) -> Batch:
        return Batch(forces=[(t, self.task.force(t * 1e-9)) for t in force_times],
                     points=[(t, self.task.sample(t * 1e-9)) for t in times],
                     done=self.finished, holds_end=times[-1] == self.end_ns)


def _to_ns(seconds: float) -> int:
    return int(round(seconds * 1e9))
