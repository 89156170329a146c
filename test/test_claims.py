"""Every claim check on synthetic runs: where it must PASS and where it must FAIL."""
import math

import numpy as np
import pytest

from puma_force_control.analysis import RunSeries
from puma_force_control.tools import claims

DT = 0.002
U1, U2 = np.eye(3)[0], np.eye(3)[1]


def run(force, t_end=6.0, tip=None, reference=None, desired=None, path_end=None,
        switch_time=None, label="run", parameters=None, extra=None):
    """A run of ``force(t)`` (N along u1, or (N, 3)), tip and reference (callables or arrays)."""
    t = np.arange(0.0, t_end, DT)
    f = np.asarray(force(t) if callable(force) else force, float)
    f = f if f.ndim == 2 else np.outer(f, U1)
    def column(value, default):
        value = default if value is None else value
        return np.asarray(value(t) if callable(value) else value, float)
    tip = column(tip, lambda t: np.column_stack([0.6 + 0 * t, 0.1 * np.cos(t), 0.1 * np.sin(t)]))
    reference = column(reference, tip)
    desired = column(desired, lambda t: np.outer(np.full(len(t), 15.0), U1))
    return RunSeries(t, tip, f, reference, desired, path_start=0.0,
                     path_end=t_end - 1.0 if path_end is None else path_end,
                     switch_time=switch_time,
                     labels={"run": label, "parameters": parameters or {}}, extra=extra or {})


def contact_from(t0, level):
    """0 before t0, then ``level(t)`` (a callable) or a constant."""
    return lambda t: np.where(t >= t0, level(t) if callable(level) else level, 0.0)


def chatter(t0, level=1.0):
    """Contact lost and regained every 10 ms after t0: an unstable loop."""
    return lambda t: np.where((t >= t0) & (np.floor((t - t0) / 0.01) % 2 == 0), level, 0.0)


def verdict(check, runs):
    claim = check(runs)
    assert claim is not None
    return claim


# -- 1 stiffness -----------------------------------------------------------------------------

def stiffness_runs(largest_unstable=True, decreasing=True, slope=-0.3):
    levels = {"k_f=0.0001": 14.0, "k_f=0.001": 4.0 if decreasing else 16.0, "k_f=0.01": 0.5}
    group = {label: run(contact_from(0.1, lambda t, lv=lv: lv + slope * lv / 14.0 * t),
                        label=label) for label, lv in levels.items()}
    group["k_f=0.02"] = run(chatter(0.1) if largest_unstable else contact_from(0.1, 0.3))
    return {"stiffness_line_kf": group}


def test_stiffness_passes_when_force_falls_with_kf_unstable_above_001_and_drifts():
    assert verdict(claims.claim_stiffness, stiffness_runs()).passed


@pytest.mark.parametrize("broken", [dict(largest_unstable=False), dict(decreasing=False),
                                    dict(slope=+0.3)])
def test_stiffness_fails_without_its_instability_its_trend_or_its_drift(broken):
    claim = verdict(claims.claim_stiffness, stiffness_runs(**broken))
    assert not claim.passed and claim.reason


# -- 2 decoupling ----------------------------------------------------------------------------

def decoupling_runs(shift):
    base = run(contact_from(0.1, 14.0), label="a")
    moved = run(contact_from(0.1, 4.0), label="b",
                tip=lambda t: np.column_stack([0.6 + 0 * t, 0.1 * np.cos(t) + shift,
                                               0.1 * np.sin(t)]))
    return {"stiffness_circle_kf": {"a": base, "b": moved}}


def test_decoupling_passes_within_a_few_percent_of_the_travel_and_predicts_the_coupling():
    claim = verdict(claims.claim_decoupling, decoupling_runs(0.002))  # 1 % of 0.2 m
    assert claim.passed and "predicts" in claim.evidence


def test_decoupling_fails_when_the_force_gain_moves_the_tangential_path():
    assert not verdict(claims.claim_decoupling, decoupling_runs(0.02)).passed  # 10 %


# -- 3 impedance -----------------------------------------------------------------------------

def impedance_runs(excursion_low, force_low):
    def bounced(excursion, level):
        return run(contact_from(0.1, level), tip=lambda t: np.column_stack(
            [0.6 - excursion * np.sin(np.clip(t - 0.1, 0, np.pi)) * (t > 0.1), 0 * t, 0 * t]))
    return {"impedance_line_wn": {"wn=15": bounced(0.01, 1.3),
                                  "wn=6": bounced(excursion_low, force_low)}}


def test_impedance_passes_with_more_excursion_and_less_force_at_lower_wn():
    assert verdict(claims.claim_impedance, impedance_runs(0.036, 0.35)).passed


@pytest.mark.parametrize("excursion, force", [(0.01, 0.35), (0.036, 1.3)])
def test_impedance_fails_without_either_effect(excursion, force):
    assert not verdict(claims.claim_impedance, impedance_runs(excursion, force)).passed


# -- 4 set-point -----------------------------------------------------------------------------

def step_desired(t):
    return np.outer(np.where(t >= 4.0, 10.0, 15.0), U1)


def set_point_runs(hybrid_follows=True, stiffness_moves=False):
    follow = contact_from(0.1, lambda t: np.where(t >= 4.2, 10.0, 15.0))
    stuck = contact_from(0.1, 15.0)
    still = contact_from(0.1, lambda t: np.where((t >= 4.0) & stiffness_moves, 8.0, 13.5))
    group = {"admittance": run(follow, t_end=7.0, desired=step_desired),
             "hybrid": run(follow if hybrid_follows else stuck, t_end=7.0, desired=step_desired),
             "stiffness": run(still, t_end=7.0, desired=step_desired),
             "impedance": run(contact_from(0.1, 1.3), t_end=7.0, desired=step_desired)}
    return {"set_point_step": group}


def test_set_point_passes_when_force_laws_follow_and_compensators_do_not():
    assert verdict(claims.claim_set_point, set_point_runs()).passed


@pytest.mark.parametrize("broken", [dict(hybrid_follows=False), dict(stiffness_moves=True)])
def test_set_point_fails_otherwise(broken):
    assert not verdict(claims.claim_set_point, set_point_runs(**broken)).passed


# -- 5 hybrid gains --------------------------------------------------------------------------

def hybrid_runs(overshoot_grows=True):
    def approach(final, gap, rate, overshoot=0.0):
        return contact_from(0.2, lambda t: final - gap * np.exp(-rate * (t - 0.2))
                            + overshoot * np.exp(-rate * (t - 0.2)) * np.sin(
                                np.clip(8.0 * (t - 0.2), 0.0, np.pi)))
    group = {"kp=10 ki=7": run(approach(15.0, 1.4, 2.0)),          # 5 % band after 0.31 s
             "kp=10 ki=2": run(approach(14.0, 0.4, 0.5)),          # a 1 N steady error
             "kp=10 ki=15": run(approach(15.0, 0.0, 3.0, 6.0 if overshoot_grows else 0.0)),
             "kp=20 ki=7": run(approach(15.0, 1.4, 5.0))}          # 5 % band after 0.12 s
    return {"hybrid_line_gains": group}


def test_hybrid_gains_pass_with_ki_overshoot_small_ki_error_and_kp_timing():
    assert verdict(claims.claim_hybrid_gains, hybrid_runs()).passed


def test_hybrid_gains_fail_when_no_gain_overshoots():
    claim = verdict(claims.claim_hybrid_gains, hybrid_runs(overshoot_grows=False))
    assert not claim.passed and "overshoot" in claim.reason


# -- 6 hybrid later --------------------------------------------------------------------------

@pytest.mark.parametrize("t_hybrid, passed", [(0.17, True), (0.03, False)])
def test_hybrid_reaches_the_surface_later(t_hybrid, passed):
    group = {"hybrid": run(contact_from(t_hybrid, 15.0)), "admittance": run(contact_from(0.06, 15.0))}
    assert verdict(claims.claim_hybrid_later, {"line_all": group}).passed is passed


# -- 7 discontinuous -------------------------------------------------------------------------

def corner_runs(transient=True, softer_matters=True, past_corner=True):
    def force(t):
        f = np.zeros((len(t), 3))
        f[:, 0] = np.where((t > 0.1) & (t < 3.0), 15.0, 0.0)
        f[:, 1] = np.where(t >= 3.0, 15.0 + (8.0 * np.exp(-20 * (t - 3.0)) if transient
                                             else 0.0), 0.0)
        return f

    def tip(extra):
        def positions(t):
            p = np.column_stack([0.6 + 0 * t, 0.05 * np.cos(t), 0.05 * np.sin(t)])
            p[:, 1] += (0.001 if extra >= 0 else -0.001) + (
                extra * np.exp(-10 * np.clip(t - 3.0, 0, None)) * (t >= 3.0))
            return p
        return positions

    reference = lambda t: np.column_stack([0.6 + 0 * t, 0.05 * np.cos(t), 0.05 * np.sin(t)])
    bump = 0.004 if transient else 0.0
    desired = lambda t: np.where((t >= 3.0)[:, None], 15.0 * U2, 15.0 * U1)
    common = dict(t_end=6.0, switch_time=3.0, reference=reference, desired=desired)
    group = {label: run(force, tip=tip(bump), **common) for label in ("stiffness", "admittance")}
    sign = 1.0 if past_corner else -1.0   # short of the corner: no overshoot at all
    gains = {"u2 as u1": run(force, tip=tip(sign * (0.006 if softer_matters else 0.003)),
                             **common),
             "u2 softer": run(force, tip=tip(sign * 0.003), **common)}
    return {"discontinuous_all": group, "admittance_discontinuous_u2": gains}


def test_discontinuous_passes_with_transients_and_the_softer_u2_gains_mattering():
    assert verdict(claims.claim_discontinuous, corner_runs()).passed


@pytest.mark.parametrize("broken", [dict(transient=False), dict(softer_matters=False),
                                    dict(past_corner=False)])
def test_discontinuous_fails_without_a_transient_or_a_gain_effect(broken):
    """past_corner=False: both gain sets stay short of the corner's reference (the deeper one
    twice as far short): neither overshoots, whatever the ratio of the two."""
    assert not verdict(claims.claim_discontinuous, corner_runs(**broken)).passed


# -- 8 bounce --------------------------------------------------------------------------------

def bouncing(out_factor):
    """Contacts of 50 ms every 250 ms: the tip flies in at 0.2 m/s and leaves at out_factor x."""
    t = np.arange(0.0, 3.0, DT)
    phase = np.mod(t, 0.25)
    v_in, v_out = 0.2, -0.2 * out_factor
    v = np.select([phase < 0.05, phase < 0.10, phase < 0.20],
                  [v_in + (v_out - v_in) * phase / 0.05, v_out,
                   v_out + (v_in - v_out) * (phase - 0.10) / 0.10], v_in)
    x = 0.6 + np.cumsum(v) * DT
    tip = np.column_stack([x, 0 * t, 0 * t])
    return run(np.where(phase < 0.05, 10.0, 0.0), t_end=3.0, tip=tip, reference=tip)


@pytest.mark.parametrize("factor, passed", [(1.5, True), (0.5, False)])
def test_bounce_compares_the_leaving_to_the_approach_speed(factor, passed):
    claim = verdict(claims.claim_bounce, {"impedance_bounce": {"M=1 wn=15": bouncing(factor)}})
    assert claim.passed is passed and "bounces" in claim.evidence


# -- 9 error mapping -------------------------------------------------------------------------

@pytest.mark.parametrize("jacobian_diverges, passed", [(True, True), (False, False)])
def test_error_mapping_needs_ik_to_recover_where_the_inverse_jacobian_does_not(
        jacobian_diverges, passed):
    ik = run(contact_from(0.1, 15.0), extra={"divergences": 0})
    jac = run(contact_from(5.0 if jacobian_diverges else 0.1, 15.0),
              extra={"divergences": 2 if jacobian_diverges else 0})
    claim = verdict(claims.claim_error_mapping,
                    {"error_mapping_large_error": {"ik": ik, "jacobian_inverse": jac}})
    assert claim.passed is passed
    # the start next to the singularity is reported, not judged (the thesis names large errors)
    both = verdict(claims.claim_error_mapping,
                   {"error_mapping_large_error": {"ik": ik, "jacobian_inverse": jac},
                    "error_mapping_singular": {"ik": ik, "jacobian_inverse": ik}})
    assert both.passed is passed and "elbow singularity" in both.evidence


# -- 10 start transient ----------------------------------------------------------------------

@pytest.mark.parametrize("sign, passed", [(+1.0, True), (-1.0, False)])
def test_start_transient_wants_the_tip_to_move_against_the_circle(sign, passed):
    reference = lambda t: np.column_stack([0.6 + 0 * t, -0.1 * t, 0 * t])
    tip = lambda t: np.column_stack([0.45 + 0 * t, sign * 0.2 * np.minimum(t, 0.05), 0 * t])
    group = {law: run(contact_from(0.1, 15.0), tip=tip, reference=reference)
             for law in ("stiffness", "impedance", "admittance")}
    assert verdict(claims.claim_start_transient, {"circle_all": group}).passed is passed


# -- 11 hybrid chattering --------------------------------------------------------------------

def with_modes(toggles):
    t = np.arange(0.0, 4.0, DT)
    mode = np.ones(len(t))
    for k in range(toggles):
        mode[(t > 1.0 + 0.02 * k) & (t <= 1.01 + 0.02 * k)] = 0.0
    error = np.outer(mode, U1)
    force = np.where((t > 0.1) & ((t < 1.0) | (t > 1.2)), 15.0, 0.0)
    return run(force, t_end=4.0, extra={"force_error": error})


@pytest.mark.parametrize("toggles, passed", [(20, True), (1, False)])
def test_chattering_counts_mode_switches_per_contact_loss(toggles, passed):
    group = {"hybrid, switch at contact": with_modes(toggles),
             "hybrid, hysteresis and dwell": with_modes(1),
             "admittance": run(contact_from(0.1, 15.0), t_end=4.0)}
    assert verdict(claims.claim_hybrid_chattering, {"hybrid_contact_loss": group}).passed is passed


# -- 12 environment stiffness ----------------------------------------------------------------

@pytest.mark.parametrize("soft_unstable, passed", [(True, True), (False, False)])
def test_environment_claim_wants_the_soft_wall_to_destabilise(soft_unstable, passed):
    settle = contact_from(0.1, lambda t: 15.0 + 5.0 * np.exp(-10 * (t - 0.1)))
    group = {"k_E=1e+06": run(settle),
             "k_E=5000": run(chatter(0.1, 15.0) if soft_unstable else
                             contact_from(0.1, 15.0))}
    assert verdict(claims.claim_admittance_environment,
                   {"admittance_environment": group}).passed is passed


# -- 13 two-sided ----------------------------------------------------------------------------

@pytest.mark.parametrize("fewer, passed", [(True, True), (False, False)])
def test_two_sided_laws_must_lose_contact_less(fewer, passed):
    one = run(chatter(0.5, 5.0))
    two = run(contact_from(0.1, 5.0)) if fewer else run(chatter(0.3, 5.0))
    group = {"impedance, one-sided": one, "impedance, two-sided": two}
    assert verdict(claims.claim_two_sided, {"two_sided": group}).passed is passed


# -- 14 variable force -----------------------------------------------------------------------

@pytest.mark.parametrize("lag, passed", [(0.05, True), (0.8, False)])
def test_variable_force_is_tracked_within_a_fifth_of_its_variation(lag, passed):
    sine = lambda t: np.outer(15.0 + 5.0 * np.sin(np.pi * t), U1)
    tracked = contact_from(0.1, lambda t: 15.0 + 5.0 * np.sin(np.pi * (t - lag)))
    group = {"admittance, sine": run(tracked, desired=sine, path_end=6.0)}
    assert verdict(claims.claim_variable_force, {"variable_force": group}).passed is passed


# -- 15 first-order impedance ----------------------------------------------------------------

@pytest.mark.parametrize("measured, passed", [(None, True), (13.0, False)])
def test_first_order_impedance_follows_the_series_spring_prediction(measured, passed):
    # stiffness: 5 mm overrun, 13.5 N -> total compliance 3.7e-4; + 2 zeta K_F2 / wn = 1.6e-4
    expected = 0.005 / (0.005 / 13.5 + 2.0 * 0.8 * 0.005 / 50.0)
    params = {"trajectory": {"surface_offset": 0.005}}
    group = {"stiffness": run(contact_from(0.3, 13.5), parameters=params),
             "first_order_impedance": run(contact_from(0.3, measured or expected),
                                          parameters=params)}
    assert verdict(claims.claim_first_order_impedance, {"line_all": group}).passed is passed


def test_claims_without_their_groups_are_left_out():
    assert claims.evaluate_claims({}) == []
    # the K_F sweep serves the stiffness, decoupling and bounce claims
    assert [c.number for c in claims.evaluate_claims(stiffness_runs())] == ["1", "2", "8"]
    assert math.isnan(claims._first_contact(run(lambda t: 0.0 * t)))
