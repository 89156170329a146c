"""Stability limits of the force laws in contact: the exact sampled-data theory, and the bisection
that measures them in simulation.

A digital controller's sample time T is what limits the force gains (thesis section 5.1: "as the
K_F parameter increased over 0.01 ... system becomes unstable"). The prediction here is exact for
the linearised contact loop along the surface normal, sampled and held as the code runs it:

Plant (continuous, SI units: m, s, kg, N)
    x is the tip's penetration along the normal n (into the surface), v = dx/dt, on the contact
    spring k_SE of sensor and environment in series (eq. 4.16; 4975 N/m by default) with the
    optional contact damping c (puma_sim's ``contact.damping``, 0 by default):

        m x'' = u - k_SE x - c v,        F = k_SE x + c v  (the F/T reading, tool compensated)

    m is the arm's effective mass at the tip along n, 1 / (n^T J_v M^-1 J_v^T n) (``tip_mass``).
    u is the inner loop's force along n (control/base.py, eqs. 5.2-5.7: K_p = wn^2 M,
    K_v = 2 zeta wn M): in Cartesian terms u = m (wn^2 (x_c - x) - 2 zeta wn v), mass-scaled,
    with x_c the law's modified reference along n.

Sampling (control/cycle.py, tools/inprocess.py, puma_sim lockstep)
    The controller reads the state (x_k, v_k) and F_k of t_k = k T, computes u_k once, and the
    simulator holds it for the whole period (``SimWorld.step_control``): a zero-order hold with
    no further sample of delay (lockstep answers state k with the torque applied over
    [t_k, t_k+1]). The servo's velocity feedback -2 zeta wn v_k is sampled and held too. The
    plant is discretised exactly over T: exp([A B; 0 0] T) = [Phi Gamma; 0 I].

Laws (deviation variables about the contact equilibrium; each update as the code does it)
    stiffness (control/stiffness.py)   x_c,k = -K_F F_k
    admittance (control/admittance.py) I_k+1 = I_k + k_i T E_k;  E_k = -F_k (F_D constant);
                                       x_c,k = k_p E_k + I_k+1 + k_d (E_k - E_k-1) / T
                                       (the integrator's new value acts in the same cycle)
    hybrid, in contact (control/hybrid.py, fig. 5.49): the position subspace leaves the normal
                                       to the force loop but its damping acts:
                                       u_k = -2 zeta wn m v_k + k_p E_k + I_k+1, I_k+1 as above
                                       (the PI's force goes straight through J^T: not
                                       mass-scaled, so this limit depends on m)
    impedance (control/impedance.py, eq. 3.6) the target filter on e = X_I - X_D with unit-free
                                       K = M wn_i^2, D = 2 zeta_i wn_i M, integrated as
                                       base.SecondOrderFilter does (semi-implicit Euler):
                                       e'_k+1 = e'_k + T (-F_k / M - 2 zeta_i wn_i e'_k - wn_i^2 e_k),
                                       e_k+1 = e_k + T e'_k+1;  x_c,k = e_k+1

    The closed loop z_k+1 = A_cl z_k (plant and law state) is stable while its spectral radius
    rho(A_cl) < 1; a critical gain is where rho crosses 1 (a scan from the stable end, then a
    root of log rho in log gain; no closed form). A perturbation then grows or decays as
    rho^k = exp(k T log rho): ``growth_rate`` = log(rho) / T (1/s).

Assumptions, and what the model leaves out
    * The tip stays in contact (F > 0: the spring is one-sided, so a response that loses
      contact, e.g. the impedance law's bounce after an impact, is outside the model, as is the
      impact itself).
    * ``ContactLoop`` (one axis): the servo acts on the tip as m (wn^2 dx - 2 zeta wn v), exact
      for a diagonal joint mass matrix only. The inner loop scales K_p, K_v by M's diagonal (eqs.
      5.6-5.7), and on the PUMA at the line task's wall pose that makes the servo 3.5x stiffer
      along u1 than m wn^2 (m = 3.7 kg there). ``ArmContactLoop`` has it: the whole arm
      linearised at a pose (state dtheta, dtheta'; the full M, K_p = wn^2 diag(M), J, the IK
      linearised), the same laws closed around it. The report and the maps use the arm loop at
      the bisections' start pose; the tangential axes and the orientation are in it, the change
      of N = G + C qd within a period is not.
    * Converged physics: the continuous plant, as the simulator approaches with its physics
      substeps (one semi-implicit Euler step per period moves every boundary, issue 18).
    * The F/T reading is ideal: no noise, no low-pass, and the tool-inertia compensation exact
      (the simulator's sensor and the controller difference the tool's velocity over the same
      control period; with a sensor differencing over a physics substep instead, the mismatch
      m_t (a_substep - a_period) feeds back and lowers the K_F limit).
    * Hybrid: in-contact mode only; the mode switch (the PI restarts from zero at first contact),
      the force clamp and the anti-windup are nonlinear and left out. Stiffness and impedance:
      the one-sided laws (``two_sided_stiffness`` 0) in contact.

For K_F the 1-D limit hardly depends on m (the servo is mass-scaled and wn^2 K_F k_SE >>
k_SE / m): 0.01266 at 1 ms, 0.00623 at 2 ms, 0.00408 at 3 ms for m = 2 to 5 kg; the arm loop at
the line task's wall pose gives 0.0135 / 0.0068 / 0.0046: the thesis' "unstable over 0.01"
(section 5.1) at T = 1 ms. The integrators' limits depend on the servo's lag (admittance k_i: the
arm loop 0.30 / 0.32 / 0.33 m/(N s), nearly independent of T; the 1-D loop 0.08-0.09), and the
hybrid's on m (its PI force goes through J^T unscaled). The old closed form
wn T sqrt(1 + K_F k_SE) = 1 (0.080, 0.020, 0.0087 m/N) is kept as ``stiffness_approximation``
for comparison only: it is 2-6x too high.

``bisect`` measures a limit: each probe is a full simulation judged stable or not
(``analysis.instability``), bisected in log space between a stable and an unstable gain.
"""
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.optimize import brentq

# The arm's effective mass at the tip along u1 at the line task's wall pose (the thesis PUMA with
# its 1 kg tool: 3.67-3.73 kg; ``tip_mass`` computes it for a pose). Used where no pose is given.
DEFAULT_TIP_MASS = 3.7
THEORY = "exact ZOH eigenvalues of the 1-D contact loop"
ARM_THEORY = "exact ZOH eigenvalues of the arm's contact loop, linearised at the wall pose"


POSITION, FORCE = "position", "force"  # a law's output: the modified reference x_c, or a force f


@dataclass(frozen=True)
class ContactLoop:
    """The sampled 1-D contact loop's constants (see the module docstring); SI units."""

    period: float                 # T (s)
    k_se: float                   # contact stiffness k_SE (N/m)
    mass: float = DEFAULT_TIP_MASS  # effective tip mass m along the normal (kg)
    wn: float = 50.0              # inner loop natural frequency (rad/s)
    zeta: float = 0.8             # inner loop damping ratio
    damping: float = 0.0          # contact damping c (N s/m)

    def __post_init__(self):
        for name in ("period", "k_se", "mass", "wn"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{type(self).__name__}.{name} must be positive and finite, "
                                 f"got {value}")
        for name in ("zeta", "damping"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{type(self).__name__}.{name} must be >= 0 and finite, "
                                 f"got {value}")

    def continuous(self):
        """(A, B, C_F) of z' = A z + B u, F = C_F z; z = (x, v), u the held force (N)."""
        m = self.mass
        a = np.array([[0.0, 1.0], [-self.k_se / m, -self.damping / m]])
        return a, np.array([[0.0], [1.0 / m]]), np.array([self.k_se, self.damping])

    def servo(self, mode):
        """(K_z, b) of the held command u_k = K_z z_k + b o_k for a law output o_k: x_c
        (POSITION: u = m (wn^2 (x_c - x) - 2 zeta wn v)) or the hybrid's force f (FORCE:
        u = f - 2 zeta wn m v, the position subspace leaving the normal to the force loop)."""
        m, wn, zeta = self.mass, self.wn, self.zeta
        if mode == POSITION:
            return np.array([[-m * wn * wn, -2.0 * zeta * wn * m]]), np.array([[m * wn * wn]])
        return np.array([[0.0, -2.0 * zeta * wn * m]]), np.array([[1.0]])

    def plant(self, mode):
        """(P, G, C_F) of z_k+1 = P z_k + G o_k, F_k = C_F z_k: the plant discretised exactly
        over T (exp([A B; 0 0] T) = [Phi Gamma; 0 I], the zero-order hold) with the held
        servo's own feedback closed."""
        return _sampled(self.continuous(), self.servo(mode), self.period)


def _sampled(continuous, servo, period):
    a, b, c_f = continuous
    k_z, b_o = servo
    n, r = b.shape
    augmented = np.zeros((n + r, n + r))
    augmented[:n, :n], augmented[:n, n:] = a, b
    e = expm(augmented * period)
    phi, gamma = e[:n, :n], e[:n, n:]
    return phi + gamma @ k_z, gamma @ b_o, c_f


@dataclass(frozen=True)
class ArmContactLoop:
    """The same sampled loop on the whole arm, linearised at joint angles ``q``: state
    (dtheta, dtheta'), M dtheta'' = tau - J_v^T n F, F = n^T (k_SE J_v dtheta + c J_v dtheta'),
    tau held over T from the joint servo K_p = wn^2 diag(M), K_v = 2 zeta wn diag(M) (eqs.
    5.6-5.7, as control/base.py builds it: the diagonal of M only), the law's x_c reaching the
    joints through the linearised IK, J^-1 (n x_c, 0). Gravity and Coriolis terms (N,
    compensated) and the orientation's own loop are in; N's change within a period is left out.
    ``model``: the PumaModel protocol plus ``mass_matrix``."""

    model: object
    q: tuple
    normal: tuple
    period: float
    k_se: float
    wn: float = 50.0
    zeta: float = 0.8
    damping: float = 0.0

    def _arrays(self):
        q = np.asarray(self.q, float)
        n = np.asarray(self.normal, float)
        n = n / np.linalg.norm(n)
        jacobian = np.asarray(self.model.jacobian(q), float)
        if jacobian.shape[0] != jacobian.shape[1]:
            raise ValueError("ArmContactLoop needs a square Jacobian (a non-redundant arm)")
        mass = np.asarray(self.model.mass_matrix(q), float)
        diagonal = np.asarray(self.model.mass_matrix_diagonal(q), float)
        return n, jacobian, mass, diagonal

    def continuous(self):
        n, jacobian, mass, _ = self._arrays()
        dof = mass.shape[0]
        row = n @ jacobian[:3]  # dx_n / dtheta
        minv = np.linalg.inv(mass)
        a = np.zeros((2 * dof, 2 * dof))
        a[:dof, dof:] = np.eye(dof)
        a[dof:, :dof] = -minv @ np.outer(row, self.k_se * row)
        a[dof:, dof:] = -minv @ np.outer(row, self.damping * row)
        b = np.vstack((np.zeros((dof, dof)), minv))
        return a, b, np.concatenate((self.k_se * row, self.damping * row))

    def servo(self, mode):
        n, jacobian, _, diagonal = self._arrays()
        kp = np.diag(self.wn ** 2 * diagonal)
        kv = np.diag(2.0 * self.zeta * self.wn * diagonal)
        to_joints = np.linalg.solve(jacobian, np.concatenate((n, np.zeros(3))))  # J^-1 (n, 0)
        if mode == POSITION:
            return np.hstack((-kp, -kv)), (kp @ to_joints)[:, None]
        # X_m = (I - S) X + S X_D: the position error along n is dropped (fig. 5.49)
        dropped = np.outer(to_joints, n @ jacobian[:3])
        return np.hstack((-kp @ (np.eye(len(diagonal)) - dropped), -kv)), \
            (jacobian[:3].T @ n)[:, None]

    def plant(self, mode):
        return _sampled(self.continuous(), self.servo(mode), self.period)


@dataclass(frozen=True)
class DiscreteLaw:
    """A law's discrete update on the force reading F_k, in the order the code runs it:

        xi_k+1 = Al xi_k + Bl F_k,        o_k = Ck xi_k + Cn xi_k+1 + D F_k

    (xi: the law's state; o: its output along the normal, x_c (POSITION) or f (FORCE),
    in deviation from the equilibrium)."""

    mode: str
    Al: np.ndarray
    Bl: np.ndarray
    Ck: np.ndarray
    Cn: np.ndarray
    D: float

    def step(self, xi, force):
        """(xi_k+1, o_k): the same update on numbers."""
        xi = np.asarray(xi, float)
        new = self.Al @ xi + self.Bl * force
        return new, float(self.Ck @ xi + self.Cn @ new + self.D * force)


def stiffness_law(period, k_f) -> DiscreteLaw:
    """X_c = X_D - K_F F (control/stiffness.py, eq. 5.3)."""
    empty = np.zeros(0)
    return DiscreteLaw(POSITION, np.zeros((0, 0)), empty, empty, empty, -float(k_f))


def admittance_law(period, kp, ki, kd=0.0) -> DiscreteLaw:
    """The PID of control/admittance.py; xi = (I, E_k-1), E = -F about F_D."""
    t = float(period)
    return DiscreteLaw(POSITION, np.diag([1.0, 0.0]), np.array([-ki * t, -1.0]),
                       np.array([0.0, -kd / t]),   # -k_d E_k-1 / T
                       np.array([1.0, 0.0]),       # I_k+1 = I_k + k_i T E_k acts in this cycle
                       -(kp + kd / t))             # (k_p + k_d / T) E_k


def hybrid_law(period, kp, ki) -> DiscreteLaw:
    """The Cartesian PI of control/hybrid.py in contact; xi = (I), in newtons."""
    return DiscreteLaw(FORCE, np.eye(1), np.array([-ki * period]), np.zeros(1), np.ones(1),
                       -float(kp))


def impedance_law(period, mass, wn=15.0, zeta=0.8) -> DiscreteLaw:
    """The target filter of control/impedance.py as base.SecondOrderFilter integrates it
    (semi-implicit Euler); xi = (e, e')."""
    t = float(period)
    # e'_k+1 = (1 - 2 zeta wn T) e'_k - wn^2 T e_k - T F_k / M;  e_k+1 = e_k + T e'_k+1
    velocity = np.array([-wn ** 2 * t, 1.0 - 2.0 * zeta * wn * t])
    al = np.vstack((np.array([1.0, 0.0]) + t * velocity, velocity))
    return DiscreteLaw(POSITION, al, np.array([-t * t / mass, -t / mass]), np.zeros(2),
                       np.array([1.0, 0.0]), 0.0)


def closed_loop(loop, law: DiscreteLaw) -> np.ndarray:
    """A_cl of (z_k+1, xi_k+1) = A_cl (z_k, xi_k), ``loop`` a ContactLoop or ArmContactLoop."""
    return _closed(loop.plant(law.mode), law)


def _closed(plant, law: DiscreteLaw) -> np.ndarray:
    p, g, c_f = plant
    g = g[:, 0]
    feedback = (law.Cn @ law.Bl if law.Al.size else 0.0) + law.D  # d o_k / d F_k
    top = p + np.outer(g, feedback * c_f)
    if not law.Al.size:
        return top
    right = np.outer(g, law.Ck + law.Cn @ law.Al)
    return np.block([[top, right], [np.outer(law.Bl, c_f), law.Al]])


def spectral_radius(matrix) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


def growth_rate(loop, law: DiscreteLaw) -> float:
    """log(rho) / T (1/s): the dominant mode's exponential growth (< 0: it decays)."""
    return math.log(spectral_radius(closed_loop(loop, law))) / loop.period


# gain -> (law, the gain's search range, increasing: unstable as it grows)
PREDICTED_GAINS = {
    "stiffness.k_f": ("stiffness", (1e-7, 1.0), True),
    "admittance.kp": ("admittance", (1e-7, 1.0), True),
    "admittance.ki": ("admittance", (1e-6, 1e3), True),
    "hybrid.kp": ("hybrid", (1e-3, 1e4), True),
    "hybrid.ki": ("hybrid", (1e-3, 1e7), True),
    "impedance.mass": ("impedance", (1e-5, 1e4), False),
}
_HYBRID = ("in-contact PI only: the mode switch (the PI restarts from zero at the first contact), "
           "the force clamp and the anti-windup are left out")
# where the linear model does not describe what the campaign measures ("" : it does)
MODEL_LIMITS = {
    "stiffness.k_f": "",
    "admittance.kp": "",
    "admittance.ki": "",
    "hybrid.kp": _HYBRID,
    "hybrid.ki": _HYBRID,
    "impedance.mass": "the linear loop's limit; the measured one is the bounce after the impact "
                      "(contact losses of the one-sided contact: nonlinear, outside the model)",
}


def law_for(gain, value, controller: dict, period) -> DiscreteLaw:
    """The DiscreteLaw with ``gain`` = ``value``, the law's other gains from the flat
    force_controller parameters ``controller`` (the laws' defaults where it has none)."""
    g = {**controller, gain: value}
    law = PREDICTED_GAINS[gain][0]
    if law == "stiffness":
        return stiffness_law(period, float(g.get("stiffness.k_f", 1e-4)))
    if law == "admittance":
        return admittance_law(period, float(g.get("admittance.kp", 0.0008)),
                              float(g.get("admittance.ki", 0.01)),
                              float(g.get("admittance.kd", 0.0)))
    if law == "hybrid":
        return hybrid_law(period, float(g.get("hybrid.kp", 10.0)), float(g.get("hybrid.ki", 7.0)))
    return impedance_law(period, float(g.get("impedance.mass", 1.0)),
                         float(g.get("impedance.wn", 15.0)), float(g.get("impedance.zeta", 0.8)))


def critical_value(rho_of, low, high, increasing=True, points_per_decade=8, guess=None) -> float:
    """The gain in [low, high] where ``rho_of(gain)`` first crosses 1 coming from the stable end
    (``increasing``: low is that end), located to 1e-9 relative; nan if rho stays on one side
    (never unstable in the range, or unstable already at the stable end). ``guess``: a nearby
    critical value (e.g. of the neighbouring point of a swept boundary), tried first within a
    factor 1.25 either side."""
    if not (0.0 < low < high):
        raise ValueError(f"need 0 < low < high, got {low}, {high}")
    if guess is not None and math.isfinite(guess) and low < guess < high:
        ends = (max(low, guess / 1.25), min(high, guess * 1.25))
        stable_end, unstable_end = ends if increasing else ends[::-1]
        if rho_of(stable_end) < 1.0 <= rho_of(unstable_end) and rho_of(
                low if increasing else high) < 1.0:
            return math.exp(brentq(lambda g: math.log(rho_of(math.exp(g))), math.log(ends[0]),
                                   math.log(ends[1]), xtol=1e-12, rtol=1e-10))
    count = max(2, int(math.log10(high / low) * points_per_decade) + 1)
    grid = np.linspace(math.log(low), math.log(high), count)
    if not increasing:
        grid = grid[::-1]

    def f(log_gain):
        return math.log(rho_of(math.exp(log_gain)))

    previous = grid[0]
    if f(previous) >= 0.0:
        return float("nan")
    for value in grid[1:]:
        if f(value) >= 0.0:
            a, b = sorted((previous, value))
            return math.exp(brentq(f, a, b, xtol=1e-12, rtol=1e-10))
        previous = value
    return float("nan")


def predicted_gain(gain, controller: dict, loop, guess=None) -> float:
    """``gain``'s critical value on ``loop`` (a ContactLoop or ArmContactLoop; the other gains
    from the flat force_controller parameters ``controller``), from the exact sampled-data
    theory of the module docstring; nan where the loop is stable over the whole search range,
    or unstable at its stable end."""
    if gain not in PREDICTED_GAINS:
        raise ValueError(f"no prediction for {gain!r} (known: {', '.join(PREDICTED_GAINS)})")
    _, (low, high), increasing = PREDICTED_GAINS[gain]
    plants = {}

    def rho(value):
        law = law_for(gain, value, controller, loop.period)
        if law.mode not in plants:
            plants[law.mode] = loop.plant(law.mode)  # once per search: the plant has no gain
        return spectral_radius(_closed(plants[law.mode], law))

    return critical_value(rho, low, high, increasing, guess=guess)


def contact_loop(controller: dict, period, k_se, mass=DEFAULT_TIP_MASS, arm=None) -> object:
    """The loop of the flat force_controller parameters ``controller`` (inner_loop.wn, .zeta):
    an ArmContactLoop if ``arm`` = (model, q, normal) is given, else the 1-D ContactLoop."""
    wn = float(controller.get("inner_loop.wn", 50.0))
    zeta = float(controller.get("inner_loop.zeta", 0.8))
    if arm is not None:
        model, q, normal = arm
        return ArmContactLoop(model, tuple(float(v) for v in q), tuple(float(v) for v in normal),
                              float(period), float(k_se), wn, zeta)
    return ContactLoop(float(period), float(k_se), float(mass), wn, zeta)


def critical_gain(gain, controller: dict, period, k_se, mass=DEFAULT_TIP_MASS, arm=None,
                  guess=None) -> tuple:
    """(value, how) of ``gain``'s predicted critical value for the flat force_controller
    parameters ``controller`` at control period ``period`` (s) on the contact stiffness ``k_se``
    (N/m): on the 1-D loop of tip mass ``mass`` (kg), or the whole arm linearised at ``arm`` =
    (model, q, normal) (a redundant arm: the 1-D loop of its tip mass there); (nan, "") for a gain
    the theory does not cover. ``how`` names the model
    (and, after a semicolon, what it leaves out). ``guess``: see ``critical_value``."""
    if gain not in PREDICTED_GAINS:
        return float("nan"), ""
    if arm is not None:
        model, q, normal = arm
        jacobian = np.asarray(model.jacobian(np.asarray(q, float)))
        if jacobian.shape[0] != jacobian.shape[1]:  # a redundant arm: its tip mass on one axis
            arm, mass = None, tip_mass(model, q, normal)
    loop = contact_loop(controller, period, k_se, mass, arm)
    how = THEORY if arm is None else ARM_THEORY
    how += f"; {MODEL_LIMITS[gain]}" if MODEL_LIMITS[gain] else ""
    return predicted_gain(gain, controller, loop, guess), how


def tip_mass(model, q, normal) -> float:
    """The arm's effective mass at the tip along ``normal`` at joint angles ``q`` (kg):
    1 / (n^T J_v M^-1 J_v^T n), with the model's full mass matrix."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    jv = np.asarray(model.jacobian(q))[:3]
    inverse = jv @ np.linalg.solve(np.asarray(model.mass_matrix(q)), jv.T)
    return float(1.0 / (n @ inverse @ n))


def stiffness_approximation(wn, period, k_se) -> float:
    """The old closed form, K_F with wn T sqrt(1 + K_F k_SE) = 1 (m/N); nan when wn T >= 1.

    An approximation kept for comparison (2-6x above the exact limit): predictions use
    ``predicted_gain``."""
    x = 1.0 / (wn * period)
    return (x * x - 1.0) / k_se if x > 1.0 else float("nan")


def bisect(stable, low, high, iterations=6, increasing=True):
    """(last stable, first unstable) gain between ``low`` and ``high`` (log-space bisection).

    ``stable(gain) -> bool``; ``increasing``: the loop loses stability as the gain grows (False:
    as it shrinks, e.g. a target mass). Raises ValueError if the ends do not bracket a boundary.
    """
    good, bad = (low, high) if increasing else (high, low)
    if not stable(good):
        raise ValueError(f"unstable already at {good:g}")
    if stable(bad):
        raise ValueError(f"still stable at {bad:g}")
    for _ in range(iterations):
        mid = math.sqrt(good * bad)
        if stable(mid):
            good = mid
        else:
            bad = mid
    return good, bad


def series_stiffness(k_s, k_e) -> float:
    """k_SE of the sensor and the environment in series (eq. 4.16)."""
    return 1.0 / (1.0 / k_s + 1.0 / k_e)
