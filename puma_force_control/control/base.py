"""What every law shares: the core's data types, the joint-space inner loop, the law base class.

Conventions (docs/architecture.md):

* ``Measurement.force`` is F, the force the tool applies to the environment, in ``world``, with
  the tool's weight already removed (``puma_force_control.force_sensing``). +15 N along u1
  presses the wall at x = 0.6 m; the contact wrench on the robot is -F.
* The force-controlled axes are a diagonal selection over the three translational axes of
  ``world``: ``Reference.force_axes()`` is its diagonal, 1 where force is controlled. This is
  I - S in the thesis' notation (its S has s_j = 0 on force-controlled axes, section 3.4); the
  laws' docstrings write it S, diag(s) with s = ``force_axes()``. By default they are the non-zero
  axes of the desired force F_D. Orientation is always
  position-controlled: the laws modify only the translational part of the reference.
* Every law is ``reset(measurement, reference, torque=None)`` then
  ``step(measurement, reference, dt) -> tau (6,)``. ``torque`` is the command the previous law
  sent: a law with internal state starts from the state that reproduces it (bumpless switch).
  Laws without internal state (stiffness, implicit_force) switch in with whatever step their
  own command implies.

The model is any object with the ``PumaModel`` protocol: ``fk(q) -> (p, R)``,
``ik(p, R, q_near) -> q`` (ValueError if unreachable), ``jacobian(q)`` (6x6, linear rows first),
``mass_matrix_diagonal(q)``, ``nonlinear_torque(q, qd)`` (G + C qd).
"""
import math
from dataclasses import dataclass, field
from typing import ClassVar, Optional

import numpy as np

from puma_force_control.rotations import rotation_error

TWO_PI = 2.0 * math.pi
# |F_D,i| above this makes axis i force-controlled.
FORCE_AXIS_EPS = 1e-9
ERROR_MAPPINGS = ("ik", "jacobian_inverse")
_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


def _zero3():
    return _ZERO3  # shared and read-only: no allocation per message


@dataclass
class Measurement:
    """The robot's state at sim time ``t``; ``force`` is F in world (see module docstring)."""

    t: float
    q: np.ndarray
    qd: np.ndarray
    force: np.ndarray = field(default_factory=_zero3)


@dataclass
class Reference:
    """Desired tip pose, its derivatives and the desired force F_D at one instant, all in world."""

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray = field(default_factory=_zero3)
    acceleration: np.ndarray = field(default_factory=_zero3)
    angular_velocity: np.ndarray = field(default_factory=_zero3)
    angular_acceleration: np.ndarray = field(default_factory=_zero3)
    force: np.ndarray = field(default_factory=_zero3)
    # diagonal of the force selection (1 = force-controlled); None: the non-zero axes of ``force``
    selection: Optional[np.ndarray] = None

    def force_axes(self) -> np.ndarray:
        if self.selection is not None:
            return self.selection
        return (np.abs(self.force) > FORCE_AXIS_EPS).astype(float)


class ArmState:
    """The model quantities of one control cycle, computed once and shared by loop and law."""

    __slots__ = ("q", "qd", "kp", "kv", "bias", "_model", "_pose", "_jacobian")

    def __init__(self, model, q, qd, wn, zeta):
        self._model = model
        self.q = q
        self.qd = qd
        m = model.mass_matrix_diagonal(q)  # eqs. 5.6-5.7 take M diagonal
        self.kp = (wn * wn) * m  # K_p = wn^2 M (5.7)
        self.kv = (2.0 * zeta * wn) * m  # K_v = 2 zeta wn M (5.6)
        self.bias = model.nonlinear_torque(q, qd)  # N = G + C qd (fig. 3.1)
        self._pose = None  # FK and J on demand: the IK mapping alone needs neither
        self._jacobian = None

    @property
    def position(self) -> np.ndarray:
        if self._pose is None:
            self._pose = self._model.fk(self.q)
        return self._pose[0]

    @property
    def rotation(self) -> np.ndarray:
        if self._pose is None:
            self._pose = self._model.fk(self.q)
        return self._pose[1]

    @property
    def jacobian(self) -> np.ndarray:
        if self._jacobian is None:
            self._jacobian = self._model.jacobian(self.q)
        return self._jacobian

    @property
    def tip_velocity(self) -> np.ndarray:
        return self.jacobian[:3] @ self.qd


def task_to_joints(J, v) -> np.ndarray:
    """J^-1 v for a square J, else the least-norm solution J^+ v (a redundant arm); raises
    np.linalg.LinAlgError where J is singular."""
    if J.shape[0] == J.shape[1]:
        return np.linalg.solve(J, v)
    if np.linalg.matrix_rank(J) < J.shape[0]:
        raise np.linalg.LinAlgError("singular Jacobian")
    return J.T @ np.linalg.solve(J @ J.T, v)


def wrap_angles(d: np.ndarray) -> np.ndarray:
    """Joint differences wrapped to [-pi, pi)."""
    return (d + math.pi) % TWO_PI - math.pi


class JointSpaceInnerLoop:
    """The modified position loop of the thesis (eqs. 5.2-5.7), shared by all seven laws.

    tau = K_p (theta_D* - theta) - K_v theta_dot + N(theta, theta_dot), with theta_D* the joint
    angles of the modified Cartesian reference X_D*. ``error_mapping`` chooses how the Cartesian
    reference reaches joint space:

    * ``ik``: theta_D* = IK(X_D*, near theta), compared in joint space (eq. 5.3), the thesis'
      modification, which it finds more robust for large errors;
    * ``jacobian_inverse``: theta_D* - theta = J^-1 (X_D* - X), with the 6-vector pose error
      (position, rotation vector), the classic mapping of fig. 3.1.

    An unreachable reference (IK fails, or J is singular) keeps the last valid theta_D*;
    ``failures`` counts these cycles so the node can report them.
    """

    def __init__(self, model, wn=50.0, zeta=0.8, error_mapping="ik"):
        self.model = model
        self.failures = 0
        self._last_target = None
        self.configure(wn, zeta, error_mapping)

    def configure(self, wn=None, zeta=None, error_mapping=None):
        wn = self.wn if wn is None else float(wn)
        zeta = self.zeta if zeta is None else float(zeta)
        error_mapping = self.error_mapping if error_mapping is None else error_mapping
        if not (math.isfinite(wn) and wn > 0.0 and math.isfinite(zeta) and zeta >= 0.0):
            raise ValueError(f"inner loop needs wn > 0 and zeta >= 0, got wn={wn}, zeta={zeta}")
        if error_mapping not in ERROR_MAPPINGS:
            raise ValueError(f"error_mapping must be one of {ERROR_MAPPINGS}, "
                             f"got {error_mapping!r}")
        self.wn, self.zeta, self.error_mapping = wn, zeta, error_mapping

    def observe(self, q, qd) -> ArmState:
        return ArmState(self.model, q, qd, self.wn, self.zeta)

    def joint_error(self, state: ArmState, p_target, R_target, p_measured=None) -> np.ndarray:
        """theta_D* - theta; ``p_measured`` replaces the measured tip position (fig. 5.49)."""
        if self.error_mapping == "ik":
            target = self._ik(p_target, R_target, state.q)
            if target is None:
                target = state.q if self._last_target is None else self._last_target
            else:
                self._last_target = target
            measured = state.q
            if p_measured is not None:
                # theta_m = IK(X_m) (fig. 5.49); unreachable X_m cannot happen near a reachable X
                measured = self._ik(p_measured, state.rotation, state.q)
                if measured is None:
                    measured = state.q
            return wrap_angles(target - measured)  # eq. 5.2
        p_from = state.position if p_measured is None else p_measured
        error = np.concatenate((p_target - p_from, rotation_error(R_target, state.rotation)))
        try:
            delta = task_to_joints(state.jacobian, error)
        except np.linalg.LinAlgError:
            self.failures += 1
            if self._last_target is None:
                return np.zeros_like(state.q)
            return wrap_angles(self._last_target - state.q)
        self._last_target = state.q + delta
        return delta

    def torque(self, state: ArmState, p_target, R_target, p_measured=None) -> np.ndarray:
        """tau = K_p (theta_D* - theta) - K_v theta_dot + N (eqs. 5.2, 5.4)."""
        error = self.joint_error(state, p_target, R_target, p_measured)
        return state.kp * error - state.kv * state.qd + state.bias

    def hold_torque(self, state: ArmState, q_hold) -> np.ndarray:
        """Gravity compensation and PD to fixed joint angles (the node's hold on stale inputs)."""
        return state.kp * wrap_angles(q_hold - state.q) - state.kv * state.qd + state.bias

    def equivalent_target(self, state: ArmState, torque) -> np.ndarray:
        """The tip position X_D* whose loop torque is ``torque`` at this state (bumpless switch).

        Inverts tau = K_p dtheta - K_v theta_dot + N for dtheta, then maps it back with the
        current mapping: FK(theta + dtheta) for ik, X + J dtheta for jacobian_inverse.
        """
        delta = (np.asarray(torque, float) + state.kv * state.qd - state.bias) / state.kp
        if self.error_mapping == "ik":
            return self.model.fk(state.q + delta)[0]
        return state.position + state.jacobian[:3] @ delta

    def compliance(self, state: ArmState) -> np.ndarray:
        """Translational compliance of the servo at the tip, J_v K_p^-1 J_v^T (3x3, m/N)."""
        Jv = state.jacobian[:3]
        return (Jv / state.kp) @ Jv.T

    def _ik(self, p, R, q_near):
        try:
            return self.model.ik(p, R, q_near)
        except ValueError:
            self.failures += 1
            return None


THESIS, ADDED = "thesis", "added here"


@dataclass(frozen=True)
class Gain:
    """A tunable gain: default, description (with unit), allowed range, and where the default
    comes from.

    ``per_axis`` gains are 3-vectors over world x, y, z that override the scalar gain of the same
    name without the ``_axes`` suffix; an empty vector means "use the scalar". ``origin`` is
    THESIS (the default is the thesis' value) or ADDED (chosen here), ``note`` the quote or the
    reason; the report and config/controller_<law>.yaml label every default with them.
    """

    default: object
    description: str
    low: float = 0.0
    high: float = math.inf
    per_axis: bool = False
    origin: str = ADDED
    note: str = ""

    def check(self, value) -> Optional[str]:
        """None if ``value`` is acceptable, else the reason why not."""
        if self.per_axis and not isinstance(value, (list, tuple)):
            return f"must be a list of 3 numbers (x, y, z) or empty, got {value!r}"
        values = list(value) if self.per_axis else [value]
        if self.per_axis and len(values) not in (0, 3):
            return f"needs 3 values (x, y, z) or none, got {len(values)}"
        for v in values:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                return f"must be a number, got {v!r}"
            if math.isnan(v):
                return "must not be NaN"
            if not self.low <= v <= self.high:
                return f"{v} is outside [{self.low}, {self.high}]"
        return None


# The inner loop's gains (eqs. 5.6-5.7), shared by every law.
INNER_LOOP_GAINS = {
    "wn": Gain(50.0, "inner joint loop natural frequency (rad/s), K_p = wn^2 M (eq. 5.7)",
               0.1, 1000.0, origin=THESIS, note="section 5.1: 'omega_n is selected as 50 rad/s'"),
    "zeta": Gain(0.8, "inner joint loop damping ratio, K_v = 2 zeta wn M (eq. 5.6)", 0.0, 10.0,
                 origin=THESIS, note="section 5.1: 'zeta is selected as 0.8'"),
}


class ControlLaw:
    """Base of the laws: gains, the shared inner loop, diagnostics, anti-windup.

    Subclasses set ``name`` and ``GAINS`` and implement ``_reset`` and ``_step``; after each step
    ``modified_position`` holds the Cartesian reference actually sent to the inner loop
    (X_D*, X_I or X_c) and ``force_error`` the force error F_D - F on the force-controlled axes.

    Anti-windup (the laws with ``INTEGRATING``: admittance, hybrid, explicit force, hybrid
    impedance). After each step the law notes whether its output was limited: the inner loop
    could not reach the modified reference (IK failed: it kept the last valid joint target), or
    the torque exceeds the model's ``torque_limits`` (the simulator clamps it). At the next step
    ``_integrate`` then drops the parts of the integrator's increment that would deepen the limit:
    with the target unreachable, those moving the modified reference further from X_D; with the
    torque saturated, those whose torque pushes a saturated joint further beyond its limit. The
    other parts (unwinding) go on. A law adds its own output limits (``against``): explicit
    force a command that pulls on the surface, hybrid a set-point that ControlCycle clamps
    (``set_point_clamped``). ``force_limit`` (ControlCycle sets it to max_contact_force) bounds
    the integrators that hold a force. While nothing is limited the integrators run exactly as
    their equations say, bit for bit.
    """

    name: ClassVar[str] = ""
    GAINS: ClassVar[dict] = {}
    INTEGRATING: ClassVar[bool] = False

    def __init__(self, inner: JointSpaceInnerLoop, **gains):
        self.inner = inner
        self.gains = {key: spec.default for key, spec in self.GAINS.items()}
        self.modified_position = np.zeros(3)
        self.force_error = np.zeros(3)
        self.force_limit = math.inf
        self.set_point_clamped = False  # ControlCycle clamps F_D to force_limit this step
        self.unreachable = False   # the last step's modified reference was out of reach
        self.saturated = None      # the last step's sign(tau) on the joints beyond the limits
        limits = getattr(inner.model, "torque_limits", None)
        self._torque_limits = None if limits is None else np.asarray(limits, float)
        self.set_gains(**gains)

    @classmethod
    def check_gain(cls, key, value) -> Optional[str]:
        if key not in cls.GAINS:
            return f"{cls.name} has no gain {key!r} (known: {', '.join(cls.GAINS)})"
        return cls.GAINS[key].check(value)

    @staticmethod
    def check_combination(gains) -> Optional[str]:
        """Constraints between gains (``gains``: all of them, after the change); None if fine."""
        return None

    @classmethod
    def validate_gains(cls, gains, current=None) -> Optional[str]:
        """None if ``gains`` can be applied together on top of ``current`` (default: the
        defaults), else the reason why not."""
        for key, value in gains.items():
            reason = cls.check_gain(key, value)
            if reason:
                return f"{cls.name}.{key}: {reason}"
        if current is None:
            current = {key: spec.default for key, spec in cls.GAINS.items()}
        reason = cls.check_combination({**current, **gains})
        return f"{cls.name}: {reason}" if reason else None

    def set_gains(self, **gains):
        """Validate all, then apply all (nothing changes if one is refused)."""
        reason = self.validate_gains(gains, self.gains)
        if reason:
            raise ValueError(reason)
        for key, value in gains.items():
            per_axis = self.GAINS[key].per_axis
            self.gains[key] = tuple(float(v) for v in value) if per_axis else float(value)
        self._configure()

    def _configure(self):
        """Recompute derived constants after a gain change (live tuning)."""

    def axis_gain(self, key) -> np.ndarray:
        """Gain ``key`` per world axis: ``key_axes`` if set, else the scalar on all three."""
        axes = self.gains.get(key + "_axes")
        return np.array(axes) if axes else np.full(3, self.gains[key])

    def reset(self, measurement: Measurement, reference: Reference, torque=None):
        state = self.inner.observe(measurement.q, measurement.qd)
        self.modified_position = np.array(reference.position, float)
        self.force_error = np.zeros(3)
        self.unreachable, self.saturated = False, None
        self._reset(state, measurement, reference, torque)

    def step(self, measurement: Measurement, reference: Reference, dt: float,
             state: Optional[ArmState] = None) -> np.ndarray:
        """The command for this cycle; ``state``: ``inner.observe`` of this measurement, if the
        caller has it already (the node needs the pose and Jacobian for the F/T sensor)."""
        if state is None:
            state = self.inner.observe(measurement.q, measurement.qd)
        if not self.INTEGRATING:
            return self._step(state, measurement, reference, dt)
        failures = self.inner.failures
        torque = self._step(state, measurement, reference, dt)
        self.unreachable = self.inner.failures != failures
        self.saturated = None
        if self._torque_limits is not None:
            over = np.abs(torque) > self._torque_limits
            if over.any():
                self.saturated = np.where(over, np.sign(torque), 0.0)
                self._last_torque = torque
        return torque

    def _integrate(self, value, increment, *, offset=None, influence=None, against=None):
        """``value + increment`` (3-vectors over world x, y, z), but for the components that
        ``_held`` holds and, with ``against`` (a law's own output limit), those along it."""
        new = value + increment
        held = self._held(value, increment, offset, influence)
        if against is not None:
            along = increment * against > 0.0
            held = along if held is None else held | along
        return new if held is None else np.where(held, value, new)

    def _held(self, value, increment, offset=None, influence=None):
        """The anti-windup rule of the class docstring: None while the last output was not
        limited, else which components of an integrator's ``increment`` to drop (``value``: the
        integrator now). With the target out of reach: those moving the modified reference
        further along ``offset`` (its deviation from X_D; None for a law that does not move it).
        With the torque saturated by the integrator (beyond the limit, within it without the
        integrator's own torque): those whose torque pushes that joint further out.
        ``influence()``: d tau / d value (6 x 3), computed only then; None for a law whose
        output is the modified reference (its limit is the reach)."""
        if not self.unreachable and self.saturated is None:
            return None
        held = np.zeros(3, bool)
        if self.unreachable and offset is not None:
            held |= increment * offset > 0.0
        if self.saturated is not None and influence is not None:
            d_tau = influence()
            own = d_tau @ value  # the integrator's share of the torque
            caused = self.saturated * (np.abs(self._last_torque - own) <= self._torque_limits)
            held |= ((caused[:, None] * d_tau * increment[None, :]) > 0.0).any(axis=0)
        return held

    def _reset(self, state, measurement, reference, torque):
        """Initialise internal state; with ``torque``, so that the first command reproduces it."""

    def _step(self, state, measurement, reference, dt) -> np.ndarray:
        raise NotImplementedError

    def _position_step(self, state, reference, target):
        """Send the modified reference X_D* = target through the inner loop (eqs. 5.2-5.3)."""
        self.modified_position = target
        return self.inner.torque(state, target, reference.rotation)


class SecondOrderFilter:
    """m e'' + d e' + k e = u per axis (3 axes), integrated semi-implicitly (stable for wn dt << 1).

    The impedance laws filter the deviation e = X_I - X_D of the modified reference instead of
    X_I itself: the X_D terms of eq. 3.6 then cancel, so e stays exactly 0 without contact.
    """

    def __init__(self):
        self.e = np.zeros(3)
        self.ed = np.zeros(3)

    def reset(self, e=None, ed=None):
        self.e = np.zeros(3) if e is None else np.array(e, float)
        self.ed = np.zeros(3) if ed is None else np.array(ed, float)

    def step(self, u, m, d, k, dt):
        edd = (u - d * self.ed - k * self.e) / m
        self.ed = self.ed + dt * edd
        self.e = self.e + dt * self.ed
        return self.e

    def hold(self, axes, e):
        """Stop the ``axes`` (boolean, 3) at ``e`` (their previous deviation), at rest."""
        self.e = np.where(axes, e, self.e)
        self.ed = np.where(axes, 0.0, self.ed)
        return self.e


class SurfaceSpring:
    """The two-sided force of the thesis' chapter 6 for the laws without a force set-point.

    "Stiffness and impedance controls can be made to work for both sides ... the force controller
    will apply damping whether there is contact or not. Knowing the stiffness of the sensor and
    the environment this could be done." In contact the measured F is used and the undeformed
    surface under the tip is estimated from it, x_E = x - F / k_SE along n = F / |F|; out of
    contact, once a surface is known, F is the spring extended to the free side,
    k_SE (n . (x - x_E)) n (pointing out of the surface: the reference is pulled back toward it,
    instead of the free relaxation that lets the tip fly off). Before the first contact no
    surface is known and the force is the measured one (the conventional one-sided law).
    """

    CONTACT = 0.5  # N: above it the measured force is contact (F/T compensation residuals stay below)

    def __init__(self):
        self.reset()

    def reset(self):
        self.point = None
        self.normal = None

    def force(self, position, measured, stiffness) -> np.ndarray:
        magnitude = math.sqrt(float(measured @ measured))
        if magnitude > self.CONTACT:
            self.normal = measured / magnitude
            self.point = position - measured / stiffness
            return measured
        if self.point is None:
            return measured
        depth = float(self.normal @ (position - self.point))
        return stiffness * min(depth, 0.0) * self.normal


def position_subspace_torque(inner, state, reference, s) -> np.ndarray:
    """tau_pp of fig. 5.49: position control with X_m = (I - S) X + S X_D as the measured position.

    X_m zeroes the position error along the force-controlled axes, which the force loop owns;
    the damping K_v theta_dot still acts on every axis.
    """
    measured = state.position + s * (reference.position - state.position)
    return inner.torque(state, reference.position, reference.rotation, p_measured=measured)


def force_influence(state: ArmState) -> np.ndarray:
    """d tau / d f (6 x 3) of a tip force f mapped by J^T (hybrid, explicit force)."""
    return state.jacobian[:3].T


def clip(v, limit):
    """np.clip(v, -limit, limit), in a quarter of its time on a 3-vector."""
    return np.minimum(np.maximum(v, -limit), limit)


def force_from_torque(state: ArmState, torque, rest) -> np.ndarray:
    """Tip force f with J^T [f; m] = torque - rest (bumpless start of a torque-based force law)."""
    try:
        # J^T w = tau - rest: exact for a square J, the least-squares wrench for a redundant arm
        J, rhs = state.jacobian, np.asarray(torque, float) - rest
        wrench = np.linalg.solve(J.T, rhs) if J.shape[0] == J.shape[1] else np.linalg.lstsq(
            J.T, rhs, rcond=None)[0]
    except np.linalg.LinAlgError:
        return np.zeros(3)
    return wrench[:3]
