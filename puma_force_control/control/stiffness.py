"""Active stiffness control (thesis section 3.1, fig. 3.1; modified joint-space form, fig. 5.3).

    X_D* = X_D - K_F F                                   (fig. 3.1, eq. 5.3)
    tau  = K_p (IK(X_D*) - theta) - K_v theta_dot + N    (eqs. 3.1, 5.2)

K_F (m/N) is the end-effector compliance; it acts on all three translational axes (F has no
tangential part on a frictionless surface). No desired force: the law only limits the contact
force, which settles where the servo, K_F and the environment balance (series springs). It has no
internal state, so a switch to it is not bumpless: the command jumps to what the law gives.
"""
from puma_force_control.control.base import THESIS, ControlLaw, Gain


class StiffnessControl(ControlLaw):
    name = "stiffness"
    GAINS = {
        # the thesis swept 0.0001 .. 0.01 and found the loop unstable above 0.01 (section 5.1);
        # larger values stay allowed so that the instability can be reproduced
        "k_f": Gain(1e-4, "compliance K_F (m/N): X_D* = X_D - K_F F (thesis: unstable above 0.01)",
                    0.0, 0.1, origin=THESIS,
                    note="fig. 5.12: k_F = 0.0001; swept to 0.01, 'over 0.01 ... unstable'"),
    }

    def _step(self, state, measurement, reference, dt):
        target = reference.position - self.gains["k_f"] * measurement.force  # eq. 5.3
        return self._position_step(state, reference, target)
