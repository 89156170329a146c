"""The exact sampled-data stability theory against a brute-force simulation of the same loop, and
the bisection that measures limits (no PyBullet).

The brute force: the real law classes (control/*.py) on a point-mass arm (test_control_laws'
PointMass: J = I, M = m, so the inner loop is exactly the 1-D servo m (wn^2 dx - 2 zeta wn v)),
its normal axis integrated with RK4 at T/50 (20 us at 1 ms) under the torque held for each
control period, against the contact spring k_SE. Started at the law's equilibrium with the tip
displaced, it must follow the linear discrete loop A_cl^k z_0 of ``stability``.
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from puma_force_control import stability
from puma_force_control.control import ALGORITHMS, JointSpaceInnerLoop, Measurement, Reference
from puma_force_control.geometry import CONTACT_STIFFNESS
from puma_force_control.stability import (
    ArmContactLoop,
    ContactLoop,
    admittance_law,
    bisect,
    closed_loop,
    critical_value,
    growth_rate,
    hybrid_law,
    impedance_law,
    predicted_gain,
    spectral_radius,
    stiffness_approximation,
    stiffness_law,
)

from test_control_laws import PointMass

K = CONTACT_STIFFNESS
X_E, X_D, F_D = 0.6, 0.605, 15.0
WN, ZETA = 50.0, 0.8
SUBSTEPS = 50
DISPLACEMENT = 2e-5  # m: 0.1 N of force, far from losing the 3 mm contact


def rk4_period(x, v, tau, mass, period):
    """The continuous plant m x'' = tau - k_SE (x - X_E) over one period, tau held."""
    h = period / SUBSTEPS

    def acc(x):
        return (tau - K * (x - X_E)) / mass

    for _ in range(SUBSTEPS):
        k1x, k1v = v, acc(x)
        k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x)
        k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x)
        k4x, k4v = v + h * k3v, acc(x + h * k3x)
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    return x, v


def equilibrium_force(name, gains, mass):
    """F at the law's static contact equilibrium (X_D 5 mm behind the wall)."""
    servo = WN * WN * mass
    if name == "stiffness":   # servo (X_D - K_F F - x) = F = k (x - X_E)
        k_f = gains["k_f"]
        x = (servo * (X_D + k_f * K * X_E) + K * X_E) / (servo * (1.0 + k_f * K) + K)
        return K * (x - X_E)
    if name == "impedance":   # e = -F / (M wn_i^2)
        stiff = gains["mass"] * gains.get("wn", 15.0) ** 2
        x = (servo * X_D + K * X_E * (1.0 + servo / stiff)) / (servo + K * (1.0 + servo / stiff))
        return K * (x - X_E)
    return F_D                # the integrating laws: no error


def brute_force(name, gains, mass, period, periods):
    """x_k - x* of the real law on the point mass, started at equilibrium with the tip moved
    DISPLACEMENT into the wall; RK4 within each period."""
    model = PointMass(mass=mass)
    law = ALGORITHMS[name](JointSpaceInnerLoop(model, WN, ZETA), **gains)
    force = equilibrium_force(name, gains, mass)
    x_eq = X_E + force / K
    reference = Reference(np.array([X_D, 0.0, 0.0]), np.eye(3), force=np.array([F_D, 0.0, 0.0]))

    def measurement(t, x, v):
        q, qd = np.zeros(6), np.zeros(6)
        q[0], qd[0] = x, v
        return Measurement(t, q, qd, np.array([K * (x - X_E), 0.0, 0.0]))

    hold = model.nonlinear_torque(np.zeros(6), np.zeros(6))
    hold[0] += force
    law.reset(measurement(0.0, x_eq, 0.0), reference, torque=hold)
    x, v, out = x_eq + DISPLACEMENT, 0.0, []
    for k in range(periods):
        out.append(x - x_eq)
        tau = law.step(measurement(k * period, x, v), reference, period)[0]
        x, v = rk4_period(x, v, tau, mass, period)
    return np.array(out)


def predicted(loop, law, periods):
    a = closed_loop(loop, law)
    z = np.zeros(a.shape[0])
    z[0] = DISPLACEMENT
    out = []
    for _ in range(periods):
        out.append(z[0])
        z = a @ z
    return np.array(out)


def discrete_law(name, gains, period):
    if name == "stiffness":
        return stiffness_law(period, gains["k_f"])
    if name == "admittance":
        return admittance_law(period, gains.get("kp", 0.0008), gains.get("ki", 0.01),
                              gains.get("kd", 0.0))
    if name == "hybrid":
        return hybrid_law(period, gains.get("kp", 10.0), gains.get("ki", 7.0))
    return impedance_law(period, gains["mass"], gains.get("wn", 15.0), gains.get("zeta", 0.8))


def envelope_rate(d, period):
    """log growth per second of max |d| between the second and the last quarter of the run."""
    n = len(d) // 4
    return math.log(np.abs(d[3 * n:]).max() / np.abs(d[n:2 * n]).max()) / (2 * n * period)


def dominant_rate(d, period, max_order=6):
    """log |z| / T of the sequence's dominant pole, from the data alone: d_k of a linear loop
    obeys a linear recurrence whose order is the rank of its Hankel matrix; its largest root."""
    d = np.asarray(d) / np.abs(d).max()
    for order in range(1, max_order + 1):
        hankel = np.array([d[k:k + order] for k in range(len(d) - order)])
        coefficients, *_ = np.linalg.lstsq(hankel, d[order:], rcond=None)
        if np.abs(hankel @ coefficients - d[order:]).max() < 1e-6:
            break
    roots = np.roots(np.concatenate(([1.0], -coefficients[::-1])))
    return math.log(np.abs(roots).max()) / period


CASES = [  # law, gains, the gain the theory predicts
    ("stiffness", {"k_f": 0.01}, "k_f"),
    ("admittance", {"kp": 0.0008, "ki": 0.05}, "ki"),
    ("admittance", {"kp": 0.008, "ki": 0.01, "kd": 1e-6}, "kp"),
    ("hybrid", {"kp": 5.0, "ki": 300.0}, "ki"),   # (k_p 10: k_i,crit 820, x 1.25 > its range)
    ("hybrid", {"kp": 10.0, "ki": 7.0}, "kp"),
    ("impedance", {"mass": 2.0}, "mass"),
]


@pytest.mark.parametrize("name, gains, gain", CASES, ids=[f"{c[0]}.{c[2]}" for c in CASES])
def test_the_real_law_on_the_sampled_plant_follows_the_discrete_eigen_model(name, gains, gain):
    mass, period, periods = 3.0, 0.001, 150
    loop = ContactLoop(period, K, mass, WN, ZETA)
    sim = brute_force(name, gains, mass, period, periods)
    model = predicted(loop, discrete_law(name, gains, period), periods)
    assert np.abs(sim - model).max() < 1e-4 * np.abs(model).max()


@pytest.mark.parametrize("name, gains, gain", CASES, ids=[f"{c[0]}.{c[2]}" for c in CASES])
def test_brute_force_decays_below_the_critical_gain_and_grows_above_at_the_predicted_rate(
        name, gains, gain):
    mass, period, periods = 3.0, 0.001, 300
    loop = ContactLoop(period, K, mass, WN, ZETA)
    controller = {f"{name}.{key}": value for key, value in gains.items()}
    critical = predicted_gain(f"{name}.{gain}", controller, loop)
    assert math.isfinite(critical)
    increasing = stability.PREDICTED_GAINS[f"{name}.{gain}"][2]
    for factor, grows in ((0.8, False), (1.25, True)):
        probe = {**gains, gain: critical * (factor if increasing else 1.0 / factor)}
        d = brute_force(name, probe, mass, period, periods)
        expected = growth_rate(loop, discrete_law(name, probe, period))
        assert (envelope_rate(d, period) > 0.0) == grows, (factor, expected)
        assert dominant_rate(d, period) == pytest.approx(expected, rel=0.02, abs=0.05)


@settings(max_examples=6, deadline=None)
@given(period=st.sampled_from([0.001, 0.002, 0.003]), mass=st.floats(1.5, 6.0),
       factor=st.one_of(st.floats(0.5, 0.95), st.floats(1.05, 1.5)))
def test_stiffness_growth_rate_matches_the_spectral_radius_over_periods_and_masses(
        period, mass, factor):
    loop = ContactLoop(period, K, mass, WN, ZETA)
    critical = predicted_gain("stiffness.k_f", {}, loop)
    law = stiffness_law(period, critical * factor)
    model = predicted(loop, law, 200)
    sim = brute_force("stiffness", {"k_f": critical * factor}, mass, period, 200)
    # the linear regime only: a growing oscillation (1.5x the limit for 0.6 s) reaches the law's
    # force clamp and back-off, which no linear model has; 1 mm is 5 N on the wall
    linear = int(np.argmax(np.abs(model) > 1e-3)) or len(model)
    assert linear >= 20
    assert np.abs(sim[:linear] - model[:linear]).max() < 1e-4 * np.abs(model[:linear]).max()
    assert (spectral_radius(closed_loop(loop, law)) < 1.0) == (factor < 1.0)


def test_the_stiffness_limit_is_the_measured_exact_value_for_any_tip_mass():
    # K_F,crit 0.01266 / 0.00623 / 0.00408 at 1 / 2 / 3 ms (the servo is mass-scaled; the
    # wall's own k_SE / m is small against wn^2 K_F k_SE): 2-6x below the old closed form
    for period, expected in ((0.001, 0.01266), (0.002, 0.00623), (0.003, 0.00408)):
        for mass in (2.0, 3.5, 5.0):
            value = predicted_gain("stiffness.k_f", {}, ContactLoop(period, K, mass))
            assert value == pytest.approx(expected, rel=0.003)
            assert stiffness_approximation(WN, period, K) > 2.0 * value
    assert math.isnan(stiffness_approximation(50.0, 0.03, K))  # wn T > 1


def test_the_arm_loop_of_a_point_mass_is_the_one_dimensional_loop():
    # J = I and M = diag(m): the 12-state arm model reduces to the 1-D one along the normal
    mass, period = 3.0, 0.002
    arm = ArmContactLoop(PointMass(mass=mass), (X_E,) + (0.0,) * 5, (1.0, 0.0, 0.0), period, K)
    one = ContactLoop(period, K, mass)
    for gain in stability.PREDICTED_GAINS:
        assert predicted_gain(gain, {}, arm) == pytest.approx(predicted_gain(gain, {}, one),
                                                              rel=1e-6)


def test_the_integrator_limits_depend_on_the_servo_lag_not_on_the_sample_time_alone():
    # the old ideal-servo closed form 2 (1 + k_p k_SE) / (k_SE T) gave 2 at 1 ms; with the
    # servo's lag the loop goes unstable an order of magnitude lower, nearly as T -> 0
    at_1ms = predicted_gain("admittance.ki", {}, ContactLoop(0.001, K, 3.0))
    fine = predicted_gain("admittance.ki", {}, ContactLoop(1e-5, K, 3.0))
    assert at_1ms < 0.2 and fine == pytest.approx(at_1ms, rel=0.15)


def test_critical_value_scans_from_the_stable_end_both_ways():
    assert critical_value(lambda g: g / 0.0123, 1e-4, 1.0) == pytest.approx(0.0123, rel=1e-8)
    assert critical_value(lambda m: 5.0 / m, 0.05, 20.0, increasing=False) == \
        pytest.approx(5.0, rel=1e-8)
    assert math.isnan(critical_value(lambda g: 0.5, 1e-4, 1.0))       # never unstable
    assert math.isnan(critical_value(lambda g: 2.0, 1e-4, 1.0))       # unstable everywhere
    assert critical_value(lambda g: g / 0.0123, 1e-4, 1.0, guess=0.011) == \
        pytest.approx(0.0123, rel=1e-8)
    with pytest.raises(ValueError, match="low < high"):
        critical_value(lambda g: g, 1.0, 0.5)


def test_bad_loop_constants_and_unknown_gains_are_refused():
    with pytest.raises(ValueError, match="period"):
        ContactLoop(0.0, K)
    with pytest.raises(ValueError, match="zeta"):
        ContactLoop(0.001, K, zeta=-1.0)
    with pytest.raises(ValueError, match="no prediction"):
        predicted_gain("explicit_force.kp", {}, ContactLoop(0.001, K))
    assert stability.critical_gain("explicit_force.kp", {}, 0.001, K) == (pytest.approx(
        float("nan"), nan_ok=True), "")


def test_bisection_brackets_the_boundary_in_log_space_both_ways():
    good, bad = bisect(lambda g: g < 0.0123, 1e-4, 1.0, iterations=30)
    assert good < 0.0123 <= bad and bad / good < 1.001
    good, bad = bisect(lambda m: m > 5.0, 0.05, 20.0, iterations=30, increasing=False)
    assert bad <= 5.0 < good
    with pytest.raises(ValueError, match="still stable"):
        bisect(lambda g: True, 1.0, 2.0)
    with pytest.raises(ValueError, match="unstable already"):
        bisect(lambda g: False, 1.0, 2.0)


def test_the_report_sets_measured_beside_predicted_with_the_ratio_and_the_model_limits(tmp_path):
    from puma_force_control.tools.report import limit_ratio, stability_section
    rows = [
        {"law": "stiffness", "gain": "stiffness.k_f", "period": 0.001, "stable": 0.0125,
         "unstable": 0.015, "note": "", "probes": [(0.0125, ""), (0.015, "3 contact losses")],
         "predicted": stability.critical_gain("stiffness.k_f", {}, 0.001, K)},
        {"law": "impedance", "gain": "impedance.mass", "period": 0.001, "stable": 5.39,
         "unstable": 4.47, "note": "", "probes": [(5.39, ""), (4.47, "3 contact losses")],
         "predicted": stability.critical_gain("impedance.mass", {}, 0.001, K)},
        # a row of before the exact theory: its closed form
        {"law": "hybrid", "gain": "hybrid.ki", "period": 0.001, "stable": float("nan"),
         "unstable": float("nan"), "note": "still stable at 1000", "probes": [(7.0, "")],
         "closed_form": (2.2e4, "2 (1 + k_p) / T")},
    ]
    assert limit_ratio(rows[0]) == pytest.approx(math.sqrt(0.0125 * 0.015) / 0.01266, rel=1e-3)
    assert math.isnan(limit_ratio(rows[2]))
    lines = stability_section(rows, tmp_path)
    stiffness, impedance, hybrid = (next(line for line in lines if f"`{g}`" in line)
                                    for g in ("stiffness.k_f", "impedance.mass", "hybrid.ki"))
    assert "| 1.08 |" in stiffness and "| - |" in stiffness
    assert "bounce" in impedance and "0.0127" in stiffness
    assert "| - |" in hybrid and "still stable at 1000" in hybrid
    assert (tmp_path / "stability_limits.png").exists()


def test_the_arm_loop_predicts_the_nonlinear_arm_where_the_one_axis_loop_does_not():
    # The PUMA's rigid-body dynamics (the model's forward dynamics, RK4 at T/5) pressed on a
    # wall along x with the real admittance law: the inner loop scales K_p by diag(M), which the
    # 12-state arm loop has and the 1-D loop (mass-scaled servo) has not. Its k_i,crit is
    # twice the 1-D one at this pose: at 0.8 of it (unstable for the 1-D loop) the arm decays,
    # at 1.25 of it the arm grows.
    from puma_force_control.robots import load_robot
    model = load_robot()
    q_eq = np.array(model.initial_joint_positions, float)
    p_eq, rotation = model.fk(q_eq)
    normal = np.array([1.0, 0.0, 0.0])
    wall = p_eq[0] - F_D / K
    period, substeps, periods = 0.001, 5, 150
    arm = ArmContactLoop(model, tuple(q_eq), tuple(normal), period, K)
    critical = predicted_gain("admittance.ki", {}, arm)
    one_axis = predicted_gain("admittance.ki", {}, ContactLoop(
        period, K, stability.tip_mass(model, q_eq, normal)))
    assert 0.8 * critical > 1.25 * one_axis

    def force(q):
        return np.array([K * max(0.0, model.fk(q)[0][0] - wall), 0.0, 0.0])

    def accel(q, qd, tau):
        return model.forward_dynamics(q, qd, tau - model.jacobian(q)[:3].T @ force(q))

    def run(ki):
        law = ALGORITHMS["admittance"](JointSpaceInnerLoop(model, WN, ZETA), ki=ki)
        reference = Reference(p_eq + 0.005 * normal, rotation, force=F_D * normal)
        hold = model.nonlinear_torque(q_eq, np.zeros(6)) + model.jacobian(q_eq)[:3].T @ force(q_eq)
        law.reset(Measurement(0.0, q_eq, np.zeros(6), force(q_eq)), reference, torque=hold)
        q = q_eq + np.linalg.solve(model.jacobian(q_eq), np.r_[DISPLACEMENT * normal, 0, 0, 0])
        qd, h, out = np.zeros(6), period / substeps, []
        for k in range(periods):
            out.append(model.fk(q)[0][0] - p_eq[0])
            tau = law.step(Measurement(k * period, q, qd, force(q)), reference, period)
            for _ in range(substeps):
                k1q, k1v = qd, accel(q, qd, tau)
                k2q, k2v = qd + 0.5 * h * k1v, accel(q + 0.5 * h * k1q, qd + 0.5 * h * k1v, tau)
                k3q, k3v = qd + 0.5 * h * k2v, accel(q + 0.5 * h * k2q, qd + 0.5 * h * k2v, tau)
                k4q, k4v = qd + h * k3v, accel(q + h * k3q, qd + h * k3v, tau)
                q = q + h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
                qd = qd + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        return np.array(out)

    assert envelope_rate(run(0.8 * critical), period) < 0.0
    assert envelope_rate(run(1.25 * critical), period) > 0.0
