"""Hybrid impedance control (Anderson & Spong 1988; thesis 3.5, fig. 3.8, eq. 3.14).

    position subspace (I - S):  M_p e_p'' + D_p e_p' + K_p e_p = -(I - S) F        (Z_mp)
    force subspace S:           M_f e_f'' + D_f e_f'           = S (F_D - F)       (Z_mf)
    X_i = X_pi + X_fi = X_D + e_p + e_f                                            (3.14)
    tau = K_p (IK(X_i) - theta) - K_v theta_dot + N                                (5.2)

The thesis gives only the block diagram; the choice of the two target impedances follows
Anderson & Spong's duality argument: against a capacitive (spring) environment, the force
subspace impedance must be non-capacitive (no stiffness term) for the force to settle at F_D with
zero error, so Z_mf = M_f s + D_f acts on the force error (an admittance with integral action);
the position subspace keeps a full mass-spring-damper Z_mp (the impedance law's values), which
yields to tangential forces such as friction and is exactly X_D without them. Both are integrated
as deviations from X_D, so X_D's own motion passes through unchanged. Bumpless switch: X_i starts
at the X_D* that reproduces the last command and X_i' at the measured tip velocity.

Anti-windup (base.ControlLaw): Z_mf integrates the force error twice; while X_i is out of the
arm's reach, a force axis whose next e_f would move X_i further from X_D stops where it was, at
rest (e_f' = 0); the reach bounds e_f.
"""
from puma_force_control.control.base import ControlLaw, Gain, SecondOrderFilter

_LIKE_IMPEDANCE = "the thesis gives no values (fig. 3.8 only): Z_mp takes the impedance law's"


class HybridImpedanceControl(ControlLaw):
    name = "hybrid_impedance"
    INTEGRATING = True
    GAINS = {
        "position_wn": Gain(15.0, "natural frequency of Z_mp (rad/s), K_p = M_p wn^2", 0.1, 500.0,
                            note=_LIKE_IMPEDANCE),
        "position_zeta": Gain(0.8, "damping ratio of Z_mp", 0.0, 10.0, note=_LIKE_IMPEDANCE),
        "position_mass": Gain(1.0, "target inertia M_p of Z_mp (kg)", 1e-3, 1000.0,
                              note=_LIKE_IMPEDANCE),
        "force_mass": Gain(1.0, "target inertia M_f of Z_mf (kg)", 1e-3, 1000.0,
                           note="the thesis gives no values (fig. 3.8 only): unit M as impedance"),
        "force_damping": Gain(400.0, "target damping D_f of Z_mf (N s/m)", 1e-3, 1e6,
                              note="settles the force in about half a second on the wall"),
    }

    def __init__(self, inner, **gains):
        self.filter = SecondOrderFilter()
        super().__init__(inner, **gains)

    def _reset(self, state, measurement, reference, torque):
        if torque is None:
            self.filter.reset()
        else:
            self.filter.reset(self.inner.equivalent_target(state, torque) - reference.position,
                              state.tip_velocity - reference.velocity)

    def _step(self, state, measurement, reference, dt):
        g = self.gains
        s = reference.force_axes()
        p = 1.0 - s
        error = s * (reference.force - measurement.force)  # E = F_D - F on the force axes
        self.force_error = error
        mass = s * g["force_mass"] + p * g["position_mass"]
        wn, m_p = g["position_wn"], g["position_mass"]
        damping = s * g["force_damping"] + p * (2.0 * g["position_zeta"] * wn * m_p)
        stiffness = p * (wn * wn * m_p)
        # Z_mf on the force axes, Z_mp on the others
        before = self.filter.e
        e = self.filter.step(error - p * measurement.force, mass, damping, stiffness, dt)
        held = self._held(before, e - before, offset=before)
        if held is not None:  # anti-windup: Z_mf's integration held on the force axes
            e = self.filter.hold(held & (s > 0.0), before)
        return self._position_step(state, reference, reference.position + e)  # eq. 3.14
