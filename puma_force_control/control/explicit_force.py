"""Force-based explicit force control (thesis 3.4, fig. 3.6), in the force subspace of fig. 5.49.

    E      = S (F_D - F)                                        (fig. 3.6)
    f      = S F_D + k_p E + k_i int E dt + k_d dE/dt - k_v S X'  (PID, feedforward, damping)
    tau    = tau_pp + J^T f                                     (3.13)

tau_pp is the position subspace loop of the hybrid law (X_m: position error zero along the force
axes, K_v theta_dot damping everywhere). Unlike ``hybrid`` the force loop is always on, so in free
space the tip moves toward the surface at the speed the damping allows (k_v plus the servo's
K_v); the integrator is clamped to +-``integral_limit`` so that this approach does not wind it up.
The integrator stores k_i int E dt (N). Bumpless switch: it starts where the command reproduces
the previous torque: the force axes of the wrench w with J^T w = tau_prev - (the rest of
the command), exact when the previous law held a static contact (tau_prev = N + J^T F).

Anti-windup (base.ControlLaw), besides the clamp: while the torque exceeds the torque limits
because of the integrator's own share, it takes no increment that pushes those joints further
out; and while the command pulls on the surface the tool presses (S F_D . f < 0 with S F_D . F >
0: a contact cannot pull) it does not wind further down. Without that rule a set-point drop
(100 -> 5 N) yanks the tool off the wall, the integrator winds to -20 N meanwhile, and re-contact
takes a second.
"""
import numpy as np

from puma_force_control.control.base import (
    ControlLaw,
    Gain,
    clip,
    force_from_torque,
    force_influence,
    position_subspace_torque,
)

_NONE = "the thesis gives no values (fig. 3.6 only); these settle in about a second on the wall"


class ExplicitForceControl(ControlLaw):
    name = "explicit_force"
    INTEGRATING = True
    GAINS = {
        "kp": Gain(1.0, "proportional gain on the force error (N/N)", 0.0, 1000.0, note=_NONE),
        "ki": Gain(5.0, "integral gain on the force error (1/s)", 0.0, 1000.0, note=_NONE),
        "kd": Gain(0.0, "derivative gain on the force error (s)", 0.0, 10.0, note=_NONE),
        "kv": Gain(50.0, "velocity damping along the force axes (N s/m)", 0.0, 1e5,
                   note="damps the free-space approach the always-on force loop drives"),
        "integral_limit": Gain(30.0, "anti-windup clamp of the integral term (N)", 0.0, 1e4,
                               note="twice F_D: the approach does not wind the integral up"),
    }

    def _reset(self, state, measurement, reference, torque):
        s = reference.force_axes()
        error = s * (reference.force - measurement.force)
        self._error = error
        self._integral = np.zeros(3)
        self._pulling = None
        if torque is not None:
            rest = self._torque(state, reference, s, error, 0.0)[0]
            force = force_from_torque(state, torque, rest)
            limit = self.gains["integral_limit"]
            self._integral = s * clip(force, limit)

    def _step(self, state, measurement, reference, dt):
        s = reference.force_axes()
        error = s * (reference.force - measurement.force)  # E = F_D - F
        limit = self.gains["integral_limit"]
        increment = self.gains["ki"] * error * dt
        integral = self._integrate(self._integral, increment, against=self._pulling,
                                   influence=lambda: force_influence(state))
        self._integral = s * clip(integral, limit)
        derivative = (error - self._error) / dt if dt > 0.0 else 0.0
        self._error = error
        self.force_error = error
        self.modified_position = reference.position
        torque, force = self._torque(state, reference, s, error, derivative)
        # a command that pulls on the surface the tool presses is beyond what a contact can give
        pressing = s * reference.force
        self._pulling = (-pressing if float(force @ pressing) < 0.0
                         and float(measurement.force @ pressing) > 0.0 else None)
        return torque

    def _torque(self, state, reference, s, error, derivative):
        """(tau, the force command f)."""
        g = self.gains
        force = (s * reference.force + g["kp"] * error + self._integral + g["kd"] * derivative
                 - g["kv"] * s * state.tip_velocity)  # fig. 3.6
        tau_pp = position_subspace_torque(self.inner, state, reference, s)
        return tau_pp + state.jacobian[:3].T @ force, force  # tau = tau_pp + tau_pf (3.13)

