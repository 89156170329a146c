"""Active stiffness control (thesis section 3.1, fig. 3.1; modified joint-space form, fig. 5.3).

    X_D* = X_D - K_F F                                   (fig. 3.1, eq. 5.3)
    tau  = K_p (IK(X_D*) - theta) - K_v theta_dot + N    (eqs. 3.1, 5.2)

K_F (m/N) is the end-effector compliance; it acts on all three translational axes (F has no
tangential part on a frictionless surface). No desired force: the law only limits the contact
force, which settles where the servo, K_F and the environment balance (series springs). It has no
internal state, so a switch to it is not bumpless: the command jumps to what the law gives.

``two_sided_stiffness`` > 0 (added here, the thesis' chapter-6 proposal) makes it two-sided: out of
contact F is the contact spring of that stiffness extended beyond the surface estimated while in
contact (base.SurfaceSpring), so the law keeps acting after a contact loss.
"""
from puma_force_control.control.base import THESIS, ControlLaw, Gain, SurfaceSpring


class StiffnessControl(ControlLaw):
    name = "stiffness"
    GAINS = {
        # the thesis swept 0.0001 .. 0.01 and found the loop unstable above 0.01 (section 5.1);
        # larger values stay allowed so that the instability can be reproduced
        "k_f": Gain(1e-4, "compliance K_F (m/N): X_D* = X_D - K_F F (thesis: unstable above 0.01)",
                    0.0, 0.1, origin=THESIS,
                    note="fig. 5.12: k_F = 0.0001; swept to 0.01, 'over 0.01 ... unstable'"),
        "two_sided_stiffness": Gain(
            0.0, "k_SE assumed by the two-sided variant (N/m); 0 = one-sided (the thesis' law)",
            0.0, 1e9, note="chapter 6 proposes a two-sided law; the thesis' own is one-sided"),
    }

    def __init__(self, inner, **gains):
        self.spring = SurfaceSpring()
        super().__init__(inner, **gains)

    def _reset(self, state, measurement, reference, torque):
        self.spring.reset()

    def _step(self, state, measurement, reference, dt):
        force = measurement.force
        if self.gains["two_sided_stiffness"] > 0.0:
            force = self.spring.force(state.position, force, self.gains["two_sided_stiffness"])
        target = reference.position - self.gains["k_f"] * force  # eq. 5.3
        return self._position_step(state, reference, target)
