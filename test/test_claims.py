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


def reproduced(claim):
    return claim.verdict == claims.REPRODUCED


# -- 1 stiffness -----------------------------------------------------------------------------

def stiffness_runs(largest_unstable=True, decreasing=True, slope=-1.0):
    levels = {"k_f=0.0001": 14.0, "k_f=0.001": 4.0 if decreasing else 16.0, "k_f=0.01": 0.5}
    group = {label: run(contact_from(0.1, lambda t, lv=lv: lv + slope * lv / 14.0 * t),
                        label=label) for label, lv in levels.items()}
    group["k_f=0.02"] = run(chatter(0.1) if largest_unstable else contact_from(0.1, 0.3))
    return {"stiffness_line_kf": group}


def test_stiffness_passes_when_force_falls_with_kf_unstable_above_001():
    assert reproduced(verdict(claims.claim_stiffness, stiffness_runs()))


@pytest.mark.parametrize("broken", [dict(largest_unstable=False), dict(decreasing=False)])
def test_stiffness_fails_without_its_instability_or_its_trend(broken):
    claim = verdict(claims.claim_stiffness, stiffness_runs(**broken))
    assert claim.verdict == claims.NOT_REPRODUCED and claim.reason


@pytest.mark.parametrize("line_slope, circle_slope, ok", [
    (-1.0, -1.0, True),      # -1 N/s of 14 N over ~4.4 s: about -30 %
    (-0.1, -1.0, False),     # -3 %: a negative slope, no real effect
    (-1.0, +0.3, False)])    # the circle's force rises
def test_stiffness_drift_needs_a_real_fall_on_the_line_and_the_circle(line_slope, circle_slope,
                                                                     ok):
    runs = {"stiffness_line_kf": stiffness_runs(slope=line_slope)["stiffness_line_kf"],
            "stiffness_circle_kf": {k: v for k, v in stiffness_runs(
                slope=circle_slope)["stiffness_line_kf"].items() if k != "k_f=0.02"}}
    claim = verdict(claims.claim_stiffness_drift, runs)
    assert reproduced(claim) is ok
    if circle_slope > 0:
        assert "rises" in claim.reason and "circle" in claim.reason


# -- 2 decoupling ----------------------------------------------------------------------------

def decoupling_runs(shift):
    base = run(contact_from(0.1, 14.0), label="a")
    moved = run(contact_from(0.1, 4.0), label="b",
                tip=lambda t: np.column_stack([0.6 + 0 * t, 0.1 * np.cos(t) + shift,
                                               0.1 * np.sin(t)]))
    return {"stiffness_circle_kf": {"a": base, "b": moved}}


def test_decoupling_passes_within_a_few_percent_of_the_travel_and_predicts_the_coupling():
    claim = verdict(claims.claim_decoupling, decoupling_runs(0.002))  # 1 % of 0.2 m
    assert reproduced(claim) and "predicts" in claim.evidence


def test_decoupling_fails_when_the_force_gain_moves_the_tangential_path():
    assert not reproduced(verdict(claims.claim_decoupling, decoupling_runs(0.02)))  # 10 %


# -- 3 impedance -----------------------------------------------------------------------------

def impedance_runs(excursion_low, force_low):
    def bounced(excursion, level):
        return run(contact_from(0.1, level), tip=lambda t: np.column_stack(
            [0.6 - excursion * np.sin(np.clip(t - 0.1, 0, np.pi)) * (t > 0.1), 0 * t, 0 * t]))
    return {"impedance_line_wn": {"wn=15": bounced(0.01, 1.3),
                                  "wn=6": bounced(excursion_low, force_low)}}


def test_impedance_passes_with_more_excursion_and_less_force_at_lower_wn():
    assert reproduced(verdict(claims.claim_impedance, impedance_runs(0.036, 0.35)))


@pytest.mark.parametrize("excursion, force", [(0.01, 0.35), (0.036, 1.3)])
def test_impedance_fails_without_either_effect(excursion, force):
    assert not reproduced(verdict(claims.claim_impedance, impedance_runs(excursion, force)))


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


def test_set_point_passes_when_force_laws_follow():
    assert reproduced(verdict(claims.claim_set_point, set_point_runs()))
    assert not reproduced(verdict(claims.claim_set_point, set_point_runs(hybrid_follows=False)))


def test_compensators_ignoring_f_d_is_a_check_not_a_reproduction():
    claim = verdict(claims.claim_set_point_compensators, set_point_runs())
    assert claim.verdict == claims.CHECK and "by construction" in claim.reason
    moved = verdict(claims.claim_set_point_compensators, set_point_runs(stiffness_moves=True))
    assert moved.verdict == claims.NOT_REPRODUCED and "bug" in moved.reason


def test_a_back_off_is_flagged_in_every_claim_its_run_feeds():
    runs = set_point_runs()
    runs["set_point_step"]["hybrid"].extra["backoffs"] = 30
    by_number = {c.number: c for c in claims.evaluate_claims(runs)}
    assert by_number["4"].backoffs == ["set_point_step/hybrid: 30"]
    assert by_number["4b"].backoffs == []        # it reads stiffness and impedance only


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


def test_hybrid_gains_pass_with_ki_overshoot_and_small_ki_error_and_state_the_impact_speed():
    claim = verdict(claims.claim_hybrid_gains, hybrid_runs())
    assert reproduced(claim) and "impact speed" in claim.evidence


def test_hybrid_gains_fail_when_no_gain_overshoots_even_if_a_fast_impact_shows_it():
    runs = hybrid_runs(overshoot_grows=False)
    runs[claims.HYBRID_OFFSET_GROUP] = hybrid_runs()["hybrid_line_gains"]
    claim = verdict(claims.claim_hybrid_gains, runs)
    assert not reproduced(claim) and "overshoot" in claim.reason
    assert "20 mm offset" in claim.reason and "20 mm behind the wall" in claim.evidence


def test_hybrid_kp_needs_a_settling_change_at_some_offset():
    assert reproduced(verdict(claims.claim_hybrid_kp, hybrid_runs()))
    same = hybrid_runs()
    same["hybrid_line_gains"]["kp=20 ki=7"] = same["hybrid_line_gains"]["kp=10 ki=7"]
    claim = verdict(claims.claim_hybrid_kp, same)
    assert not reproduced(claim) and "every offset" in claim.reason


@pytest.mark.parametrize("grows", [True, False])
def test_hybrid_on_the_circle_is_judged_as_the_line(grows):
    runs = {"hybrid_circle_gains": hybrid_runs(grows)["hybrid_line_gains"]}
    assert reproduced(verdict(claims.claim_hybrid_circle, runs)) is grows


# -- 6 hybrid later --------------------------------------------------------------------------

@pytest.mark.parametrize("t_hybrid, passed", [(0.17, True), (0.03, False)])
def test_hybrid_reaches_the_surface_later(t_hybrid, passed):
    group = {"hybrid": run(contact_from(t_hybrid, 15.0)), "admittance": run(contact_from(0.06, 15.0))}
    assert reproduced(verdict(claims.claim_hybrid_later, {"line_all": group})) is passed


# -- 7 discontinuous -------------------------------------------------------------------------

def depth(penetration, overshoot):
    """Depth past the first touch (m), tau s after it: settles at ``penetration`` after an
    overshoot of about ``overshoot``."""
    return lambda tau: np.where(tau >= 0.0, penetration * (1 - np.exp(-30 * tau)) + overshoot * (
        np.exp(-5 * tau) - np.exp(-30 * tau)) * 1.6, 0.0)


def corner_run(corner_overshoot, start_overshoot=0.002, force_bump=8.0):
    """u1 contact from 0.1 s to the switch at 3 s, u2 after it (the seam at y = 0.1 m)."""
    p1, p2 = depth(0.003, start_overshoot), depth(0.003, corner_overshoot)

    def force(t):
        f = np.zeros((len(t), 3))
        f[:, 0] = np.where((t > 0.1) & (t < 3.0), 15.0, 0.0)
        f[:, 1] = np.where(t >= 3.0, 15.0 + force_bump * np.exp(-20 * (t - 3.0)), 0.0)
        return f

    def tip(t):
        x = np.where(t < 3.0, 0.6 + p1(t - 0.1), 0.6 - 0.01 * (t - 3.0))
        y = np.where(t < 3.0, 0.1 - 0.02 * (3.0 - t), 0.1 + p2(t - 3.0))
        return np.column_stack([x, y, 0.0 * t])

    desired = lambda t: np.where((t >= 3.0)[:, None], 15.0 * U2, 15.0 * U1)
    return run(force, t_end=6.0, tip=tip, switch_time=3.0, desired=desired, path_end=5.5)


def corner_runs(transient=True, softer_matters=True):
    stiffness = corner_run(0.002 if transient else 0.0, force_bump=8.0 if transient else 0.0)
    gains = {"u2 as u1": corner_run(0.006 if softer_matters else 0.0033),
             "u2 softer": corner_run(0.003)}
    return {"discontinuous_all": {"stiffness": stiffness}, "admittance_discontinuous_u2": gains}


def test_the_corner_measures_overshoot_against_the_settled_penetration_and_the_start():
    c = claims._corner(corner_run(0.004))
    # from the first sample in contact, already a sample deep
    assert c["start_penetration"] == pytest.approx(0.003, rel=0.15)
    assert c["corner_penetration"] == pytest.approx(0.003, rel=0.15)
    assert c["corner"] > 1.5 * c["start"] and c["start"] > 0.001   # overshoots of 4 and 2 mm


def test_discontinuous_passes_with_transients_and_great_overshoots_of_the_u1_gains():
    assert reproduced(verdict(claims.claim_discontinuous, corner_runs()))


@pytest.mark.parametrize("broken", [dict(transient=False), dict(softer_matters=False)])
def test_discontinuous_fails_without_a_transient_or_a_gain_effect(broken):
    """softer_matters=False: the u1 gains overshoot past the settled depth by more than the
    softer ones, but by only 10 %: no 'great' overshoot."""
    claim = verdict(claims.claim_discontinuous, corner_runs(**broken))
    assert claim.verdict == claims.NOT_REPRODUCED and claim.reason


@pytest.mark.parametrize("transient", [True, False])
def test_impedance_on_the_discontinuous_surface_needs_a_corner_transient(transient):
    group = {"wn=15": corner_run(0.002 if transient else 0.0,
                                 force_bump=8.0 if transient else 0.0)}
    claim = verdict(claims.claim_impedance_discontinuous, {"impedance_discontinuous_wn": group})
    assert reproduced(claim) is transient


@pytest.mark.parametrize("shift, same", [(0.1, True), (2.0, False)])
def test_u1_force_is_the_same_across_the_u2_gain_sets(shift, same):
    base = corner_run(0.003)
    other = corner_run(0.003)
    other.force[:, 0] += np.where(other.force[:, 0] > 0, shift, 0.0)
    claim = verdict(claims.claim_same_u1_force, {"admittance_discontinuous_u2": {
        "u2 as u1": base, "u2 softer": other}})
    assert reproduced(claim) is same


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
    assert reproduced(claim) is passed and "bounces" in claim.evidence


def test_bounce_counts_each_distinct_run_once_and_says_when_stiffness_never_bounces():
    same = bouncing(1.5)
    runs = {"impedance_bounce": {"M=1 wn=15": same}, "impedance_line_wn": {"wn=15": same},
            "line_all": {"impedance": same, "stiffness": run(contact_from(0.1, 13.5))}}
    claim = verdict(claims.claim_bounce, runs)
    assert claim.evidence.startswith("2 distinct runs")
    assert "impedance: 11 of 11 bounces" in claim.evidence
    assert "stiffness: no bounce" in claim.evidence


# -- 9 error mapping -------------------------------------------------------------------------

@pytest.mark.parametrize("jacobian_diverges, passed", [(True, True), (False, False)])
def test_error_mapping_needs_ik_to_recover_where_the_inverse_jacobian_does_not(
        jacobian_diverges, passed):
    ik = run(contact_from(0.1, 15.0), extra={"divergences": 0})
    jac = run(contact_from(5.0 if jacobian_diverges else 0.1, 15.0),
              extra={"divergences": 2 if jacobian_diverges else 0})
    claim = verdict(claims.claim_error_mapping,
                    {"error_mapping_large_error": {"ik": ik, "jacobian_inverse": jac}})
    assert reproduced(claim) is passed
    # the start next to the singularity is reported, not judged (the thesis names large errors)
    both = verdict(claims.claim_error_mapping,
                   {"error_mapping_large_error": {"ik": ik, "jacobian_inverse": jac},
                    "error_mapping_singular": {"ik": ik, "jacobian_inverse": ik}})
    assert reproduced(both) is passed and "elbow singularity" in both.evidence


# -- 10 start transient ----------------------------------------------------------------------

@pytest.mark.parametrize("sign, passed", [(+1.0, True), (-1.0, False)])
def test_start_transient_wants_the_tip_to_move_against_the_circle(sign, passed):
    reference = lambda t: np.column_stack([0.6 + 0 * t, -0.1 * t, 0 * t])
    tip = lambda t: np.column_stack([0.45 + 0 * t, sign * 0.2 * np.minimum(t, 0.05), 0 * t])
    group = {law: run(contact_from(0.1, 15.0), tip=tip, reference=reference)
             for law in ("stiffness", "impedance", "admittance")}
    assert reproduced(verdict(claims.claim_start_transient, {"circle_all": group})) is passed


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
    assert reproduced(verdict(claims.claim_hybrid_chattering,
                              {"hybrid_contact_loss": group})) is passed


# -- 12 environment stiffness ----------------------------------------------------------------

@pytest.mark.parametrize("soft_unstable, expected", [(True, claims.REPRODUCED),
                                                     (False, claims.CONTRADICTED)])
def test_environment_claim_is_contradicted_when_the_soft_wall_and_the_model_stay_stable(
        soft_unstable, expected):
    settle = contact_from(0.1, lambda t: 15.0 + 5.0 * np.exp(-10 * (t - 0.1)))
    group = {"k_E=1e+06": run(settle),
             "k_E=5000": run(chatter(0.1, 15.0) if soft_unstable else
                             contact_from(0.1, 15.0))}
    claim = verdict(claims.claim_admittance_environment, {"admittance_environment": group})
    assert claim.verdict == expected
    assert "spectral radius" in claim.evidence and "1 kg tool" in claim.evidence
    if expected == claims.CONTRADICTED:
        assert "never simulated" in claim.reason


# -- 13 two-sided ----------------------------------------------------------------------------

def impact(first_peak, out_factor):
    """A run bouncing at out_factor whose first contact peaks at ``first_peak`` N."""
    r = bouncing(out_factor)
    first = r.t < 0.05
    r.force[first, 0] = first_peak
    return r


@pytest.mark.parametrize("two_sided, passed", [
    (dict(first_peak=54.0, out_factor=0.2), True),     # slower out, the predicted excess force
    (dict(first_peak=15.5, out_factor=0.2), False),    # no excess force at the first contact
    (dict(first_peak=54.0, out_factor=1.5), False)])   # no smaller bounce
def test_two_sided_laws_leave_slower_and_press_harder_at_the_first_contact(two_sided, passed):
    group = {"impedance, one-sided": impact(15.5, 1.3), "impedance, two-sided": impact(**two_sided)}
    claim = verdict(claims.claim_two_sided, {"two_sided": group})
    assert reproduced(claim) is passed and "out/in" in claim.evidence


# -- 14 variable force -----------------------------------------------------------------------

@pytest.mark.parametrize("lag, passed", [(0.05, True), (0.8, False)])
def test_variable_force_is_tracked_within_a_fifth_of_its_variation(lag, passed):
    sine = lambda t: np.outer(15.0 + 5.0 * np.sin(np.pi * t), U1)
    tracked = contact_from(0.1, lambda t: 15.0 + 5.0 * np.sin(np.pi * (t - lag)))
    group = {"admittance, sine": run(tracked, desired=sine, path_end=6.0)}
    assert reproduced(verdict(claims.claim_variable_force, {"variable_force": group})) is passed


# -- 15 first-order impedance ----------------------------------------------------------------

@pytest.mark.parametrize("measured, expected", [(None, claims.CHECK),
                                                 (13.0, claims.NOT_REPRODUCED)])
def test_first_order_impedance_is_a_check_of_the_series_spring_prediction(measured, expected):
    # stiffness: 5 mm overrun, 13.5 N -> total compliance 3.7e-4; + 2 zeta K_F2 / wn = 1.6e-4
    predicted = 0.005 / (0.005 / 13.5 + 2.0 * 0.8 * 0.005 / 50.0)
    params = {"trajectory": {"surface_offset": 0.005}}
    group = {"stiffness": run(contact_from(0.3, 13.5), parameters=params),
             "first_order_impedance": run(contact_from(0.3, measured or predicted),
                                          parameters=params)}
    assert verdict(claims.claim_first_order_impedance, {"line_all": group}).verdict == expected


# -- 16 overrun ------------------------------------------------------------------------------

@pytest.mark.parametrize("limited", [True, False])
def test_the_overrun_is_limited_as_kf_rises_and_free_motion_is_alike(limited):
    overruns = {"k_f=0.0001": 0.004, "k_f=0.001": 0.002 if limited else 0.0038,
                "k_f=0.01": 0.001 if limited else 0.0036}
    group = {k: run(contact_from(0.1, 5.0), tip=lambda t, o=o: np.column_stack(
        [0.6 + o * (1 - np.exp(-20 * np.clip(t - 0.1, 0, None))), 0 * t, 0 * t]), label=k)
        for k, o in overruns.items()}
    claim = verdict(claims.claim_overrun, {"stiffness_line_kf": group})
    assert reproduced(claim) is limited and "True" in claim.evidence


# -- 19 the hybrid's switch ------------------------------------------------------------------

@pytest.mark.parametrize("after, steeper", [(0.3, True), (0.05, False)])
def test_the_hybrid_motion_gets_steeper_at_the_switch(after, steeper):
    t = np.arange(0.0, 2.0, DT)
    speed = np.select([t < 0.1, t < 0.2, t < 0.22], [0.5, 0.5 - 4.0 * (t - 0.1), after], 0.0)
    x = 0.45 + np.cumsum(speed) * DT
    tip = np.column_stack([x, 0 * t, 0 * t])
    group = {"hybrid": run(contact_from(0.2, 15.0), t_end=2.0, tip=tip, reference=tip)}
    claim = verdict(claims.claim_hybrid_switch_slope, {"line_all": group})
    assert reproduced(claim) is steeper


# -- 21 gains against the environment --------------------------------------------------------

@pytest.mark.parametrize("soft_force, changes", [(8.0, True), (13.8, False)])
def test_a_fixed_kf_gives_another_force_on_another_wall(soft_force, changes):
    runs = {"line_all": {"stiffness": run(contact_from(0.1, 14.0))},   # the setup's k_E = 1e6
            "stiffness_environment": {"k_E=5000": run(contact_from(0.1, soft_force))}}
    claim = verdict(claims.claim_gains_environment, runs)
    assert reproduced(claim) is changes and "k_E 5000" in claim.evidence


def test_a_verdict_is_a_word_and_the_summary_counts_each():
    with pytest.raises(TypeError):
        claims.Claim("0", "text", True, "evidence")
    with pytest.raises(ValueError):
        claims.Claim("0", "text", "PASS", "evidence")
    made = [claims.Claim(str(k), "t", v, "e") for k, v in enumerate(
        [claims.REPRODUCED, claims.REPRODUCED, claims.CHECK, claims.CONTRADICTED])]
    assert claims.summary(made) == ("4 claims: 2 REPRODUCED, 0 NOT REPRODUCED, 1 CONTRADICTED, "
                                    "1 CHECK")


def test_claims_without_their_groups_are_left_out():
    assert claims.evaluate_claims({}) == []
    # the K_F sweep serves the stiffness, drift, decoupling, bounce and overrun claims
    assert [c.number for c in claims.evaluate_claims(stiffness_runs())] == [
        "1", "1b", "2", "8", "16"]
    assert math.isnan(claims._first_contact(run(lambda t: 0.0 * t)))
