"""Implicit force control (thesis 3.4, fig. 3.7): no force feedback.

    X_D* = X_D + (C_servo + I / k_E) S F_D,   C_servo = J_v K_p^-1 J_v^T     (fig. 3.7)
    tau  = K_p (IK(X_D*) - theta) - K_v theta_dot + N                         (5.2)

The thesis only says that the position is commanded "based on the predefinition of position for
a desired force", with K_p giving the arm a known stiffness. Here X_D is taken on the undeformed
surface and the reference is pushed into it by the deflection that the desired force causes in
the two springs in series: the environment (``stiffness``, the assumed k_E) and the servo, whose
tip compliance C_servo follows from K_p and the Jacobian at each cycle (linearised). The steady
force is F_D exactly when k_E is right; otherwise F = F_D (C + 1/k_assumed) / (C + 1/k_true)
along the normal. No internal state: a switch to this law is not bumpless.
"""
from puma_force_control.control.base import ControlLaw, Gain
from puma_force_control.geometry import CONTACT_STIFFNESS

# the simulator's default sensor and environment in series (eq. 4.16)
DEFAULT_STIFFNESS = CONTACT_STIFFNESS


class ImplicitForceControl(ControlLaw):
    name = "implicit_force"
    GAINS = {
        "stiffness": Gain(DEFAULT_STIFFNESS,
                          "assumed contact stiffness k_E, sensor and environment in series (N/m)",
                          1.0, 1e9, note="the simulator's k_SE (eq. 4.16); fig. 3.7 gives none"),
    }
    TASK_SETTINGS = {
        "surface_offset": Gain(0.0, "the path lies this far behind the surface (m)", -0.1, 0.1,
                               note="X_D on the undeformed surface: the law pushes the reference "
                               "in by the deflection F_D causes (fig. 3.7), an overrun would add "
                               "to it"),
    }

    def _step(self, state, measurement, reference, dt):
        s = reference.force_axes()
        desired = s * reference.force
        # the deflection F_D causes in the servo and the contact in series (fig. 3.7)
        push = self.inner.compliance(state) @ desired + desired / self.gains["stiffness"]
        self.force_error = desired - s * measurement.force  # reported only: no force feedback
        return self._position_step(state, reference, reference.position + push)
