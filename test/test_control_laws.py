"""The laws without ROS: a point mass against a spring wall, and the real PumaModel.

The point mass is a Cartesian robot: q = (x, y, z, rotation vector), J = I, M = diag(m, m, m,
I, I, I), gravity along -z compensated by the model. The wall at x = X_E has stiffness K_E and
pushes back with -F, F = (K_E max(0, x - X_E), 0, 0). Its inner loop is linear, so the servo is
a spring of stiffness wn^2 m at the tip and each law's steady state is known in closed form.
"""
import math

import numpy as np
import pytest
import yaml

from puma_force_control.control import ALGORITHMS, JointSpaceInnerLoop, Measurement, Reference
from puma_force_control.control.base import ADDED, THESIS, Gain
from puma_force_control.control.config import law_config
from puma_force_control.control.hybrid import HybridControl
from puma_force_control.paths import config_dir
from puma_force_control.rotations import matrix_exp, matrix_log, rot_y

MASS = 5.0
X_E = 0.6
K_E = 5000.0
F_D = 15.0
DT = 1e-3
K_SERVO = 50.0 ** 2 * MASS  # K_p = wn^2 M seen at the tip (J = I)


class PointMass:
    """A model with the PumaModel protocol whose joints are the tip's Cartesian coordinates."""

    def __init__(self, mass=MASS, inertia=0.05, g=9.81):
        self.m = np.array([mass] * 3 + [inertia] * 3)
        self.g = g
        self.tool_mass = 0.0
        self.tool_com = np.zeros(3)
        self.gravity = np.array([0.0, 0.0, -g])

    def fk(self, q):
        return np.array(q[:3], float), matrix_exp(q[3:])

    def ik(self, p, R, q_near):
        if np.linalg.norm(p) > 10.0:
            raise ValueError("out of reach")
        return np.concatenate((p, matrix_log(R)))

    def jacobian(self, q):
        return np.eye(6)

    def mass_matrix(self, q):
        return np.diag(self.m)

    def mass_matrix_diagonal(self, q):
        return self.m.copy()

    def gravity_torque(self, q):
        return np.array([0.0, 0.0, self.m[0] * self.g, 0.0, 0.0, 0.0])

    def coriolis_torque(self, q, qd):
        return np.zeros(6)

    def nonlinear_torque(self, q, qd):
        return self.gravity_torque(q)


def wall_force(q):
    return np.array([K_E * max(0.0, q[0] - X_E), 0.0, 0.0])


def reference(x_d=X_E, force=F_D, t=0.0, vy=0.0):
    return Reference(np.array([x_d, vy * t, 0.0]), np.eye(3), velocity=np.array([0.0, vy, 0.0]),
                     force=np.array([force, 0.0, 0.0]))


class Loop:
    """Point mass + wall + one law, stepped in process (semi-implicit Euler, 1 kHz)."""

    def __init__(self, name, x0=X_E - 0.02, mapping="ik", **gains):
        self.model = PointMass()
        self.inner = JointSpaceInnerLoop(self.model, error_mapping=mapping)
        self.law = ALGORITHMS[name](self.inner, **gains)
        self.q = np.array([x0, 0.0, 0.0, 0.0, 0.0, 0.0])
        self.qd = np.zeros(6)
        self.t = 0.0
        self.torque = None
        self.forces = []

    def measurement(self):
        return Measurement(self.t, self.q.copy(), self.qd.copy(), wall_force(self.q))

    def reset(self, ref, torque=None):
        self.law.reset(self.measurement(), ref, torque)

    def switch(self, name, ref, **gains):
        self.law = ALGORITHMS[name](self.inner, **gains)
        self.law.reset(self.measurement(), ref, self.torque)

    def run(self, seconds, ref=reference, **ref_args):
        for _ in range(int(round(seconds / DT))):
            self.step(ref(t=self.t, **ref_args))
        return self

    def step(self, ref):
        force = wall_force(self.q)
        self.torque = self.law.step(self.measurement(), ref, DT)
        applied = self.torque - self.model.gravity_torque(self.q)
        acc = (applied - np.concatenate((force, np.zeros(3)))) / self.model.m
        self.qd = self.qd + DT * acc
        self.q = self.q + DT * self.qd
        self.t += DT
        self.forces.append(force[0])
        return self.torque

    @property
    def force(self):
        return wall_force(self.q)[0]


def started(name, x_d=X_E, **gains):
    loop = Loop(name, **gains)
    loop.reset(reference(x_d))
    return loop


# -- steady states -------------------------------------------------------------------------------

def test_stiffness_settles_at_the_compliance_equilibrium():
    # springs in series: K_F, the servo, the wall (thesis 3.1, eq. 5.3)
    k_f, x_d = 1e-4, X_E + 0.01
    loop = started("stiffness", x_d, k_f=k_f).run(2.0, x_d=x_d)
    expected = (x_d - X_E) / (1.0 / K_E + 1.0 / K_SERVO + k_f)
    assert loop.force == pytest.approx(expected, rel=1e-3)
    np.testing.assert_allclose(loop.law.modified_position, [x_d - k_f * loop.force, 0.0, 0.0],
                               atol=1e-9)


@pytest.mark.parametrize("wn", [15.0, 6.0])
def test_impedance_gives_hogans_contact_force(wn):
    # f = k_d k_e / (k_d + k_e) (x_r - x_e), k_d the target stiffness in series with the servo
    x_d, mass = X_E + 0.01, 20.0
    loop = started("impedance", x_d, wn=wn, zeta=0.8, mass=mass).run(6.0, x_d=x_d)
    k_d = 1.0 / (1.0 / (mass * wn ** 2) + 1.0 / K_SERVO)
    assert loop.force == pytest.approx(k_d * K_E / (k_d + K_E) * (x_d - X_E), rel=2e-3)


def test_first_order_impedance_settles_with_the_velocity_term_as_extra_compliance():
    # static contact: K_v J^-1 (-K_F2 F) acts as a compliance 2 zeta K_F2 / wn in series (eq. 3.5)
    k_f1, k_f2, x_d = 1e-4, 0.005, X_E + 0.01
    loop = started("first_order_impedance", x_d, k_f1=k_f1, k_f2=k_f2).run(3.0, x_d=x_d)
    compliance = 1.0 / K_E + 1.0 / K_SERVO + k_f1 + 2.0 * 0.8 * k_f2 / 50.0
    assert loop.force == pytest.approx((x_d - X_E) / compliance, rel=1e-3)
    stiffness = started("stiffness", x_d, k_f=k_f1).run(3.0, x_d=x_d)
    assert loop.force < stiffness.force  # the velocity modification yields further
    free = started("first_order_impedance", X_E - 0.05)
    assert np.array_equal(free.step(reference(X_E - 0.05)),
                          started("stiffness", X_E - 0.05).step(reference(X_E - 0.05)))


def test_impedance_is_transparent_without_contact():
    loop = Loop("impedance", x0=0.3)
    loop.reset(reference(0.3))
    loop.run(0.5, ref=lambda t: reference(0.3, t=t, vy=0.1))
    np.testing.assert_allclose(loop.law.modified_position, [0.3, 0.1 * (loop.t - DT), 0.0],
                               atol=1e-12)


@pytest.mark.parametrize("name, seconds", [
    ("admittance", 3.0), ("hybrid", 10.0), ("explicit_force", 4.0), ("hybrid_impedance", 3.0)])
def test_force_laws_reach_the_desired_force_with_zero_error(name, seconds):
    loop = started(name).run(seconds)
    assert loop.force == pytest.approx(F_D, abs=0.02)
    assert abs(loop.law.force_error[0]) < 0.02
    assert np.all(loop.law.force_error[1:] == 0.0)  # y, z are position-controlled


def test_hybrid_with_thesis_gains_converges_slowly_without_feedforward():
    # static balance in hybrid mode: F = (k_p F_D + I) / (1 + k_p), dI/dt = k_i (F_D - F):
    # the error decays with time constant (1 + k_p) / k_i = 1.57 s (thesis 5.4: with small k_i
    # an error remains)
    loop = started("hybrid").run(3.0)
    assert 12.0 < loop.force < F_D - 0.2
    assert loop.law.in_contact


@pytest.mark.parametrize("assumed", [K_E, 2.0 * K_E, 0.5 * K_E])
def test_implicit_force_is_right_only_with_the_right_stiffness(assumed):
    loop = started("implicit_force", stiffness=assumed).run(2.0)
    servo = 1.0 / K_SERVO
    expected = F_D * (servo + 1.0 / assumed) / (servo + 1.0 / K_E)
    assert loop.force == pytest.approx(expected, rel=1e-3)
    if assumed == K_E:
        assert loop.force == pytest.approx(F_D, rel=1e-3)
    else:
        assert abs(loop.force - F_D) > 1.0


def test_force_axes_follow_the_desired_force_and_the_override():
    ref = Reference(np.zeros(3), np.eye(3), force=np.array([0.0, -15.0, 0.0]))
    np.testing.assert_array_equal(ref.force_axes(), [0.0, 1.0, 0.0])
    ref.selection = np.array([1.0, 0.0, 0.0])
    np.testing.assert_array_equal(ref.force_axes(), [1.0, 0.0, 0.0])


def test_admittance_tracks_the_tangential_reference_unchanged():
    loop = started("admittance")
    loop.run(2.0, vy=0.05)
    target = loop.law.modified_position
    assert target[1] == pytest.approx(0.05 * (loop.t - DT)) and target[2] == 0.0
    assert loop.force == pytest.approx(F_D, abs=0.05)


@pytest.mark.parametrize("mapping", ["ik", "jacobian_inverse"])
def test_both_error_mappings_agree_on_the_linear_model(mapping):
    loop = Loop("admittance", mapping=mapping)
    loop.reset(reference())
    loop.run(2.0)
    assert loop.force == pytest.approx(F_D, abs=0.02)


# -- bumpless switching --------------------------------------------------------------------------

@pytest.mark.parametrize(
    "target", ["impedance", "hybrid", "hybrid_impedance", "explicit_force", "admittance"])
def test_switch_in_contact_is_bumpless(target):
    loop = started("admittance").run(2.0)
    before = loop.torque.copy()
    # impedance with the thesis' unit M bounces off (its chapter-6 finding, tested elsewhere):
    # the 20 kg variant holds the contact, so the smoothness after the switch shows
    loop.switch(target, reference(), **({"mass": 20.0} if target == "impedance" else {}))
    after = loop.step(reference(t=loop.t))
    assert np.abs(after - before).max() < 0.01 * np.abs(before).max()
    loop.run(1.0)
    forces = np.array(loop.forces[-1000:])
    if target != "impedance":  # impedance has no force setpoint: it relaxes, but smoothly
        assert np.all(np.abs(forces - F_D) < 0.2 * F_D)
    assert np.all(np.abs(np.diff(forces)) < 0.5)


def test_admittance_hybrid_explicit_chain_keeps_the_force():
    loop = started("admittance").run(2.0)
    for name in ("hybrid", "explicit_force"):
        loop.switch(name, reference())
        loop.run(1.0)
    forces = np.array(loop.forces[2000:])
    assert np.all(np.abs(forces - F_D) < 0.2 * F_D)


# -- hybrid contact detection ---------------------------------------------------------------------

def _hybrid_at(force, t, law, state):
    measurement = Measurement(t, state, np.zeros(6), np.array([force, 0.0, 0.0]))
    return law.step(measurement, reference(), DT)


def test_hybrid_contact_has_hysteresis_and_dwell():
    law = HybridControl(JointSpaceInnerLoop(PointMass()))
    q = np.array([X_E, 0.0, 0.0, 0.0, 0.0, 0.0])
    law.reset(Measurement(0.0, q, np.zeros(6)), reference())
    assert not law.in_contact
    _hybrid_at(0.9, 0.001, law, q)
    assert not law.in_contact           # below the on threshold (1 N)
    _hybrid_at(1.5, 0.002, law, q)
    assert law.in_contact
    _hybrid_at(0.5, 0.003, law, q)      # between the thresholds: stays in contact
    assert law.in_contact
    for k in range(40):                 # below 0.2 N for 40 ms < dwell (50 ms)
        _hybrid_at(0.1, 0.004 + k * DT, law, q)
    assert law.in_contact
    _hybrid_at(0.5, 0.05, law, q)       # a touch resets the dwell
    for k in range(60):
        _hybrid_at(0.0, 0.051 + k * DT, law, q)
    assert not law.in_contact


def test_hybrid_starts_a_plain_pi_from_zero_at_first_contact():
    """Section 5.4: the PI starts at contact like any PI, from zero (its overshoot and steady-error
    findings depend on it); the path lies behind the wall, so position control reaches it."""
    loop = started("hybrid", x_d=X_E + 0.005)
    for _ in range(1500):
        loop.step(reference(x_d=X_E + 0.005, t=loop.t))
        if loop.law.in_contact:
            break
    assert loop.law.in_contact
    s = np.array([1.0, 0.0, 0.0])
    error = s * (F_D - loop.forces[-1])
    # the first hybrid step's force command is kp E + ki E dt: no seeded integral
    np.testing.assert_allclose(loop.law._integral, loop.law.gains["ki"] * error * DT, atol=1e-12)
    loop.run(8.0, x_d=X_E + 0.005)
    assert loop.force == pytest.approx(F_D, rel=0.02)


def test_hybrid_approach_depth_aims_past_the_reference_before_contact():
    plain = started("hybrid")
    plain.step(reference())
    assert plain.law.modified_position[0] == pytest.approx(X_E)  # the thesis: X_D itself
    guarded = started("hybrid", approach_depth=0.005)
    guarded.step(reference())
    assert guarded.law.modified_position[0] == pytest.approx(X_E + 0.005)
    guarded.run(1.5)
    assert guarded.law.in_contact


# -- gains ---------------------------------------------------------------------------------------

def test_invalid_gains_are_refused_and_nothing_changes():
    law = ALGORITHMS["admittance"](JointSpaceInnerLoop(PointMass()))
    for gains in ({"kp": -1.0}, {"ki": math.nan}, {"kd": math.inf}, {"bogus": 1.0},
                  {"kp": 0.001, "ki": -0.5}, {"kp_axes": [0.1, 0.2]}, {"kp_axes": "abc"}):
        with pytest.raises(ValueError):
            law.set_gains(**gains)
    assert law.gains["kp"] == 0.0008 and law.gains["ki"] == 0.01
    law.set_gains(kp_axes=[0.002, 0.0008, 0.0008])
    np.testing.assert_allclose(law.axis_gain("kp"), [0.002, 0.0008, 0.0008])
    law.set_gains(kp_axes=[])
    np.testing.assert_allclose(law.axis_gain("kp"), [0.0008] * 3)
    hybrid = HybridControl(JointSpaceInnerLoop(PointMass()))
    with pytest.raises(ValueError, match="contact_threshold_off"):
        hybrid.set_gains(contact_threshold_off=2.0)
    hybrid.set_gains(contact_threshold_on=3.0, contact_threshold_off=2.0)


def test_every_gain_has_a_description_a_valid_default_and_its_origin():
    for cls in ALGORITHMS.values():
        assert cls.GAINS
        for key, spec in cls.GAINS.items():
            assert isinstance(spec, Gain) and spec.description
            assert spec.check(spec.default) is None, (cls.name, key)
            assert spec.origin in (THESIS, ADDED) and spec.note, (cls.name, key)
        assert cls.validate_gains({}) is None


def test_controller_config_files_are_generated_from_the_gain_specs():
    """config/controller_<law>.yaml repeats no default by hand: each is law_config(law)."""
    for name, cls in ALGORITHMS.items():
        path = config_dir() / f"controller_{name}.yaml"
        assert path.read_text() == law_config(name), \
            f"{path} is stale: python -m puma_force_control.control.config --write"
        values = yaml.safe_load(path.read_text())["force_controller"]["ros__parameters"]
        assert values["algorithm"] == name
        for key, spec in cls.GAINS.items():
            if not spec.per_axis:
                assert values[name][key] == spec.default
    text = law_config("hybrid")
    assert "kp: 10.0  # proportional gain of the force PI (N/N); thesis: fig. 5.58" in text
    assert "contact_dwell: 0.05  # time |F| must stay below the off threshold (s); added here" \
        in text


def test_unreachable_reference_keeps_the_last_joint_target():
    loop = started("stiffness")
    loop.run(0.1)
    failures = loop.inner.failures
    far = Reference(np.array([100.0, 0.0, 0.0]), np.eye(3))
    tau = loop.step(far)
    assert np.all(np.isfinite(tau)) and loop.inner.failures == failures + 1


# -- the real PUMA model -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def puma():
    from puma_force_control.robots.puma import PumaModel

    model = PumaModel()
    return model, model.initial_joint_positions


@pytest.mark.parametrize("mapping", ["ik", "jacobian_inverse"])
def test_puma_inner_loop_with_zero_error_is_the_feedforward(puma, mapping):
    model, q = puma
    inner = JointSpaceInnerLoop(model, error_mapping=mapping)
    p, R = model.fk(q)
    qd = np.array([0.1, -0.2, 0.1, 0.3, -0.1, 0.2])
    state = inner.observe(q, qd)
    tau = inner.torque(state, p, R)
    np.testing.assert_allclose(tau, model.nonlinear_torque(q, qd) - state.kv * qd, atol=1e-9)
    rest = inner.torque(inner.observe(q, np.zeros(6)), p, R)
    np.testing.assert_allclose(rest, model.gravity_torque(q), atol=1e-9)


def test_puma_gains_follow_the_mass_matrix_diagonal(puma):
    model, q = puma
    state = JointSpaceInnerLoop(model, wn=50.0, zeta=0.8).observe(q, np.zeros(6))
    m = np.diag(model.mass_matrix(q))
    np.testing.assert_allclose(state.kp, 2500.0 * m)
    np.testing.assert_allclose(state.kv, 80.0 * m)


@pytest.mark.parametrize("mapping", ["ik", "jacobian_inverse"])
@pytest.mark.parametrize("target", ["admittance", "impedance", "hybrid_impedance"])
def test_puma_reset_reproduces_a_position_law_torque(puma, mapping, target):
    """A reference-modifying law takes over the X_D* of the previous one (along the force axes)."""
    model, q = puma
    inner = JointSpaceInnerLoop(model, error_mapping=mapping)
    p, R = model.fk(q)
    ref = Reference(p + np.array([0.002, 0.0, 0.0]), R, force=np.array([F_D, 0.0, 0.0]))
    qd = np.array([0.01, -0.02, 0.01, 0.0, 0.01, 0.0])
    meas = Measurement(0.0, q, qd, np.array([12.0, 0.0, 0.0]))
    previous = ALGORITHMS["stiffness"](inner, k_f=0.0)  # its X_D* is 3 mm further along x
    pushed = Reference(ref.position + [0.003, 0.0, 0.0], R, force=ref.force)
    tau_before = previous.step(meas, pushed, DT)
    law = ALGORITHMS[target](inner)
    law.reset(meas, ref, tau_before)
    tau_after = law.step(meas, ref, 0.0)
    np.testing.assert_allclose(tau_after, tau_before, rtol=0.0,
                               atol=1e-7 * np.abs(tau_before).max())


@pytest.mark.parametrize("mapping", ["ik", "jacobian_inverse"])
@pytest.mark.parametrize("target", ["hybrid", "explicit_force"])
def test_puma_reset_reproduces_a_static_contact_torque(puma, mapping, target):
    """A torque-level force law takes over the contact force of a static equilibrium,
    tau = G + J^T F, whatever law held it."""
    model, q = puma
    inner = JointSpaceInnerLoop(model, error_mapping=mapping)
    p, R = model.fk(q)
    ref = Reference(p + np.array([0.002, 0.0, 0.0]), R, force=np.array([F_D, 0.0, 0.0]))
    meas = Measurement(0.0, q, np.zeros(6), np.array([12.0, 0.0, 0.0]))
    tau_before = model.gravity_torque(q) + model.jacobian(q)[:3].T @ meas.force
    law = ALGORITHMS[target](inner)
    law.reset(meas, ref, tau_before)
    tau_after = law.step(meas, ref, 0.0)
    np.testing.assert_allclose(tau_after, tau_before, rtol=0.0,
                               atol=1e-7 * np.abs(tau_before).max())


def test_puma_closed_loop_admittance_reaches_the_force(puma):
    """The law on the real model's dynamics (Pinocchio ABA) against the wall x = 0.6 m."""
    model, q0 = puma
    inner = JointSpaceInnerLoop(model)
    law = ALGORITHMS["admittance"](inner)
    p0, R = model.fk(q0)
    ref = Reference(np.array([X_E, p0[1], p0[2]]), R, force=np.array([F_D, 0.0, 0.0]))
    q, qd = q0.copy(), np.zeros(6)
    law.reset(Measurement(0.0, q, qd), ref)
    for k in range(1500):
        p = model.fk(q)[0]
        force = np.array([K_E * max(0.0, p[0] - X_E), 0.0, 0.0])
        tau = law.step(Measurement(k * DT, q, qd, force), ref, DT)
        qdd = model.forward_dynamics(q, qd, tau - model.jacobian(q)[:3].T @ force)
        qd = qd + DT * qdd
        q = q + DT * qd
    assert force[0] == pytest.approx(F_D, abs=0.1)


# -- F/T sensing ---------------------------------------------------------------------------------

def test_tool_compensation_recovers_the_contact_force(puma):
    from puma_force_control.force_sensing import ToolCompensation

    model, _ = puma
    tip = np.array([0.0, 0.0, 0.12])
    sensing = ToolCompensation(model, tip)
    rng = np.random.default_rng(1)
    for _ in range(5):
        R = matrix_exp(rng.normal(size=3))
        F, a_c = rng.normal(size=3) * 10.0, rng.normal(size=3) * 5.0
        reading = R.T @ (model.tool_mass * (model.gravity - a_c) - F)  # the tool on the sensor
        np.testing.assert_allclose(sensing(R, reading, a_c), F, atol=1e-12)
    # tool pointing at the wall (+u1), at rest, no contact: the reading is the weight, F = 0
    R = rot_y(math.pi / 2)
    np.testing.assert_allclose(sensing(R, R.T @ (model.tool_mass * model.gravity)), 0.0, atol=1e-12)


def test_tool_centre_of_mass_acceleration_is_a_velocity_difference(puma):
    from puma_force_control.force_sensing import ToolCompensation

    model, q = puma
    sensing = ToolCompensation(model, (0.0, 0.0, 0.12))
    R = model.fk(q)[1]
    spin = np.concatenate((np.zeros(3), 2.0 * R[:, 2]))  # about the tool axis, on which the CoM is
    assert np.all(sensing.com_acceleration(0.0, R, np.zeros(6)) == 0.0)
    a = sensing.com_acceleration(0.001, R, spin + [0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(a, [10.0, 0.0, 0.0], atol=1e-9)
    sensing.reset()
    assert np.all(sensing.com_acceleration(0.002, R, spin) == 0.0)


# -- anti-windup -----------------------------------------------------------------------------------

class LimitedPointMass(PointMass):
    """The point mass with torque limits (the simulator clamps beyond them)."""

    def __init__(self, limits):
        super().__init__()
        self.torque_limits = np.asarray(limits, float)


def _held_steps(law, ref, force, steps, q=None):
    """``steps`` steps at a fixed state (the arm held still) measuring ``force`` along x."""
    q = np.array([X_E, 0.0, 0.0, 0.0, 0.0, 0.0]) if q is None else q
    measurement = Measurement(0.0, q, np.zeros(6), np.array([force, 0.0, 0.0]))
    law.reset(measurement, ref)
    for k in range(steps):
        measurement.t = (k + 1) * DT
        tau = law.step(measurement, ref, DT)
    return tau


def test_admittance_holds_its_integrator_while_the_target_is_out_of_reach():
    """X_c beyond the point mass's reach (|p| > 10 m): the integrator stops moving X_c further
    out, the reach is the bound; a force error of the other sign unwinds it at once."""
    law = ALGORITHMS["admittance"](JointSpaceInnerLoop(PointMass()))
    far = reference(x_d=9.99)  # X_c = X_D + k_p E + int: 12 mm beyond, out of reach
    _held_steps(law, far, 0.0, 1)
    first = law._integral.copy()
    _held_steps_more(law, far, 0.0, 200)
    assert law.inner.failures >= 200
    np.testing.assert_array_equal(law._integral, first)   # on main: 200 more increments
    _held_steps_more(law, far, 30.0, 1)                     # E < 0: unwinds
    assert law._integral[0] < first[0]


def _held_steps_more(law, ref, force, steps):
    q = np.array([X_E, 0.0, 0.0, 0.0, 0.0, 0.0])
    for _ in range(steps):
        law.step(Measurement(0.0, q, np.zeros(6), np.array([force, 0.0, 0.0])), ref, DT)


def test_explicit_force_integrator_stops_where_it_saturates_the_torque():
    """tau_x = F_D + k_p E + int (the arm held still): with a 40 N m limit the integrator stops
    once its own share pushes the joint beyond it (int = 10 N), not at integral_limit."""
    law = ALGORITHMS["explicit_force"](JointSpaceInnerLoop(LimitedPointMass([40.0] + [1e3] * 5)),
                                      integral_limit=1e4)
    _held_steps(law, reference(), 0.0, 1000)
    step = law.gains["ki"] * F_D * DT
    assert 10.0 < law._integral[0] <= 10.0 + 2 * step   # on main: 75 N after 1 s
    _held_steps_more(law, reference(), 2 * F_D, 1)        # E < 0: unwinding goes on
    assert law._integral[0] < 10.0 + step


def test_explicit_force_integrator_does_not_wind_down_while_its_command_pulls_off_the_wall():
    """F_D drops 100 -> 5 N while the tool presses 100 N: f = F_D + k_p E + int pulls (< 0), a
    contact cannot give that, so the integrator holds instead of winding down (on main it wound
    to -21 N while the tool left the wall, and re-contact took a second)."""
    law = ALGORITHMS["explicit_force"](JointSpaceInnerLoop(PointMass()))
    _held_steps(law, reference(force=5.0), 100.0, 1)   # this first command pulls
    first = law._integral.copy()
    _held_steps_more(law, reference(force=5.0), 100.0, 50)
    np.testing.assert_array_equal(law._integral, first)   # on main: 50 more steps down
    _held_steps_more(law, reference(force=5.0), 3.0, 1)   # pressing less than F_D: integrates
    assert law._integral[0] > first[0]


def test_hybrid_integrator_is_bounded_and_holds_while_saturated_or_clamped():
    inner = JointSpaceInnerLoop(LimitedPointMass([150.0] + [1e3] * 5))
    law = ALGORITHMS["hybrid"](inner)
    # in contact from the start (PI seeded to hold the measured 5 N: int = -95 N), then
    # tau_x = k_p E + int = 100 + int climbs until the integrator's share saturates it
    _held_steps(law, reference(), 5.0, 3000)
    assert law.in_contact and 50.0 < law._integral[0] < 50.1   # on main: 115 N
    law = ALGORITHMS["hybrid"](JointSpaceInnerLoop(PointMass()))
    law.force_limit = 30.0                              # max_contact_force
    _held_steps(law, reference(), 5.0, 2000)
    assert law._integral[0] == 30.0
    law = ALGORITHMS["hybrid"](JointSpaceInnerLoop(PointMass()))
    _held_steps(law, reference(), 5.0, 10)
    integral = law._integral.copy()
    law.set_point_clamped = True                        # F_D clamped: the PI does not climb
    _held_steps_more(law, reference(), 5.0, 100)
    np.testing.assert_array_equal(law._integral, integral)


def test_hybrid_impedance_force_filter_holds_while_the_target_is_out_of_reach():
    law = ALGORITHMS["hybrid_impedance"](JointSpaceInnerLoop(PointMass()))
    far = reference(x_d=9.999)
    _held_steps(law, far, 0.0, 300)                    # e_f climbs until X_i leaves the reach
    assert law.inner.failures > 0
    held = law.filter.e.copy()
    _held_steps_more(law, far, 0.0, 100)
    np.testing.assert_array_equal(law.filter.e, held)
    assert law.filter.ed[0] == 0.0


# -- adaptive admittance ---------------------------------------------------------------------------

def _spring_samples(k, x_rest, travel, n, noise, seed=0):
    rng = np.random.default_rng(seed)
    x = x_rest + np.linspace(0.0, travel, n)
    return x, k * (x - x_rest) + rng.normal(0.0, noise, n)


def test_stiffness_estimator_recovers_a_spring_whose_rest_position_it_is_not_told():
    from puma_force_control.control.stiffness_estimation import ContactStiffnessEstimator
    estimator = ContactStiffnessEstimator(initial_stiffness=5000.0)
    x, f = _spring_samples(1200.0, 0.6, 0.02, 400, noise=0.05)
    for xi, fi in zip(x, f):
        estimator.update(np.array([xi, 0.0, 0.0]), np.array([fi, 0.0, 0.0]), [1.0, 0.0, 0.0])
    assert estimator.stiffness == pytest.approx(1200.0, rel=0.01)


def test_stiffness_estimator_learns_only_in_contact_and_holds_through_a_long_rest():
    from puma_force_control.control.stiffness_estimation import ContactStiffnessEstimator
    estimator = ContactStiffnessEstimator(initial_stiffness=5000.0, contact_force=1.0)
    n = [1.0, 0.0, 0.0]
    for x in np.linspace(0.5, 0.6, 50):   # free space: no force, nothing learnt
        estimator.update(np.array([x, 0, 0]), np.zeros(3), n)
    assert estimator.updates == 0 and estimator.stiffness == 5000.0
    x, f = _spring_samples(2000.0, 0.6, 0.01, 200, noise=0.05)
    for xi, fi in zip(x, f):
        estimator.update(np.array([xi, 0, 0]), np.array([fi, 0, 0]), n)
    learnt = estimator.stiffness
    rng = np.random.default_rng(1)
    for _ in range(20000):  # pressing at rest: noise only, far below min_motion
        estimator.update(np.array([x[-1] + rng.normal(0, 1e-6), 0, 0]),
                         np.array([f[-1] + rng.normal(0, 0.05), 0, 0]), n)
    assert learnt == pytest.approx(2000.0, rel=0.02)
    assert estimator.stiffness == pytest.approx(learnt, rel=0.02)  # no estimator windup


def test_stiffness_estimator_is_clamped_and_restarts_its_covariance_on_a_new_surface():
    from puma_force_control.control.stiffness_estimation import ContactStiffnessEstimator
    estimator = ContactStiffnessEstimator(initial_stiffness=5000.0, max_stiffness=8000.0)
    x, f = _spring_samples(50000.0, 0.6, 0.005, 200, noise=0.01)
    for xi, fi in zip(x, f):
        estimator.update(np.array([xi, 0, 0]), np.array([fi, 0, 0]), [1.0, 0.0, 0.0])
    assert estimator.stiffness == 8000.0
    # a wall facing y: the first update there starts from the kept estimate, then learns it
    y, g = _spring_samples(3000.0, 0.1, 0.01, 300, noise=0.01)
    for yi, gi in zip(y, g):
        estimator.update(np.array([0.6, yi, 0]), np.array([0, gi, 0]), [0.0, 1.0, 0.0])
    assert estimator.stiffness == pytest.approx(3000.0, rel=0.01)


def test_adaptive_admittance_on_the_thesis_wall_starts_with_the_thesis_admittance_gains():
    from puma_force_control import geometry
    law = Loop("adaptive_admittance").law
    assert law.estimated_stiffness == geometry.CONTACT_STIFFNESS
    np.testing.assert_allclose(law._kp, 0.0008, rtol=1e-12)
    np.testing.assert_allclose(law._ki, 0.01, rtol=1e-12)


@pytest.mark.parametrize("k_e", [1.0e3, 1.0e4, 1.0e5])
def test_adaptive_admittance_learns_the_wall_and_holds_the_force(k_e, monkeypatch):
    monkeypatch.setitem(globals(), "K_E", k_e)   # wall_force reads it
    loop = started("adaptive_admittance").run(3.0)
    assert loop.force == pytest.approx(F_D, abs=0.02)
    # a stiff wall gives few samples of travel (15 N is 0.15 mm at 1e5 N/m): learnt to a third,
    # which keeps the loop gain within 1.5 x its design; softer ones to 1 %
    assert loop.law.estimated_stiffness == pytest.approx(k_e, rel=0.01 if k_e < 1e5 else 0.35)
    k = loop.law.estimated_stiffness  # the gains follow the estimate (fixed G and w_c)
    assert loop.law._kp[0] * k == pytest.approx(loop.law.gains["loop_gain"])
    assert loop.law._ki[0] * k / (1.0 + loop.law.gains["loop_gain"]) == \
        pytest.approx(loop.law.gains["bandwidth"])


# -- the registry ----------------------------------------------------------------------------------

def test_the_registry_lists_every_law_and_setup_makes_one_executable_each():
    import sys
    from pathlib import Path

    from puma_force_control.control.registry import BUILTIN_LAWS
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    from setup import EXECUTABLES
    assert list(ALGORITHMS) == list(BUILTIN_LAWS)
    for name, law in ALGORITHMS.items():
        assert law.name == name
        assert EXECUTABLES[f"{name}_controller"].endswith(f":main_{name}")
    from puma_force_control.nodes import force_controller
    assert force_controller.main_hybrid.keywords == {"algorithm": "hybrid"}


def test_a_law_plugin_joins_through_its_entry_point_and_may_not_take_a_name(monkeypatch):
    from importlib.metadata import EntryPoint

    from puma_force_control.control import registry
    plugin = EntryPoint("my_law", "test_control_laws:MyLaw", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "entry_points", lambda group: [plugin])
    laws = registry.load_laws()
    assert laws["my_law"] is MyLaw and "admittance" in laws
    taken = EntryPoint("admittance", "test_control_laws:MyLaw", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "entry_points", lambda group: [taken])
    with pytest.raises(ValueError, match="the name 'admittance' is taken"):
        registry.load_laws()


class MyLaw(ALGORITHMS["stiffness"]):
    name = "my_law"
