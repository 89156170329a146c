"""Hybrid position/force control (Raibert & Craig; thesis 3.4, fig. 3.5, modified as fig. 5.49).

    X_m    = (I - S) X + S X_D                           (fig. 5.49: the measured X, with the
                                                          force axes set to the desired ones)
    tau_pp = K_p (IK(X_D) - IK(X_m)) - K_v theta_dot + N  (fig. 5.49, eq. 5.2)
    E      = S (F_D - F)
    tau_pf = J^T (k_p E + k_i int E dt)                   (fig. 5.49: one PI in Cartesian space)
    tau    = tau_pp + tau_pf                              (3.13)

X_m zeroes the position error along the force-controlled axes, so the position loop leaves them
to the force loop, while its damping K_v theta_dot still acts on every axis. The PI has no force
feedforward, as in the thesis (with a small k_i an error remains for long, section 5.4). The
integrator stores k_i int E dt (N), so retuning k_i live does not step the command.

Until contact the law is plain position control toward X_D (fig. 5.50: "when the end-effector
is near the surface the slope of the motion to the surface decreases"); the thesis' tasks put the
path behind the surface, so the tip reaches it. ``approach_depth`` (added here, default 0) aims
that much further along the desired force, for a path on the undeformed surface, which position
control alone would only graze (a guarded move). Contact starts
when |S F| > ``contact_threshold_on`` and ends when |S F| has stayed below ``contact_threshold_off``
for ``contact_dwell`` seconds: the hysteresis and the dwell keep a bouncing tip from chattering
between the modes. On entering contact the PI starts from zero, a plain PI as the thesis' (its
overshoot and steady-error findings of section 5.4 come from that start). Only a runtime switch
to this law (``reset`` with the previous command) seeds the integrator bumplessly, where
tau_pp + tau_pf reproduces that command: the force axes of the wrench w with
J^T w = tau_prev - tau_pp, exact when that command held a static contact (N + J^T F).

Anti-windup (base.ControlLaw): |int| <= ``force_limit`` (max_contact_force) on every axis; while
the torque exceeds the torque limits because of the integrator's own share, it takes no
increment that pushes those joints further out; and while ControlCycle clamps F_D to
max_contact_force it does not climb toward the clamped set-point (the P path, k_p E, presses
about k_p / (1 + k_p) of it), since a PI without feedforward would hold that force for seconds
((1 + k_p) / k_i = 1.6 s per e-fold) once the set-point comes back down.
"""
import numpy as np

from puma_force_control.control.base import (THESIS, ControlLaw, Gain, clip, force_from_torque,
                                             force_influence, position_subspace_torque)


class HybridControl(ControlLaw):
    name = "hybrid"
    INTEGRATING = True
    GAINS = {
        "kp": Gain(10.0, "proportional gain of the force PI (N/N)", 0.0, 1000.0, origin=THESIS,
                   note="fig. 5.58: k_p = 10, k_i = 7"),
        "ki": Gain(7.0, "integral gain of the force PI (1/s)", 0.0, 1000.0, origin=THESIS,
                   note="fig. 5.58: k_p = 10, k_i = 7"),
        "contact_threshold_on": Gain(
            1.0, "|F| on the force axes that starts hybrid mode (N)", 0.0, 1000.0,
            note="the thesis switches 'as soon as the end-effector hits the surface'; a "
                 "threshold above the sensor's noise"),
        "contact_threshold_off": Gain(0.2, "|F| below which contact ends after the dwell (N)",
                                      0.0, 1000.0, note="hysteresis against chattering"),
        "contact_dwell": Gain(0.05, "time |F| must stay below the off threshold (s)", 0.0, 10.0,
                              note="a bouncing tip does not switch modes at every bounce"),
        "approach_depth": Gain(0.0, "before contact, aim this far past X_D along F_D (m)",
                               0.0, 0.1, origin=THESIS,
                               note="fig. 5.50: plain position control toward X_D before "
                                    "contact"),
    }

    @staticmethod
    def check_combination(gains):
        if gains["contact_threshold_off"] > gains["contact_threshold_on"]:
            return "contact_threshold_off must not exceed contact_threshold_on"
        return None

    def _reset(self, state, measurement, reference, torque):
        s = reference.force_axes()
        self._integral = np.zeros(3)
        self._below_since = None
        self.in_contact = self._force_along(s, measurement) > self.gains["contact_threshold_on"]
        if self.in_contact:
            self._start_integral(state, measurement, reference, s, torque)

    def _step(self, state, measurement, reference, dt):
        s = reference.force_axes()
        self.modified_position = reference.position
        error = s * (reference.force - measurement.force)  # E = F_D - F
        if self._update_contact(measurement.t, self._force_along(s, measurement)):
            self._integral = np.zeros(3)  # a plain PI from zero at first contact (section 5.4)
        # position control leaves no axis force-controlled: no force error to report
        self.force_error = error if self.in_contact else np.zeros(3)
        if self.in_contact:
            increment = self.gains["ki"] * error * dt
            # with F_D clamped the PI does not climb to it: it would hold that force for seconds
            against = reference.force if self.set_point_clamped else None
            integral = self._integrate(self._integral, increment, against=against,
                                       influence=lambda: force_influence(state))
            self._integral = s * clip(integral, self.force_limit)
            force = self.gains["kp"] * error + self._integral  # the Cartesian PI (fig. 5.49)
            tau_pp = position_subspace_torque(self.inner, state, reference, s)
            torque = tau_pp + state.jacobian[:3].T @ force  # tau = tau_pp + tau_pf (3.13)
        else:
            self._integral = np.zeros(3)
            push = s * reference.force
            magnitude = float(np.linalg.norm(push))
            target = reference.position
            if magnitude > 0.0:
                target = target + (self.gains["approach_depth"] / magnitude) * push
            self.modified_position = target
            torque = self.inner.torque(state, target, reference.rotation)
        return torque

    def _start_integral(self, state, measurement, reference, s, torque):
        """Integrator with which the command equals ``torque`` (or holds the measured F)."""
        if torque is None:
            force = measurement.force
        else:
            tau_pp = position_subspace_torque(self.inner, state, reference, s)
            force = force_from_torque(state, torque, tau_pp)
        start = force - self.gains["kp"] * s * (reference.force - measurement.force)
        self._integral = s * clip(start, self.force_limit)

    @staticmethod
    def _force_along(s, measurement):
        return float(np.linalg.norm(s * measurement.force))

    def _update_contact(self, t, magnitude) -> bool:
        """Hysteresis with dwell; True on the step that enters contact."""
        if not self.in_contact:
            self.in_contact = magnitude > self.gains["contact_threshold_on"]
            self._below_since = None
            return self.in_contact
        if magnitude >= self.gains["contact_threshold_off"]:
            self._below_since = None
        elif self._below_since is None:
            self._below_since = t
        elif t - self._below_since >= self.gains["contact_dwell"]:
            self.in_contact = False
        return False
