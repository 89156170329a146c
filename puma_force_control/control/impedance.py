"""Position-based second order impedance control (thesis section 3.2, fig. 3.3, eq. 3.6).

    M X_I'' + D X_I' + K X_I = -F + M X_D'' + D X_D' + K X_D,  X_I(0) = X_D(0)   (3.6)
    tau = K_p (IK(X_I) - theta) - K_v theta_dot + N                                (5.2)

With e = X_I - X_D, eq. 3.6 is M e'' + D e' + K e = -F: that is what is integrated, so X_I is
exactly X_D without contact whatever the reference's acceleration. The target impedance is
given as a second order system (section 5.2): K = M wn^2, D = 2 zeta wn M, zeta = 0.8,
wn = 15 rad/s (also 6). The thesis writes (M s^2 + D s + K)^-1 "considered as a second order
system", i.e. with unit M: ``mass`` = 1 kg. With it the tip bounces off the wall (the filter,
kicked by the impact force, pulls X_I back faster than the tip came in: the thesis' chapter-6
finding); ``mass`` = 20 kg (added here) makes the filter slow enough to hold the contact. Steady state in contact:
e = -F/K, so the force is Hogan's series-spring result with the servo's own compliance added.
Bumpless switch: X_I starts at the X_D* that reproduces the last command and X_I' at the
measured tip velocity.

``two_sided_stiffness`` > 0 (added here, the thesis' chapter-6 proposal): out of contact the
filter is driven by the contact spring of that stiffness extended beyond the surface estimated
while in contact (base.SurfaceSpring), so it pulls X_I back toward the surface instead of
relaxing freely after a contact loss.
"""
from puma_force_control.control.base import (THESIS, ControlLaw, Gain, SecondOrderFilter,
                                             SurfaceSpring)


class ImpedanceControl(ControlLaw):
    name = "impedance"
    GAINS = {
        "wn": Gain(15.0, "target impedance natural frequency (rad/s), K = M wn^2", 0.1, 500.0,
                   origin=THESIS, note="section 5.2: 'omega_n is selected as 15, 6 rad/s'"),
        "zeta": Gain(0.8, "damping ratio of the target impedance, D = 2 zeta wn M", 0.0, 10.0,
                     origin=THESIS, note="section 5.2: 'zeta is selected as 0.8'"),
        "mass": Gain(1.0, "target inertia M (kg); the thesis' unit M (20 kg holds the contact)",
                     1e-3, 1000.0, origin=THESIS,
                     note="section 5.2: (Ms^2 + Ds + K)^-1 'considered as a second order "
                          "system', i.e. unit M"),
        "two_sided_stiffness": Gain(
            0.0, "k_SE assumed by the two-sided variant (N/m); 0 = one-sided (the thesis' law)",
            0.0, 1e9, note="chapter 6 proposes a two-sided law; the thesis' own is one-sided"),
    }

    def __init__(self, inner, **gains):
        self.filter = SecondOrderFilter()
        self.spring = SurfaceSpring()
        super().__init__(inner, **gains)

    def _configure(self):
        g = self.gains
        self._m = g["mass"]
        self._d = 2.0 * g["zeta"] * g["wn"] * g["mass"]
        self._k = g["wn"] ** 2 * g["mass"]

    def _reset(self, state, measurement, reference, torque):
        self.spring.reset()
        if torque is None:
            self.filter.reset()  # X_I(0) = X_D(0), X_I'(0) = X_D'(0) (3.6)
        else:
            self.filter.reset(self.inner.equivalent_target(state, torque) - reference.position,
                              state.tip_velocity - reference.velocity)

    def _step(self, state, measurement, reference, dt):
        force = measurement.force
        if self.gains["two_sided_stiffness"] > 0.0:
            force = self.spring.force(state.position, force, self.gains["two_sided_stiffness"])
        e = self.filter.step(-force, self._m, self._d, self._k, dt)  # eq. 3.6
        return self._position_step(state, reference, reference.position + e)
