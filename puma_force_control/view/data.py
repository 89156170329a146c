"""What the view shows, ROS-free: the samples of a run and the frame at a time.

``RunBuffer`` takes the topics' contents as plain numbers (stamps in integer nanoseconds, as the
messages carry them): joint states, the tip pose and the contact force (joined by stamp: the
simulator publishes both at every control instant), the desired wrench (a zero-order hold from
each sample's stamp on) and the reference horizons (points at absolute times; a later horizon
replaces the points it overlaps, as the controller's buffer does). ``frame(t)`` is what the scene
draws at sim time t: the arm's joints, the tip and its force, F_D, the drawn path so far with
|F| along it, the reference path known at t, and the plots' sliding window (the force along the
desired force's direction against |F_D|, and the tip position error |tip - reference(t)|).

The live view feeds one buffer as messages come and draws ``frame()`` (the newest); a bag is read
into one buffer once (``BagTimeline``) and drawn at the timeline's time (``Playback``).
"""
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

NS = 1_000_000_000
PLOT_POINTS = 600         # at most this many points per plotted series (decimated)
PATH_POINTS = 20000       # the drawn path's points at most (every 2^k-th sample beyond)


class Growing:
    """Rows appended to a numpy array whose capacity doubles (amortised O(1) appends)."""

    def __init__(self, width: int, dtype=float):
        self._data = np.empty((64, width), dtype)
        self.n = 0

    def append(self, row):
        if self.n == len(self._data):
            self._data = np.concatenate([self._data, np.empty_like(self._data)])
        self._data[self.n] = row
        self.n += 1

    def clear(self):
        self.n = 0

    @property
    def rows(self) -> np.ndarray:
        return self._data[:self.n]


@dataclass
class Frame:
    """What the scene draws at sim time ``t`` (s); None where nothing is known yet."""

    t: float
    joints: dict = None                  # {joint name: position}
    tip: np.ndarray = None               # (3,) m, world
    force: np.ndarray = None             # (3,) N: the force the tool applies, world
    desired: np.ndarray = field(default_factory=lambda: np.zeros(3))   # F_D at t
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    path_force: np.ndarray = field(default_factory=lambda: np.zeros(0))   # |F| along it
    reference: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    plot_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    plot_force: np.ndarray = field(default_factory=lambda: np.zeros(0))     # along F_D, N
    plot_desired: np.ndarray = field(default_factory=lambda: np.zeros(0))   # |F_D|, N
    plot_error: np.ndarray = field(default_factory=lambda: np.zeros(0))     # mm
    algorithm: str = None


def force_along_desired(force, desired) -> np.ndarray:
    """(N,) the force's component along each F_D's direction; |F| where F_D is zero (a law
    without a force set-point, or before the task presses)."""
    force, desired = np.atleast_2d(force), np.atleast_2d(desired)
    norm = np.linalg.norm(desired, axis=1)
    along = np.einsum("ij,ij->i", force, desired) / np.where(norm > 0.0, norm, 1.0)
    return np.where(norm > 0.0, along, np.linalg.norm(force, axis=1))


def decimate(n: int, points=PLOT_POINTS) -> slice:
    """Every k-th of n samples, the last one kept, at most ``points`` of them."""
    step = max(1, math.ceil(n / points))
    return slice((n - 1) % step, n, step)


def path_sampling(n: int, points=PATH_POINTS):
    """Indices of the drawn path among n samples: every 2^k-th from the first (k the smallest
    that keeps at most ``points``), and the last: the chosen samples stay the same as the path
    grows until k steps up (so a growing path redraws only its end)."""
    step = 1
    while n > step * points:
        step *= 2
    index = np.arange(0, n, step)
    return index if index[-1] == n - 1 else np.append(index, n - 1)


class RunBuffer:
    """The samples of one run (see the module docstring). Time going back (a new run of a
    relaunched simulator) starts the buffer afresh."""

    def __init__(self, joint_history=False):
        self._joint_history = joint_history
        self.algorithms = []      # [(stamp ns or -1 for 'from the start', name)]
        self.clear()

    def clear(self):
        self.joint_names = None
        self._joints = Growing(1)          # t ns  (positions in _positions)
        self._positions = None
        self._latest_joints = None         # (t ns, positions)
        self._samples = Growing(7)         # t s, tip xyz, force xyz
        self._last_sample_ns = -1
        self._pending_tip, self._pending_force = {}, {}
        self._desired = Growing(4)         # t s, F_D xyz
        self._reference = {}               # point time ns -> xyz
        self._horizons = []                # (stamp ns, last point ns), in arrival order
        self._reference_cache = None

    # -- input ------------------------------------------------------------------------------------

    def add_joint_state(self, stamp_ns: int, names, positions):
        if self._latest_joints is not None and stamp_ns < self._latest_joints[0]:
            self.clear()
        names = tuple(names)
        if self.joint_names != names:
            self.joint_names = names
            self._joints.clear()
            self._positions = Growing(len(names))
        positions = np.asarray(positions, float)
        self._latest_joints = (stamp_ns, positions)
        if self._joint_history:
            self._joints.append((stamp_ns,))
            self._positions.append(positions)

    def add_tip(self, stamp_ns: int, position):
        self._add_pair(stamp_ns, position, tip_first=True)

    def add_force(self, stamp_ns: int, force):
        self._add_pair(stamp_ns, force, tip_first=False)

    def _add_pair(self, stamp_ns, value, tip_first):
        if stamp_ns < self._last_sample_ns:
            self.clear()
        if stamp_ns == self._last_sample_ns:
            return
        mine, other = ((self._pending_tip, self._pending_force) if tip_first
                       else (self._pending_force, self._pending_tip))
        partner = other.pop(stamp_ns, None)
        if partner is None:
            mine[stamp_ns] = np.asarray(value, float)
            if len(mine) > 1000:   # the other topic lost samples: forget the oldest
                for key in sorted(mine)[:500]:
                    del mine[key]
            return
        tip, force = (value, partner) if tip_first else (partner, value)
        for pending in (mine, other):   # samples older than this one never pair any more
            for key in [k for k in pending if k < stamp_ns]:
                del pending[key]
        self._samples.append((stamp_ns / NS, *tip, *force))
        self._last_sample_ns = stamp_ns

    def add_desired(self, stamp_ns: int, force):
        rows = self._desired.rows
        t = stamp_ns / NS
        if len(rows) and t < rows[-1, 0]:
            if t < rows[0, 0] - 1.0:   # far back: a new run
                self._desired.clear()
            else:                       # a late sample: keep the order (rare)
                keep = rows[rows[:, 0] < t].copy()
                later = rows[rows[:, 0] > t].copy()
                self._desired.clear()
                for row in (*keep, (t, *force), *later):
                    self._desired.append(row)
                return
        self._desired.append((t, *force))

    def add_horizon(self, stamp_ns: int, points):
        """A reference horizon: ``points`` [(absolute time ns, xyz), ...]."""
        if self._horizons and stamp_ns < self._horizons[-1][0] - NS:
            self._reference, self._horizons = {}, []
        for t_ns, xyz in points:
            self._reference[t_ns] = tuple(float(v) for v in xyz)
        if points:
            self._horizons.append((stamp_ns, max(t for t, _ in points)))
        self._reference_cache = None

    def set_algorithm(self, name: str, stamp_ns: int = -1):
        self.algorithms.append((stamp_ns, name))

    # -- output -----------------------------------------------------------------------------------

    @property
    def latest_time(self):
        """The newest sim time of any joint state or sample (s), None before any."""
        times = []
        if self._latest_joints is not None:
            times.append(self._latest_joints[0] / NS)
        if self._samples.n:
            times.append(self._samples.rows[-1, 0])
        return max(times) if times else None

    @property
    def start_time(self):
        times = []
        if self._joints.n:
            times.append(self._joints.rows[0, 0] / NS)
        if self._samples.n:
            times.append(self._samples.rows[0, 0])
        return min(times) if times else None

    def reference_points(self):
        """(times s, (M, 3)) of the merged reference, by time."""
        if self._reference_cache is None:
            keys = sorted(self._reference)
            self._reference_cache = (np.array(keys, float) / NS,
                                     np.array([self._reference[k] for k in keys], float)
                                     .reshape(-1, 3))
        return self._reference_cache

    def desired_at(self, times) -> np.ndarray:
        """(N, 3) F_D at ``times`` (the zero-order hold of the samples; zero before the first)."""
        rows = self._desired.rows
        times = np.atleast_1d(np.asarray(times, float))
        if not len(rows):
            return np.zeros((len(times), 3))
        index = np.searchsorted(rows[:, 0], times + 1e-12, side="right") - 1
        out = rows[np.clip(index, 0, None), 1:4].copy()
        out[index < 0] = 0.0
        return out

    def frame(self, t=None, window=5.0) -> Frame:
        """The frame at sim time ``t`` (s; None: the newest)."""
        latest = self.latest_time
        if t is None:
            t = latest if latest is not None else 0.0
        frame = Frame(t=float(t))
        t_ns = int(round(t * NS))
        joints = self._joints_at(t_ns)
        if joints is not None:
            frame.joints = dict(zip(self.joint_names, (float(v) for v in joints)))
        samples = self._samples.rows
        n = int(np.searchsorted(samples[:, 0], t + 1e-12, side="right")) if len(samples) else 0
        frame.desired = self.desired_at([t])[0]
        ref_t, ref_p = self.reference_points()
        known = self._reference_known_until(t_ns)
        frame.reference = ref_p[:int(np.searchsorted(ref_t, known + 1e-12, side="right"))]
        if n:
            rows = samples[:n]
            frame.tip, frame.force = rows[-1, 1:4].copy(), rows[-1, 4:7].copy()
            path = rows[path_sampling(n)]
            frame.path = path[:, 1:4]
            frame.path_force = np.linalg.norm(path[:, 4:7], axis=1)
            first = int(np.searchsorted(rows[:, 0], t - window, side="left"))
            shown = rows[first:][decimate(n - first)]
            frame.plot_t = shown[:, 0]
            desired = self.desired_at(shown[:, 0])
            frame.plot_force = force_along_desired(shown[:, 4:7], desired)
            frame.plot_desired = np.linalg.norm(desired, axis=1)
            if len(ref_t):
                reference = np.column_stack([np.interp(shown[:, 0], ref_t, ref_p[:, k])
                                             for k in range(3)])
                frame.plot_error = 1e3 * np.linalg.norm(shown[:, 1:4] - reference, axis=1)
            else:
                frame.plot_error = np.zeros(len(shown))
        frame.algorithm = self._algorithm_at(t_ns)
        return frame

    def _joints_at(self, t_ns):
        if not self._joint_history or not self._joints.n:
            return None if self._latest_joints is None else self._latest_joints[1]
        index = int(np.searchsorted(self._joints.rows[:, 0], t_ns, side="right")) - 1
        return self._positions.rows[max(index, 0)]

    def _reference_known_until(self, t_ns) -> float:
        """The last reference point time (s) of the horizons sent by t (every horizon when the
        buffer is live: they all came before its newest sample)."""
        known = [end for stamp, end in self._horizons if stamp <= t_ns]
        if not known and self._horizons:
            return -math.inf
        return max(known, default=math.inf) / NS

    def _algorithm_at(self, t_ns):
        current = None
        for stamp, name in self.algorithms:
            if stamp <= t_ns:
                current = name
        return current


# -- a recorded bag -----------------------------------------------------------------------------

VIEW_TOPICS = ("/joint_states", "/tip_pose", "/contact/wrench", "/reference/wrench",
               "/reference/trajectory", "/force_controller/active_algorithm",
               "/parameter_events", "/robot_description")
SURFACE_PARAMETERS = ("surface", "wall_x", "centre_y", "centre_z", "seam_y")


def stamp_ns(header) -> int:
    return header.stamp.sec * NS + header.stamp.nanosec


def horizon_points(msg):
    """[(absolute time ns, xyz)] of a trajectory_msgs/MultiDOFJointTrajectory (rclpy's or
    rosbags')."""
    t0 = stamp_ns(msg.header)
    out = []
    for point in msg.points:
        offset = point.time_from_start.sec * NS + point.time_from_start.nanosec
        tr = point.transforms[0].translation
        out.append((t0 + offset, (tr.x, tr.y, tr.z)))
    return out


def add_message(buffer: RunBuffer, topic: str, msg):
    """One message of a topic the view draws (rclpy's or rosbags' type) into ``buffer``; live and
    bag mode both feed it through here."""
    if topic == "/joint_states":
        buffer.add_joint_state(stamp_ns(msg.header), msg.name, msg.position)
    elif topic == "/tip_pose":
        p = msg.pose.position
        buffer.add_tip(stamp_ns(msg.header), (p.x, p.y, p.z))
    elif topic == "/contact/wrench":
        f = msg.wrench.force
        buffer.add_force(stamp_ns(msg.header), (f.x, f.y, f.z))
    elif topic == "/reference/wrench":
        f = msg.wrench.force
        buffer.add_desired(stamp_ns(msg.header), (f.x, f.y, f.z))
    elif topic == "/reference/trajectory":
        buffer.add_horizon(stamp_ns(msg.header), horizon_points(msg))
    else:
        raise ValueError(f"the view draws no {topic}")


@dataclass
class BagTimeline:
    """A bag read into a RunBuffer once, with what else the view takes from it."""

    path: Path
    buffer: RunBuffer
    start: float                 # first and last sim time of its samples (s)
    end: float
    description: str = None      # /robot_description (the URDF), if recorded
    sim_parameters: dict = None  # /puma_sim's surface parameters, if recorded
    parameters_source: str = ""  # where they came from, in words


def load_bag(path, sim_node="/puma_sim") -> BagTimeline:
    """Read a rosbag2 directory (``puma_launch --record``, ``puma_ros bag record --all``)."""
    from puma_force_control.tools.run_data import read_messages

    path = Path(path)
    messages = read_messages(path, VIEW_TOPICS)
    buffer = RunBuffer(joint_history=True)
    for msg in messages["/joint_states"]:
        add_message(buffer, "/joint_states", msg)
    # tips and forces in stamp order, as they came live: the buffer pairs them by stamp and keeps
    # only a bounded number of unpaired ones (all tips before all forces would lose all but those)
    samples = [(stamp_ns(m.header), 0, "/tip_pose", m) for m in messages["/tip_pose"]] + \
              [(stamp_ns(m.header), 1, "/contact/wrench", m) for m in messages["/contact/wrench"]]
    for _, _, topic, msg in sorted(samples, key=lambda s: s[:2]):
        add_message(buffer, topic, msg)
    for msg in sorted(messages["/reference/wrench"], key=lambda m: stamp_ns(m.header)):
        add_message(buffer, "/reference/wrench", msg)
    for msg in messages["/reference/trajectory"]:
        add_message(buffer, "/reference/trajectory", msg)
    laws = list(dict.fromkeys(m.data for m in messages["/force_controller/active_algorithm"]))
    if laws:   # latched Strings without a stamp: the laws the run had, in order
        buffer.set_algorithm(" -> ".join(laws))
    start, end = buffer.start_time, buffer.latest_time
    if start is None:
        raise ValueError(f"{path}: no /joint_states nor /tip_pose with /contact/wrench to show")
    description = (messages["/robot_description"][0].data
                   if messages["/robot_description"] else None)
    parameters, source = recorded_sim_parameters(path, messages["/parameter_events"], sim_node)
    return BagTimeline(path=path, buffer=buffer, start=start, end=end, description=description,
                       sim_parameters=parameters, parameters_source=source)


def recorded_sim_parameters(bag, parameter_events, sim_node="/puma_sim"):
    """The simulator's surface parameters recorded with a bag, and where from: its parameter
    events in the bag (declarations and changes), else a params file beside the bag
    (``params.yaml`` of an experiment run, the launcher's composed ``*.run.yaml``: its
    ``puma_sim`` and ``/**`` sections); (None, reason) if neither has them."""
    found = {}
    for event in parameter_events:
        if event.node != sim_node:
            continue
        for parameter in (*event.new_parameters, *event.changed_parameters):
            if parameter.name in SURFACE_PARAMETERS:
                found[parameter.name] = _parameter_value(parameter.value)
    if found:
        return found, f"{sim_node}'s parameter events in the bag"
    import yaml

    bag = Path(bag)
    for candidate in (bag.parent / f"{bag.name}.run.yaml", bag.parent / "params.yaml",
                      *sorted(bag.parent.glob("*.run.yaml"))):
        try:
            sections = yaml.safe_load(candidate.read_text()) or {}
        except (OSError, yaml.YAMLError):
            continue
        values = {}
        for name in ("/**", sim_node.lstrip("/"), sim_node):
            section = sections.get(name) if isinstance(sections, dict) else None
            if isinstance(section, dict):
                values.update({k: v for k, v in (section.get("ros__parameters") or {}).items()
                               if k in SURFACE_PARAMETERS})
        if values:
            return values, f"the run's params file {candidate}"
    return None, "no simulator parameters recorded with the bag"


def _parameter_value(value):
    """The Python value of an rcl_interfaces/ParameterValue (rosbags' message)."""
    kind = value.type
    return {1: value.bool_value, 2: value.integer_value, 3: value.double_value,
            4: value.string_value}.get(kind)


class Playback:
    """The bag timeline's clock: play / pause / speed / scrub over [start, end] (sim time s),
    driven by the wall clock (``now``: seconds, time.monotonic() when not given). At the end it
    pauses there; play then starts from the beginning again."""

    def __init__(self, start: float, end: float, speed=1.0, playing=True, now=None):
        self.start, self.end = start, end
        self.speed = speed
        self.playing = playing
        self._time = start
        self._since = _now(now)

    def time(self, now=None) -> float:
        if not self.playing:
            return self._time
        now = _now(now)
        t = self._time + (now - self._since) * self.speed
        if t >= self.end:
            self._time, self._since, self.playing = self.end, now, False
            return self.end
        return t

    def pause(self, now=None):
        now = _now(now)
        self._time = self.time(now)
        self._since = now
        self.playing = False

    def play(self, now=None):
        if self.playing:
            return
        if self._time >= self.end:
            self._time = self.start
        self._since = _now(now)
        self.playing = True

    def toggle(self, now=None):
        (self.pause if self.playing else self.play)(now)

    def seek(self, t: float, now=None):
        self._time = min(max(float(t), self.start), self.end)
        self._since = _now(now)

    def set_speed(self, speed: float, now=None):
        if not speed > 0.0:
            raise ValueError(f"speed must be positive, got {speed}")
        now = _now(now)
        self._time = self.time(now)
        self._since = now
        self.speed = speed


def _now(now):
    return time.monotonic() if now is None else now
