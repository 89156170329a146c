"""Admittance control: a PID force compensator modifying the reference (thesis 3.3, fig. 3.4).

    E   = F_D - F                                     (fig. 3.4)
    X_f = S (k_p E + k_i int E dt + k_d dE/dt)        (3.10-3.12: X_f = int A E dt,
                                                       A(s) = k_d s^2 + k_p s + k_i)
    X_c = X_D + X_f                                   (fig. 3.4)
    tau = K_p (IK(X_c) - theta) - K_v theta_dot + N   (5.2)

S is the force selection (diagonal, 1 on the force-controlled axes): the other axes follow X_D.
A positive force error moves X_c along +F_D, i.e. further into the surface. Gains may differ per
world axis (``*_axes``): on the discontinuous surface the thesis needed other gains along u2
(section 5.3). The integrator stores k_i int E dt (metres), so retuning k_i live does not step
X_c; it is cleared on axes that leave the selection. Bumpless switch: the integrator starts so
that X_c equals the X_D* that reproduces the last command.

Anti-windup (base.ControlLaw): while X_c is out of the arm's reach (the inner loop keeps its last
valid joint target) the integrator takes no increment that moves X_c further from X_D; the
other sign (unwinding) goes on. The reach bounds it. (Without the rule a 200 N set-point puts X_c
out of reach at once, k_p E alone being 0.15 m, and the integrator winds on: the force stays at
the last reachable 15 N for seconds after the set-point is back at 5 N.)
"""
import numpy as np

from puma_force_control.control.base import THESIS, ControlLaw, Gain

_PER_AXIS = "section 5.3: other PID gains along u2 on the discontinuous surface"


class AdmittanceControl(ControlLaw):
    name = "admittance"
    INTEGRATING = True
    GAINS = {
        "kp": Gain(0.0008, "proportional gain k_p (m/N)", 0.0, 1.0, origin=THESIS,
                   note="fig. 5.42: k_p = 0.0008, k_i = 0.01 (planar surface)"),
        "ki": Gain(0.01, "integral gain k_i (m/(N s))", 0.0, 10.0, origin=THESIS,
                   note="fig. 5.42: k_p = 0.0008, k_i = 0.01 (planar surface)"),
        "kd": Gain(0.0, "derivative gain k_d (m s/N)", 0.0, 1.0,
                   note="the planar captions give no k_d (1e-7 on the discontinuous surface)"),
        "kp_axes": Gain((), "k_p per world axis x, y, z (m/N); empty: kp on all", 0.0, 1.0, True,
                        origin=THESIS, note=_PER_AXIS),
        "ki_axes": Gain((), "k_i per world axis (m/(N s)); empty: ki on all", 0.0, 10.0, True,
                        origin=THESIS, note=_PER_AXIS),
        "kd_axes": Gain((), "k_d per world axis (m s/N); empty: kd on all", 0.0, 1.0, True,
                        origin=THESIS, note=_PER_AXIS),
    }

    def _configure(self):
        self._kp, self._ki, self._kd = (self.axis_gain(k) for k in ("kp", "ki", "kd"))

    def _reset(self, state, measurement, reference, torque):
        s = reference.force_axes()
        error = s * (reference.force - measurement.force)
        self._error = error
        self._offset = np.zeros(3)
        if torque is None:
            self._integral = np.zeros(3)
        else:
            offset = self.inner.equivalent_target(state, torque) - reference.position
            self._integral = s * (offset - self._kp * error)

    def _step(self, state, measurement, reference, dt):
        s = reference.force_axes()
        error = s * (reference.force - measurement.force)  # E = F_D - F
        self._integral = s * self._integrate(self._integral, self._ki * error * dt,
                                             offset=self._offset)
        derivative = (error - self._error) / dt if dt > 0.0 else 0.0
        self._error = error
        self.force_error = error
        offset = self._kp * error + self._integral + self._kd * derivative  # X_f, eqs. 3.10-3.12
        self._offset = offset
        return self._position_step(state, reference, reference.position + offset)  # X_c (fig. 3.4)
