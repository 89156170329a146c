"""The controller's reference at its own sim time, from streamed horizons (ROS-free).

docs/architecture.md, "Reference streaming": trajectory horizons are lists of time-stamped points
(tip position, hand orientation C06, linear/angular velocity and acceleration, world); a newer
horizon replaces the overlapping part of the older ones, and a horizon of a single point means
"hold this pose from its stamp on". The desired force is a zero-order hold: each sample holds from
its stamp until the next one (no blend, so an axis switch such as the line task's u1 -> u2 at 3 s
is sharp), and the last one holds. A sample stamped 0 means "this force from now on" (the initial
or manual case): it covers every time until a stamped sample (t > 0) arrives, which ends that
state, so from then on coverage again needs a sample at or after t (the trajectory node's first
sample is stamped 0, its later ones are stamped).

Between two points the position is a quintic Hermite polynomial through p, v, a at both ends, and
the orientation is R(t) = exp(r(t)) R_0 with r a quintic Hermite on the rotation vector through
r(0) = 0, r(1) = log(R_1 R_0^T) and the angular velocity and acceleration at both ends (exact for
rotations about a fixed axis, such as the trajectory module's slerps; points are 10 ms apart).

Time t is *covered* when both parts are known there: t lies between two trajectory points (or
after a hold point), and a desired-force sample at or after t has arrived (or at or after the hold
point, or a "from now on" sample not yet followed by a stamped one). The controller answers a
joint state only when its time is covered, so in lockstep the data never depend on message
timing. Times are handled in integer
nanoseconds, so stamps on the simulator's grid compare exactly.
"""
import bisect
import math

import numpy as np

from puma_force_control.control.base import Reference
from puma_force_control.rotations import matrix_log

NS = 1_000_000_000
# Quintic Hermite basis: row k holds the tau^k coefficients of the basis functions for
# (p0, h v0, h^2 a0, h^2 a1, h v1, p1).
_HERMITE = np.array([
    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.5, 0.0, 0.0, 0.0],
    [-10.0, -6.0, -1.5, 0.5, -4.0, 10.0],
    [15.0, 8.0, 1.5, -1.0, 7.0, -15.0],
    [-6.0, -3.0, -0.5, 0.5, -3.0, 6.0],
])


def to_ns(t: float) -> int:
    return int(round(t * NS))


class Waypoint:
    """One trajectory point: pose and rates at ``t_ns`` (arrays, world)."""

    __slots__ = ("t_ns", "position", "rotation", "velocity", "angular_velocity", "acceleration",
                 "angular_acceleration")

    def __init__(self, t_ns, position, rotation, velocity=None, angular_velocity=None,
                 acceleration=None, angular_acceleration=None):
        self.t_ns = int(t_ns)
        self.position = np.asarray(position, float)
        self.rotation = np.asarray(rotation, float)
        self.velocity = _vector(velocity)
        self.angular_velocity = _vector(angular_velocity)
        self.acceleration = _vector(acceleration)
        self.angular_acceleration = _vector(angular_acceleration)


class _Segment:
    """Polynomial coefficients of one interval, position and rotation vector stacked (6 x 6)."""

    __slots__ = ("t0_ns", "h", "R0", "coefficients")

    def __init__(self, a: Waypoint, b: Waypoint):
        self.t0_ns = a.t_ns
        self.h = h = (b.t_ns - a.t_ns) / NS
        self.R0 = a.rotation
        r1 = matrix_log(b.rotation @ a.rotation.T)
        zero = np.zeros(3)
        ends = np.array([
            np.concatenate((a.position, zero)),
            h * np.concatenate((a.velocity, a.angular_velocity)),
            h * h * np.concatenate((a.acceleration, a.angular_acceleration)),
            h * h * np.concatenate((b.acceleration, b.angular_acceleration)),
            h * np.concatenate((b.velocity, b.angular_velocity)),
            np.concatenate((b.position, r1)),
        ])
        self.coefficients = _HERMITE @ ends

    def evaluate(self, t_ns):
        """(value, first, second derivative) rows of the stacked (p, r) at t_ns."""
        tau = (t_ns - self.t0_ns) / NS / self.h
        t2, t3 = tau * tau, tau * tau * tau
        h, h2 = self.h, self.h * self.h
        powers = np.array([
            [1.0, tau, t2, t3, t3 * tau, t3 * t2],
            [0.0, 1.0 / h, 2.0 * tau / h, 3.0 * t2 / h, 4.0 * t3 / h, 5.0 * t3 * tau / h],
            [0.0, 0.0, 2.0 / h2, 6.0 * tau / h2, 12.0 * t2 / h2, 20.0 * t3 / h2],
        ])
        return powers @ self.coefficients


class ReferenceBuffer:
    """Merges trajectory horizons and desired-force samples; answers Reference at time t."""

    def __init__(self):
        self._points = []     # Waypoint, strictly increasing t_ns
        self._times = []      # their t_ns, for bisect
        self._hold = False    # the last horizon was a single point: hold it from its stamp on
        self._segment_cache = {}
        self._force_times = []
        self._forces = []
        self._force_from_now_on = False

    # -- input -----------------------------------------------------------------------------------
    def add_trajectory(self, points):
        """A horizon: Waypoints in increasing time; replaces what overlaps it; one point = hold."""
        if not points:
            return
        # validate before touching the buffer: a refused horizon leaves it as it was
        for before, after in zip(points, points[1:]):
            if after.t_ns <= before.t_ns:
                raise ValueError("trajectory points must have strictly increasing times")
        first = points[0].t_ns
        keep = bisect.bisect_left(self._times, first)
        del self._points[keep:]
        del self._times[keep:]
        for point in points:
            self._points.append(point)
            self._times.append(point.t_ns)
        self._hold = len(points) == 1
        self._segment_cache = {k: v for k, v in self._segment_cache.items() if k + 1 < keep}

    def add_force(self, t_ns: int, force):
        """A desired-force sample F_D(t) (world), held until the next one; t_ns = 0 means "from now
        on" until the first stamped sample, which ends that state."""
        force = np.asarray(force, float)
        if t_ns == 0:
            self._force_times, self._forces = [0], [force]
            self._force_from_now_on = True
            return
        self._force_from_now_on = False
        keep = bisect.bisect_left(self._force_times, t_ns)
        del self._force_times[keep:]
        del self._forces[keep:]
        self._force_times.append(int(t_ns))
        self._forces.append(force)

    def prune(self, t: float):
        """Forget what lies entirely before t (the controller's time only moves forward)."""
        t_ns = to_ns(t)
        drop = bisect.bisect_right(self._times, t_ns) - 1
        if drop > 0:
            del self._points[:drop]
            del self._times[:drop]
            self._segment_cache = {k - drop: v for k, v in self._segment_cache.items() if k >= drop}
        drop = bisect.bisect_right(self._force_times, t_ns) - 1
        if drop > 0:
            del self._force_times[:drop]
            del self._forces[:drop]

    # -- queries ---------------------------------------------------------------------------------
    def covers(self, t: float) -> bool:
        return self.covers_trajectory(t) and self.covers_force(t)

    def covers_trajectory(self, t: float) -> bool:
        t_ns = to_ns(t)
        if not self._times or t_ns < self._times[0]:
            return False
        return self._hold or t_ns <= self._times[-1]

    def covers_force(self, t: float) -> bool:
        if not self._force_times:
            return False
        if self._force_from_now_on:
            return True
        needed = to_ns(t)
        if self._hold and self._times:
            needed = min(needed, self._times[-1])
        return self._force_times[-1] >= needed

    def sample(self, t: float, selection=None) -> Reference:
        """The reference at t (ValueError if t is not covered)."""
        if not self.covers(t):
            raise ValueError(f"reference does not cover t = {t:.6f} s")
        t_ns = to_ns(t)
        return self._sample(t_ns, self._force_at(t_ns), selection)

    def _sample(self, t_ns, force, selection):
        i = bisect.bisect_right(self._times, t_ns) - 1
        if i == len(self._points) - 1:
            last = self._points[-1]
            if self._hold:
                return Reference(last.position, last.rotation, force=force, selection=selection)
            return Reference(last.position, last.rotation, last.velocity, last.acceleration,
                             last.angular_velocity, last.angular_acceleration, force, selection)
        segment = self._segment_cache.get(i)
        if segment is None:
            segment = self._segment_cache[i] = _Segment(self._points[i], self._points[i + 1])
        (value, rate, rate2) = segment.evaluate(t_ns)
        rotation = _exp_times(value[3:], segment.R0)
        return Reference(value[:3], rotation, rate[:3], rate2[:3], rate[3:], rate2[3:], force,
                         selection)

    def has_reference(self) -> bool:
        """Whether any trajectory point and desired-force sample has come."""
        return bool(self._times) and bool(self._force_times)

    def end_time(self) -> float:
        """The time of the last trajectory point (s)."""
        return self._times[-1] / NS

    def sample_held(self, t: float, selection=None) -> Reference:
        """The reference at t if covered; else the reference held where the known one ends (real
        time, inputs late): the trajectory at t if it covers t, else its nearest point's pose
        at rest (the last one once the horizon ran dry), and the desired force of the newest
        sample up to t. ValueError if there is none yet (``has_reference``)."""
        if self.covers(t):
            return self.sample(t, selection)
        if not self.has_reference():
            raise ValueError("no reference yet")
        t_ns = to_ns(t)
        force = self._force_at(t_ns)
        if self.covers_trajectory(t):
            return self._sample(t_ns, force, selection)
        point = self._points[-1] if t_ns > self._times[-1] else self._points[0]
        return Reference(point.position, point.rotation, force=force, selection=selection)

    def force_at(self, t_ns: int):
        """The desired force held at t_ns (None before any sample)."""
        return self._force_at(t_ns) if self._forces else None

    def _force_at(self, t_ns):
        times = self._force_times
        j = bisect.bisect_right(times, t_ns) - 1
        return self._forces[max(j, 0)]  # zero-order hold (before the first sample: the first)


def _vector(v):
    return np.zeros(3) if v is None else np.asarray(v, float)


def _exp_times(w, R0) -> np.ndarray:
    """exp(w) R0 (Rodrigues), in scalar math: this runs every control cycle."""
    x, y, z = float(w[0]), float(w[1]), float(w[2])
    angle2 = x * x + y * y + z * z
    if angle2 < 1e-24:
        return R0
    angle = math.sqrt(angle2)
    a = math.sin(angle) / angle
    b = (1.0 - math.cos(angle)) / angle2
    R = np.array([
        [1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y],
        [b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x],
        [b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)],
    ])
    return R @ R0
