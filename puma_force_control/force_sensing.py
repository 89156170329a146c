"""From the wrist F/T reading to F, the force the tool applies to the environment (ROS-free).

The sensor (frame ``ft_sensor``: origin at the wrist flange, axes of DH frame 6) measures the
wrench the tool exerts on it, in its own axes. Newton for the tool (mass m_t, centre of mass
acceleration a_c, gravity g, contact force on the tool -F at the tip) gives, in world,

    R f_s = m_t (g - a_c) - F

so the controller's F (world, tool on environment: +15 N along u1 presses the wall x = 0.6 m) is
the reading rotated into world, minus the tool's weight and inertial force computed from the
model, with the sign changed:

    F = m_t (g - a_c) - R f_s

R is C06 from the model's forward kinematics (the sensor has the hand's axes). The weight alone
(a_c = 0) is the static tool gravity compensation. The inertial part matters here: the wrist is
light, so a torque step shakes the 1 kg tool by tens of m/s^2, and a force law fed those tens of
newtons pushes back harder, a loop through the sensor that the admittance gains make unstable.
a_c is the finite difference of the tool's centre-of-mass velocity between consecutive joint
states, v_c = v_tip + w x R (c - d) from the tip twist J qd (c: centre of mass, d: tip, both in
the sensor frame), which is how the simulator's sensor model defines it.

A sensor that low-passes its reading (``lowpass_hz``, a first-order filter, as the simulator's
``ft_lowpass_hz``) filters the tool's weight and inertial force with the contact force. The model
term must then pass the same filter (in the sensor frame, as the sensor applies it) before it is
subtracted: unfiltered, the difference m_t (a_c - filtered a_c) reads as contact force, hundreds of
newtons in a fast move, and feeds back through the law.
"""
import math

import numpy as np


class ToolCompensation:
    """F/T force reading (sensor frame, includes the tool's weight and inertia) -> F in world."""

    def __init__(self, model, tip_offset, lowpass_hz=0.0):
        self.mass = float(model.tool_mass)
        self.gravity = np.asarray(model.gravity, float)
        self.com_from_tip = np.asarray(model.tool_com, float) - np.asarray(tip_offset, float)
        if not (math.isfinite(lowpass_hz) and lowpass_hz >= 0.0):
            raise ValueError(f"lowpass_hz must be >= 0, got {lowpass_hz}")
        self.lowpass_hz = float(lowpass_hz)
        self._last = None      # (t, v_c) of the previous state
        self._filtered = None  # the model term through the sensor's low-pass, sensor frame

    def __call__(self, rotation, force_sensor, com_acceleration=None, dt=0.0):
        """F (3,) in world; ``rotation`` is C06, ``com_acceleration`` a_c (None: at rest), ``dt``
        the time since the previous reading (for the low-pass)."""
        apparent = self.gravity if com_acceleration is None else self.gravity - com_acceleration
        model = self.mass * apparent
        if self.lowpass_hz > 0.0:
            local = rotation.T @ model
            if self._filtered is None:
                self._filtered = local
            else:
                alpha = 1.0 - math.exp(-2.0 * math.pi * self.lowpass_hz * dt)
                self._filtered = self._filtered + alpha * (local - self._filtered)
            return rotation @ (self._filtered - np.asarray(force_sensor, float))
        return model - rotation @ np.asarray(force_sensor, float)

    def com_acceleration(self, t, rotation, twist):
        """a_c from the tip twist (6,) at time t and the previous call's (zero on the first)."""
        wx, wy, wz = twist[3], twist[4], twist[5]
        rx, ry, rz = rotation @ self.com_from_tip
        # v_tip + w x r, written out: np.cross costs more than the rest of this method
        velocity = twist[:3] + np.array([wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx])
        last, self._last = self._last, (t, velocity)
        if last is None or t <= last[0]:
            return np.zeros(3)
        return (velocity - last[1]) / (t - last[0])

    def reset(self):
        """Forget the previous state (after a gap in the joint states)."""
        self._last = None
        self._filtered = None


class ForceTare:
    """Zeroing (taring) the compensated reading F: a real F/T sensor reads a bias after mounting
    that drifts with temperature, and a real setup tares it at rest before contact.

    The offset is F's at rest, kept in the sensor frame (a sensor bias turns with the sensor; F =
    m_t g - R f_s makes it minus the reading's bias) and subtracted from F after the tool
    compensation: F_tared = F - R offset. ``observe`` takes every
    compensated, untared reading with the joint speeds; a sample is *at rest* when
    max |qd| <= ``max_speed`` (rad/s) and |F_tared| <= ``max_force`` (N: above a plausible
    mounting bias, below a contact the laws hold; the simulator's contact is unknown here).

    * ``tare()`` (the node's ``~/zero_ft_sensor``): the offset becomes the mean of the last
      ``samples`` readings at rest (the trailing run of them; fewer if the arm came to rest more
      recently), so the call is answered at once. Refused, with the reason, when there is no
      reading yet, when the last sample is moving or above ``max_force``, or while a desired
      force is applied (``pressing``: the law runs with |F_D| > 0).
    * ``at_start`` (parameter ``tare_at_start``): the first ``samples`` readings of the run, while
      they are at rest, tare automatically: from the first sample on, the offset is the running
      mean of those so far (so the law never sees the untared first reading); it is frozen at
      ``samples`` readings or at the first one moving or above ``max_force``, whichever comes
      first. Nothing happens if the first reading is not at rest.
    """

    def __init__(self, samples=50, max_force=10.0, max_speed=0.01, at_start=False):
        self.configure(samples, max_force, max_speed, at_start)
        self.offset = np.zeros(3)      # sensor frame (N)
        self.tares = 0                 # successful tares (service and automatic)
        self._rest = []                # sensor-frame readings of the current run at rest
        self._last = None              # (|F_tared|, max|qd|) of the last sample
        self._auto = bool(at_start)    # the automatic tare is still collecting
        self._auto_count = 0
        self.pressing = False

    def configure(self, samples=None, max_force=None, max_speed=None, at_start=None):
        """Change the rule's numbers (None: keep); ValueError for bad ones."""
        if samples is not None:
            if int(samples) != samples or samples < 1:
                raise ValueError(f"tare samples must be a whole number >= 1, got {samples}")
            self.samples = int(samples)
        for name, value in (("max_force", max_force), ("max_speed", max_speed)):
            if value is not None:
                if not (math.isfinite(value) and value > 0.0):
                    raise ValueError(f"tare {name} must be positive, got {value}")
                setattr(self, name, float(value))
        if at_start is not None:
            self.at_start = bool(at_start)

    def __call__(self, rotation, force):
        """F (world) with the offset removed."""
        return force - rotation @ self.offset

    def observe(self, rotation, force, qd):
        """Take one compensated, untared reading F (world) at joint speeds qd; returns F tared."""
        speed = float(np.max(np.abs(qd))) if len(qd) else 0.0
        local = rotation.T @ np.asarray(force, float)
        tared = force - rotation @ self.offset
        magnitude = math.sqrt(float(tared @ tared))
        at_rest = speed <= self.max_speed and magnitude <= self.max_force
        if self._auto:
            if at_rest and self.at_start:
                self._auto_count += 1
                previous = self.offset if self._auto_count > 1 else np.zeros(3)
                self.offset = previous + (local - previous) / self._auto_count
                tared = force - rotation @ self.offset
                magnitude = math.sqrt(float(tared @ tared))
                if self._auto_count == 1:
                    self.tares += 1
            if not at_rest or not self.at_start or self._auto_count >= self.samples:
                self._auto = False
        self._last = (magnitude, speed)
        if at_rest:
            self._rest.append(local)
            if len(self._rest) > self.samples:
                del self._rest[0]
        else:
            self._rest.clear()
        return tared

    def tare(self):
        """(success, message): set the offset from the readings at rest (see the class)."""
        if self._last is None:
            return False, "no F/T reading yet: the controller has had no joint state with its sample"
        magnitude, speed = self._last
        if speed > self.max_speed:
            return False, (f"moving: max |qd| = {speed:.3g} rad/s > tare_max_speed "
                           f"{self.max_speed:g} rad/s; tare at rest")
        if magnitude > self.max_force:
            return False, (f"in contact: |F| = {magnitude:.3g} N > tare_max_force "
                           f"{self.max_force:g} N; tare out of contact")
        if self.pressing:
            return False, "a desired force is applied (the law is pressing): tare before contact"
        if not self._rest:
            return False, "no reading at rest yet"
        # _rest holds untared readings: the mean is the new offset whatever the old one was
        self.offset = np.mean(self._rest, axis=0)
        self.tares += 1
        self._auto = False
        x, y, z = self.offset
        return True, (f"tared: offset ({x:.4g}, {y:.4g}, {z:.4g}) N in the sensor frame, the mean "
                      f"of {len(self._rest)} readings at rest")
