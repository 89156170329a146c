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
