"""The thesis' findings (chapters 5 and 6), each checked against the runs of a reproduce campaign.

Every claim states what the thesis says (with where), tests that with a criterion fixed here
(effect sizes, not a bare ">" on numerical noise), and reports the numbers it used. A claim that
does not hold is a FAIL with the measured reason: a finding, not something to tune away. A claim
whose groups were not run is left out.

``evaluate_claims(runs)`` takes {group name: {run label: analysis.RunSeries}}; the group names and
run labels are those of config/experiments/reproduce.yaml.
"""
import math
from dataclasses import dataclass

import numpy as np

from puma_force_control.analysis import (
    CONTACT_EPS,
    bounces,
    contact_episodes,
    contact_mask,
    force_slope,
    instability,
    normal_force,
)

F_D = 15.0                  # N, the thesis' set-point (chapter 5)
SET_POINT_BAND = 0.05       # "follows the set-point": within 5 % of it
RESPECTABLE = 0.5           # "decreased by a respectable amount": to half or less
EFFECT = 0.2                # a difference that matters: 20 % (relative) ...
OVERSHOOT_EFFECT = 5.0      # ... or 5 percentage points of overshoot
DECOUPLING = 0.03           # "no effect" along u2/u3: within 3 % of the plotted travel
TRANSIENT = 1.2             # a transient: 20 % above the level before it
SETTLE = 0.3                # s after the first contact before a contact window starts
STEADY_TAIL = 0.5           # s at the run's end over which a steady value is averaged


@dataclass
class Claim:
    number: str
    text: str
    passed: bool
    evidence: str
    reason: str = ""        # why not, measured (a FAIL only)

    def __post_init__(self):
        self.passed = bool(self.passed)


def _f(x, digits=3):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}g}"


def _group(runs, name, *labels):
    """The group's {label: series} if every label is there (and the group at all), else None."""
    group = runs.get(name)
    if not group or any(label not in group or group[label] is None for label in labels):
        return None
    return group


def _first_contact(series) -> float:
    contact = contact_mask(np.linalg.norm(series.force, axis=1))
    return float(series.t[int(np.argmax(contact))]) if contact.any() else float("nan")


def _mean_normal_force(series, t_from, t_to=math.inf) -> float:
    f_n, _ = normal_force(series)
    sel = (series.t >= t_from) & (series.t <= t_to)
    return float(np.mean(f_n[sel])) if sel.any() else float("nan")


def _steady(series) -> float:
    return _mean_normal_force(series, series.t[-1] - STEADY_TAIL)


def _contact_window_force(series) -> float:
    """Mean force along the normal from SETTLE s after the first contact to the path's end."""
    t0 = _first_contact(series)
    return _mean_normal_force(series, t0 + SETTLE, series.path_end) if not math.isnan(t0) else 0.0


def _value(label):
    """The number after '=' in a run label such as 'k_f=0.01'."""
    return float(label.split("=", 1)[1])


# -- chapter 5 -------------------------------------------------------------------------------

def claim_stiffness(runs):
    line = _group(runs, "stiffness_line_kf")
    if not line:
        return None
    circle = _group(runs, "stiffness_circle_kf") or {}
    labels = sorted(line, key=_value)
    verdicts = {k: instability(line[k]) for k in labels}
    stable = [k for k in labels if not verdicts[k]]
    forces = {k: _contact_window_force(line[k]) for k in stable}
    values = [forces[k] for k in stable]
    decreasing = len(values) >= 2 and all(a > b for a, b in zip(values, values[1:]))
    respectable = len(values) >= 2 and values[-1] <= RESPECTABLE * values[0]
    above = [k for k in labels if _value(k) > 0.01]
    limit_ok = bool(above) and all(verdicts[k] for k in above) and all(
        not verdicts[k] for k in labels if _value(k) <= 0.01)
    # fig. 5.7 (the line): "seems to reach steady state at a positive value ... has a trend to
    # converge to zero force in time": a negative slope of the force in contact, along the path
    slopes = {k: _drift(line[k]) for k in stable}
    drifting = bool(slopes) and all(slope < 0.0 for slope, _ in slopes.values())
    circle_slopes = {k: _drift(s) for k, s in circle.items() if not instability(s)}
    passed = decreasing and respectable and limit_ok and drifting
    evidence = ("mean contact force by K_F (stable runs): " + ", ".join(
        f"{k}: {_f(forces[k])} N" for k in stable) + "; stability: " + ", ".join(
        f"{k}: {verdicts[k] or 'stable'}" for k in labels) + "; force change in contact along "
        "the line: " + ", ".join(f"{k}: {_f(100 * rel)} %" for k, (_, rel) in slopes.items())
        + ("; on the circle (the force follows the pose): " + ", ".join(
            f"{k}: {_f(100 * rel)} %" for k, (_, rel) in circle_slopes.items())
           if circle_slopes else ""))
    reason = "; ".join(r for r, bad in (
        ("the force does not fall with every K_F step", not decreasing),
        ("the largest stable K_F keeps more than half the force", not respectable),
        ("the stability boundary is not at 0.01 m/N in this setup", not limit_ok),
        ("the force in contact does not fall along the path", not drifting)) if bad)
    return Claim("1", "Stiffness control (section 5.1, figs. 5.4-5.11): increasing K_F decreases the "
                      "applied force 'by a respectable amount'; 'as K_F increased over 0.01 ... "
                      "the system becomes unstable'; the force 'has a trend to converge to zero "
                      "force in time'", passed, evidence, reason)


def _drift(series):
    """(slope N/s, relative change over the path) of the force in contact, from 2 SETTLE s
    after the first contact to the path's end."""
    t0 = _first_contact(series) + 2 * SETTLE
    slope = force_slope(series, t0, series.path_end)
    change = slope * (series.path_end - t0) / max(_contact_window_force(series), CONTACT_EPS)
    return slope, change


def _predicted_coupling(series, d_force):
    """|C_tn| dF: the tangential shift a normal force change causes through the servo's
    compliance C = J K_p^-1 J' (m), at the mid-path pose of the run's robot and task."""
    from puma_force_control.tools import inprocess
    params = (series.labels or {}).get("parameters") or inprocess.load_params("scenarios/line.yaml")
    model, _, task = inprocess.task_of(params, _model(inprocess.robot_of(params)))
    point = task.sample(float(series.t[len(series.t) // 2]))
    q = model.ik(point.position, point.rotation, model.initial_joint_positions)
    Jv = model.jacobian(q)[:3]
    wn = float(params.get("force_controller", {}).get("inner_loop.wn", 50.0))
    compliance = (Jv / (wn ** 2 * model.mass_matrix_diagonal(q))) @ Jv.T
    return float(np.linalg.norm(compliance[1:, 0])) * abs(d_force)


_MODELS = {}


def _model(robot):
    """The robot model of a run (built once per robot)."""
    if robot not in _MODELS:
        from puma_force_control.robots import load_robot
        _MODELS[robot] = load_robot(robot)
    return _MODELS[robot]


DECOUPLING_GROUPS = ("stiffness_line_kf", "stiffness_circle_kf", "impedance_line_wn",
                     "impedance_circle_wn", "admittance_line_pid", "admittance_circle_pid",
                     "hybrid_line_gains", "hybrid_circle_gains")


def claim_decoupling(runs):
    rows, worst = [], 0.0
    for name in DECOUPLING_GROUPS:
        group = _group(runs, name)
        if not group:
            continue
        stable = [s for s in group.values() if not instability(s)]
        if len(stable) < 2:
            continue
        base = stable[0]
        t0 = _first_contact(base) + SETTLE
        sel = (base.t >= t0) & (base.t <= base.path_end)
        if not sel.any():
            continue
        travel = np.ptp(base.reference[:, 1:], axis=0)
        for other in stable[1:]:
            diff = np.array([np.max(np.abs(base.tip[sel, a] - np.interp(base.t[sel], other.t,
                                                                       other.tip[:, a])))
                             for a in (1, 2)])
            share = float(np.max(diff / np.maximum(travel, 1e-9)))
            d_force = _contact_window_force(base) - _contact_window_force(other)
            predicted = _predicted_coupling(base, d_force)
            worst = max(worst, share)
            rows.append(f"{name}/{other.labels.get('run', '?')}: {_f(1000 * diff.max())} mm "
                        f"({_f(100 * share)} % of the travel; servo coupling |C_tn| dF "
                        f"predicts {_f(1000 * predicted)} mm for dF = {_f(d_force)} N)")
    if not rows:
        return None
    passed = worst <= DECOUPLING
    return Claim("2", "The force gains do not affect the motion along u2 and u3 (figs. 5.5-5.6, "
                      "5.20-5.21, 5.35-5.36, 5.51-5.52: 'the change in K_F does not have an effect "
                      "on the motion along u2')", passed,
                 f"largest u2/u3 difference to the sweep's first run after the first contact: "
                 f"{_f(100 * worst)} % of the travel (tolerance {100 * DECOUPLING:g} %); "
                 + "; ".join(rows),
                 "" if passed else "the joint-space servo couples the axes: a different normal "
                 "force moves the tangential path through C_tn (predicted beside each run)")


def _excursion(series) -> float:
    """How far the tip retreats from where it first touched, along the normal, afterwards (m)."""
    t0 = _first_contact(series)
    if math.isnan(t0):
        return float("nan")
    i = int(np.searchsorted(series.t, t0))
    n = series.desired_force[i] / max(np.linalg.norm(series.desired_force[i]), 1e-9)
    return float(np.max((series.tip[i] - series.tip[i:]) @ n))


def claim_impedance(runs):
    group = _group(runs, "impedance_line_wn", "wn=15", "wn=6")
    if not group:
        return None
    high, low = group["wn=15"], group["wn=6"]
    ex_h, ex_l = _excursion(high), _excursion(low)
    f_h = _mean_normal_force(high, _first_contact(high))
    f_l = _mean_normal_force(low, _first_contact(low))
    more_excursion = ex_l >= (1.0 + EFFECT) * ex_h
    less_force = f_l <= (1.0 - EFFECT) * f_h
    passed = more_excursion and less_force
    reason = "; ".join(r for r, bad in (
        ("lower wn does not move the tip further off the wall after the first contact",
         not more_excursion),
        ("lower wn does not lower the contact force by 20 %", not less_force)) if bad)
    return Claim("3", "Impedance control (section 5.2, figs. 5.19-5.22): 'decreasing the wn ... "
                      "increases the overshoot in the only unconstrained motion but decreases the "
                      "magnitude of interaction forces'", passed,
                 f"excursion off the wall after the first contact: wn=15 {_f(1000 * ex_h)} mm, "
                 f"wn=6 {_f(1000 * ex_l)} mm; mean force from the first contact on: wn=15 "
                 f"{_f(f_h)} N, wn=6 {_f(f_l)} N", reason)


def _step_time(series):
    magnitude = np.linalg.norm(series.desired_force, axis=1)
    change = np.flatnonzero(np.abs(np.diff(magnitude)) > 1e-9)
    if not len(change):
        return float("nan"), magnitude[0], magnitude[-1]
    return float(series.t[change[0] + 1]), float(magnitude[change[0]]), float(magnitude[-1])


def claim_set_point(runs):
    group = _group(runs, "set_point_step", "admittance", "hybrid", "stiffness", "impedance")
    if not group:
        return None
    parts, follows, still = [], {}, {}
    for label in ("admittance", "hybrid"):
        s = group[label]
        t_s, before, after = _step_time(s)
        end = _steady(s)
        follows[label] = abs(end - after) <= SET_POINT_BAND * after
        parts.append(f"{label}: F_D {_f(before)} -> {_f(after)} N at {_f(t_s)} s, force at the "
                     f"end {_f(end)} N")
    for label in ("stiffness", "impedance"):
        s = group[label]
        t_s, before, after = _step_time(s)
        f_before = _mean_normal_force(s, t_s - 1.0, t_s)
        f_after = _mean_normal_force(s, t_s + 1.0, t_s + 2.0)
        still[label] = abs(f_after - f_before) < 0.1 * abs(after - before)
        parts.append(f"{label}: force {_f(f_before)} N before, {_f(f_after)} N after")
    passed = all(follows.values()) and all(still.values())
    reason = "; ".join([f"{k} does not reach the new set-point" for k, ok in follows.items()
                        if not ok] + [f"{k}'s force moves with F_D" for k, ok in still.items()
                                      if not ok])
    return Claim("4", "Position/force controllers (admittance, hybrid) follow a desired force; "
                      "stiffness and impedance have none and do not move with it (chapter 6)",
                 passed, "; ".join(parts), reason)


def _time_to_band(series, band):
    """Time from the first contact until F stays within +-band of F_D to the end (s)."""
    f_n, f_d = normal_force(series)
    t0 = _first_contact(series)
    outside = np.flatnonzero((series.t >= t0) & (np.abs(f_n - f_d) > band * f_d))
    if not len(outside):
        return 0.0
    if outside[-1] == len(series.t) - 1:
        return float("nan")
    return float(series.t[outside[-1] + 1] - t0)


def _overshoot(series) -> float:
    f_n, f_d = normal_force(series)
    t0 = _first_contact(series)
    sel = series.t >= t0
    return max(0.0, float(np.max(f_n[sel] - f_d[sel]) / np.median(f_d[sel]) * 100.0))


def claim_hybrid_gains(runs):
    names = ("kp=10 ki=7", "kp=10 ki=2", "kp=10 ki=15", "kp=20 ki=7")
    group = _group(runs, "hybrid_line_gains", *names)
    if not group:
        return None
    base, low, high, stiff = (group[k] for k in names)
    o = {k: _overshoot(group[k]) for k in names}
    err = {k: abs(_steady(group[k]) - F_D) for k in names}
    t5 = {k: _time_to_band(group[k], SET_POINT_BAND) for k in names}
    more_overshoot = o["kp=10 ki=15"] >= o["kp=10 ki=2"] + OVERSHOOT_EFFECT and \
        o["kp=10 ki=15"] > o["kp=10 ki=7"]
    steady_error = err["kp=10 ki=2"] >= 0.02 * F_D and err["kp=10 ki=2"] >= 2 * err["kp=10 ki=7"]
    a, b = t5["kp=10 ki=7"], t5["kp=20 ki=7"]
    kp_time = (math.isnan(a) != math.isnan(b)) or (
        not math.isnan(a) and abs(b - a) >= EFFECT * max(a, 1e-3))
    passed = more_overshoot and steady_error and kp_time
    circle = _group(runs, "hybrid_circle_gains", *names)
    circle_note = ("; on the circle: overshoot " + ", ".join(
        f"{k}: {_f(_overshoot(circle[k]))} %" for k in names)) if circle else ""
    reason = "; ".join(r for r, bad in (
        (f"ki changes the overshoot by less than {OVERSHOOT_EFFECT:g} points: the PI on the "
         "contact, damped by the servo's K_v, approaches F_D from below, its integral "
         "(time constant (1 + k_p) / k_i, over a second) far slower than the contact mode",
         not more_overshoot),
        ("the small ki leaves no steady error of 2 %", not steady_error),
        ("kp changes the time to the 5 % band by less than 20 %", not kp_time)) if bad)
    return Claim("5", "Hybrid control (section 5.4, figs. 5.50-5.57): 'when the integral gain "
                      "rises the overshoot becomes bigger ... small values ... a steady state "
                      "error arises'; 'change in the proportional gain changes the time to reach "
                      "the steady state'", passed,
                 "overshoot: " + ", ".join(f"{k}: {_f(o[k])} %" for k in names)
                 + "; error at the end: " + ", ".join(f"{k}: {_f(err[k])} N" for k in names)
                 + "; time to the 5 % band: " + ", ".join(f"{k}: {_f(t5[k])} s" for k in names)
                 + circle_note, reason)


def claim_hybrid_later(runs):
    parts, passed, found = [], True, False
    for name in ("line_all", "circle_all"):
        group = _group(runs, name, "hybrid", "admittance")
        if not group:
            continue
        found = True
        t_h, t_a = _first_contact(group["hybrid"]), _first_contact(group["admittance"])
        passed = passed and t_h > t_a
        parts.append(f"{name}: hybrid {_f(t_h)} s, admittance {_f(t_a)} s")
    if not found:
        return None
    return Claim("6", "Hybrid control reaches the surface later than admittance with the same "
                      "position gains (fig. 5.59: 'in the admittance control, force control is "
                      "always active')", passed, "first contact: " + "; ".join(parts),
                 "" if passed else "hybrid touches first")


def _corner_penetration(series, t_from, t_to, axis=1):
    """Deepest tip position past its reference along ``axis`` in [t_from, t_to] (m)."""
    sel = (series.t >= t_from) & (series.t <= t_to)
    return float(np.max(series.tip[sel, axis] - series.reference[sel, axis])) if sel.any() \
        else float("nan")


def claim_discontinuous(runs):
    group = _group(runs, "discontinuous_all", "stiffness", "admittance")
    if not group:
        return None
    parts, transients, positions = [], {}, {}
    for label in ("stiffness", "admittance"):
        s = group[label]
        t_sw = s.switch_time
        f = np.linalg.norm(s.force, axis=1)
        before = float(np.mean(f[(s.t >= t_sw - 1.0) & (s.t <= t_sw - 0.1)]))
        peak = float(np.max(f[(s.t >= t_sw) & (s.t <= t_sw + 0.3)]))
        transients[label] = peak >= TRANSIENT * before
        error = np.linalg.norm((s.tip - s.reference)[:, 1:], axis=1)
        e_before = float(np.max(error[(s.t >= t_sw - 1.0) & (s.t <= t_sw - 0.1)]))
        e_after = float(np.max(error[(s.t >= t_sw) & (s.t <= t_sw + 0.5)]))
        positions[label] = e_after >= 1.5 * e_before
        parts.append(f"{label}: |F| {_f(before)} N before the switch, peak {_f(peak)} N after; "
                     f"u2/u3 error {_f(1000 * e_before)} mm before, {_f(1000 * e_after)} mm after")
    gains = _group(runs, "admittance_discontinuous_u2", "u2 as u1", "u2 softer")
    softer_ok = None
    if gains:
        same, soft = gains["u2 as u1"], gains["u2 softer"]
        p_same = _corner_penetration(same, same.switch_time, same.switch_time + 1.0)
        p_soft = _corner_penetration(soft, soft.switch_time, soft.switch_time + 1.0)
        # an overshoot is a tip past its reference; short of it (< 0) is none, however far short
        softer_ok = p_same > 0.0 and p_same >= (1.0 + 0.1) * max(p_soft, 0.0)
        parts.append(f"u2 position past the corner reference after the switch (< 0: short of "
                     f"it): u1 gains on u2 {_f(1000 * p_same)} mm, softer u2 gains "
                     f"{_f(1000 * p_soft)} mm")
    passed = all(transients.values()) and all(positions.values()) and softer_ok is not False
    reason = "; ".join([f"no force transient at the switch for {k}" for k, ok in
                        transients.items() if not ok]
                       + [f"no u2/u3 position transient for {k}" for k, ok in positions.items()
                          if not ok]
                       + (["the u1 gains on u2 do not overshoot the corner's reference (or not "
                           "10 % more than the softer ones)"] if softer_ok is False else []))
    return Claim("7", "Discontinuous surface (figs. 5.14-5.18, 5.44-5.48): 'as the surface "
                      "changes after 3 seconds, transient state is seen like the transient state "
                      "at the start', in the force and in u2/u3; with the u1 PID gains on u2 "
                      "'great overshoots in position' (why the thesis softened u2)", passed,
                 "; ".join(parts), reason)


BOUNCE_GROUPS = ("impedance_bounce", "impedance_line_wn", "stiffness_line_kf", "line_all",
                 "circle_all")


def claim_bounce(runs):
    ratios, parts, found = [], [], False
    for name in BOUNCE_GROUPS:
        group = _group(runs, name)
        if not group:
            continue
        found = True
        for label, s in group.items():
            if name in ("line_all", "circle_all") and label not in ("stiffness", "impedance"):
                continue
            episodes = [(v_in, v_out) for _, v_in, _, v_out in bounces(s)
                        if v_in > 0.0 and not math.isnan(v_in)]
            if not episodes:
                continue
            r = [v_out / v_in for v_in, v_out in episodes]
            ratios += r
            parts.append(f"{name}/{label}: {len(r)} bounces, out/in {_f(float(np.median(r)))} "
                         f"(first: in {_f(1000 * episodes[0][0])} mm/s, out "
                         f"{_f(1000 * episodes[0][1])} mm/s)")
    if not found:
        return None
    faster = sum(r > 1.0 for r in ratios)
    passed = bool(ratios) and faster >= 0.75 * len(ratios)
    reason = ("no stiffness or impedance run lost contact" if not ratios else
              f"only {faster} of {len(ratios)} bounces leave faster than they came")
    return Claim("8", "Stiffness and impedance control: 'when the contact is lost ... the "
                      "end-effector bounces off the contact surfaces with a higher speed than it "
                      "goes into the surface' (chapter 6); in = free-flight approach speed before "
                      "the contact, out = leaving speed after it", passed,
                 f"{faster} of {len(ratios)} bounces leave faster; " + "; ".join(parts),
                 "" if passed else reason)


def _time_to_hold(series, band=0.1) -> float:
    """From t = 0, when F enters the +-band of F_D for good (nan: never)."""
    f_n, f_d = normal_force(series)
    outside = np.flatnonzero(np.abs(f_n - f_d) > band * f_d)
    if not len(outside):
        return 0.0
    return float("nan") if outside[-1] == len(series.t) - 1 else float(series.t[outside[-1] + 1])


def _mapping_case(group):
    """(IK recovers, the inverse Jacobian fails, evidence) of one start: IK holds the set-point
    band with no divergence; the inverse Jacobian diverged (the simulator reset the arm) or
    takes more than a second longer to hold the band."""
    ik, jac = group["ik"], group["jacobian_inverse"]
    t_ik, t_jac = _time_to_hold(ik), _time_to_hold(jac)
    ik_ok = not math.isnan(t_ik) and not ik.extra.get("divergences")
    jac_fails = bool(jac.extra.get("divergences")) or math.isnan(t_jac) or t_jac > t_ik + 1.0
    evidence = "; ".join(
        f"{name}: holds 15 N +-10 % from {_f(t)} s, {s.extra.get('divergences', 0)} divergences, "
        f"peak joint speed {_f(s.extra.get('max_joint_speed', float('nan')))} rad/s"
        for name, s, t in (("IK", ik, t_ik), ("inverse Jacobian", jac, t_jac)))
    return ik_ok, jac_fails, evidence


def claim_error_mapping(runs):
    """Judged where the thesis says, a large Cartesian error (the start 0.43 m and 110 deg off the
    path); the start next to the elbow singularity (added here) is reported beside it."""
    far = _group(runs, "error_mapping_large_error", "ik", "jacobian_inverse")
    if not far:
        return None
    ik_ok, jac_fails, evidence = _mapping_case(far)
    parts = [f"start 0.43 m and 110 deg off the path (the thesis' large Cartesian error): "
             f"{evidence}"]
    singular = _group(runs, "error_mapping_singular", "ik", "jacobian_inverse")
    if singular:
        near_ik, near_jac, near_evidence = _mapping_case(singular)
        parts.append(f"start 3 deg short of the elbow singularity (det J ~ 0, added here): "
                     f"{near_evidence} (the inverse Jacobian "
                     f"{'fails here too' if near_jac else 'holds here after its transient'})")
    passed = ik_ok and jac_fails
    reason = "; ".join(r for r, bad in (("IK does not recover", not ik_ok),
                                        ("the inverse Jacobian recovers as fast", not jac_fails))
                       if bad)
    return Claim("9", "Comparing in joint space through the IK 'prevented the possible "
                      "instability that may arise using the Jacobian's inverse ... when the error "
                      "in the Cartesian space is large' (chapter 6)", passed, "; ".join(parts),
                 reason)


# -- further claims (chapter 5 details, chapter 6) -------------------------------------------

def claim_start_transient(runs):
    group = _group(runs, "circle_all", "stiffness", "impedance", "admittance")
    if not group:
        return None
    parts, ok = [], True
    for label in ("stiffness", "impedance", "admittance"):
        s = group[label]
        sel = s.t <= 0.03
        tip = s.tip[sel, 1][-1] - s.tip[0, 1]
        ref = s.reference[sel, 1][-1] - s.reference[0, 1]
        against = tip * ref < 0.0 and abs(tip) > 1e-4
        ok = ok and against
        parts.append(f"{label}: tip {_f(1000 * tip)} mm, reference {_f(1000 * ref)} mm along u2 "
                     "in the first 30 ms")
    return Claim("10", "At the start the tool, misoriented, first moves against the circle: 'the "
                       "motion to correct the orientation dominates' (fig. 5.12, also impedance "
                       "and admittance)", ok, "; ".join(parts),
                 "" if ok else "the tip moves along the circle from the start")


def claim_hybrid_chattering(runs):
    group = _group(runs, "hybrid_contact_loss", "hybrid, switch at contact",
                   "hybrid, hysteresis and dwell", "admittance")
    if not group:
        return None
    parts, switches = [], {}
    for label in ("hybrid, switch at contact", "hybrid, hysteresis and dwell"):
        s = group[label]
        error = s.extra.get("force_error")
        mode = np.linalg.norm(error, axis=1) > 0.0 if error is not None else None
        n = int(np.count_nonzero(np.diff(mode.astype(int)))) if mode is not None else -1
        losses = len(contact_episodes(s)) - 1
        switches[label] = (n, losses)
        parts.append(f"{label}: {n} mode switches for {losses} contact loss(es), peak "
                     f"{_f(float(np.max(np.linalg.norm(s.force, axis=1))))} N")
    a = group["admittance"]
    parts.append(f"admittance (no switching): peak {_f(float(np.max(np.linalg.norm(a.force, axis=1))))} "
                 f"N, {len(contact_episodes(a)) - 1} contact loss(es)")
    n, losses = switches["hybrid, switch at contact"]
    chatters = n > 2 * (losses + 1)
    return Claim("11", "Hybrid control must switch to position control when contact is lost, "
                       "'this can cause chattering and instability' (chapter 6); a task that "
                       "crosses a slot in the wall", chatters, "; ".join(parts),
                 "" if chatters else "the plain switch leaves and re-enters force control once "
                 "per contact loss")


def claim_admittance_environment(runs):
    group = _group(runs, "admittance_environment")
    if not group or len(group) < 2:
        return None
    labels = sorted(group, key=lambda k: -_value(k))
    rows = []
    for k in labels:
        s = group[k]
        rows.append((k, instability(s), _overshoot(s), _time_to_band(s, SET_POINT_BAND)))
    stiff, soft = rows[0], rows[-1]
    worse = bool(soft[1]) or (not stiff[1] and soft[2] >= stiff[2] + OVERSHOOT_EFFECT)
    return Claim("12", "Admittance control: 'when the stiffness of the environment is close to "
                       "the stiffness of the force sensor ... preset PID parameters ... could "
                       "fail and may cause destabilization of the contact force' (chapter 6)",
                 worse, "; ".join(f"k_E {k.split('=', 1)[1]} N/m: {v or 'stable'}, overshoot "
                                  f"{_f(o)} %, time to the 5 % band {_f(t)} s"
                                  for k, v, o, t in rows),
                 "" if worse else "the softer the environment, the calmer the loop: k_SE = "
                 "1/(1/k_E + 1/k_S) falls with k_E, and with it the loop gains k_p k_SE and "
                 "k_i k_SE; destabilising needs dynamics between sensor and environment (a mass "
                 "between the springs), which the thesis' contact model (eq. 4.16) does not have")


def claim_two_sided(runs):
    group = _group(runs, "two_sided")
    if not group:
        return None
    parts, better = [], []
    for law in ("stiffness", "impedance"):
        one, two = group.get(f"{law}, one-sided"), group.get(f"{law}, two-sided")
        if one is None or two is None:
            continue
        stats = []
        for s in (one, two):
            b = [v_out / v_in for _, v_in, _, v_out in bounces(s) if v_in > 0.0]
            stats.append((len(contact_episodes(s)) - 1, float(np.median(b)) if b else 0.0,
                          float(np.max(np.linalg.norm(s.force[s.t <= _first_contact(s) + 0.2],
                                                      axis=1)))))
        (l1, r1, p1), (l2, r2, p2) = stats
        better.append(l2 < l1 or (l1 == l2 == 0))
        parts.append(f"{law}: one-sided {l1} contact losses (out/in {_f(r1)}), first impact "
                     f"{_f(p1)} N; two-sided {l2} losses (out/in {_f(r2)}), first impact "
                     f"{_f(p2)} N")
    if not parts:
        return None
    passed = all(better)
    return Claim("13", "'To make this bouncing off smaller, stiffness and impedance controls can "
                       "be made to work for both sides' (chapter 6, proposed): the two-sided laws "
                       "lose contact less", passed, "; ".join(parts),
                 "" if passed else "the spring extended beyond the surface pulls the filter back "
                 "as hard as the contact pushed it: with the thesis' unit M the loop rings through "
                 "the surface instead of settling on it")


def claim_variable_force(runs):
    group = _group(runs, "variable_force")
    if not group:
        return None
    parts, ok = [], True
    for label, s in sorted(group.items()):
        f_n, f_d = normal_force(s)
        t0 = _first_contact(s) + 1.0
        sel = (s.t >= t0) & (s.t <= s.path_end)
        rms = float(np.sqrt(np.mean((f_n[sel] - f_d[sel]) ** 2))) if sel.any() else float("nan")
        span = float(np.ptp(np.linalg.norm(s.desired_force, axis=1)))
        amplitude = span / 2.0 if "sine" in label else span
        good = rms <= 0.2 * amplitude
        ok = ok and good
        parts.append(f"{label}: RMS error {_f(rms)} N for an F_D variation of {_f(amplitude)} N")
    return Claim("14", "'Admittance and hybrid controls can be used for applications where a "
                       "steady or varying force is required' (chapter 6): both track a ramp and a "
                       "sine of F_D (RMS error within 20 % of the variation)", ok, "; ".join(parts),
                 "" if ok else "a law lags the varying set-point by more than 20 %")


def _parameter(series, node, name, default):
    """A run's parameter (labels["parameters"]: {node: {name: value}}), else ``default``."""
    return ((series.labels.get("parameters") or {}).get(node) or {}).get(name, default)


def _gain(series, law, key):
    """A run's controller gain: its parameters or the law's default."""
    from puma_force_control.control import ALGORITHMS
    return float(_parameter(series, "force_controller", f"{law}.{key}",
                            ALGORITHMS[law].GAINS[key].default))


def claim_first_order_impedance(runs):
    group = _group(runs, "line_all", "stiffness", "first_order_impedance")
    if not group:
        return None
    stiff, first = group["stiffness"], group["first_order_impedance"]
    t0 = min(_first_contact(stiff), _first_contact(first))
    free = stiff.t < t0
    other = np.column_stack([np.interp(stiff.t[free], first.t, first.tip[:, a]) for a in range(3)])
    # the measured F is not exactly 0 in free motion (the F/T compensation's residual)
    same_free = bool(free.any()) and np.allclose(stiff.tip[free], other, atol=1e-4)
    f_s, f_1 = _steady(stiff), _steady(first)
    # springs in series: the overrun of the reference over the force gives the stiffness law's
    # total compliance; the velocity term adds 2 zeta K_F2 / wn to it (first_order_impedance.py)
    overrun = float(_parameter(stiff, "trajectory", "surface_offset", 0.0))
    compliance = overrun / f_s - _gain(stiff, "stiffness", "k_f") + _gain(
        first, "first_order_impedance", "k_f1")
    k_f2 = _gain(first, "first_order_impedance", "k_f2")
    predicted = overrun / (compliance + 2.0 * 0.8 * k_f2 / 50.0)
    close = abs(f_1 - predicted) <= 0.1 * predicted
    passed = same_free and close and f_1 < f_s
    return Claim("15", "First-order impedance control (section 3.2, fig. 3.2, eq. 3.5): the "
                       "velocity modification K_F2 F acts only in contact, 'modifying the damping "
                       "constant of the manipulator when it is in contact'", passed,
                 f"free motion as stiffness control's (to 0.1 mm): {same_free}; steady force: "
                 f"stiffness {_f(f_s)} N, first-order impedance {_f(f_1)} N (series springs "
                 f"with 2 zeta K_F2 / wn predict {_f(predicted)} N)",
                 "" if passed else "the steady force does not follow the series-spring "
                 "prediction within 10 %")


CLAIMS = (claim_stiffness, claim_decoupling, claim_impedance, claim_set_point,
          claim_hybrid_gains, claim_hybrid_later, claim_discontinuous, claim_bounce,
          claim_error_mapping, claim_start_transient, claim_hybrid_chattering,
          claim_admittance_environment, claim_two_sided, claim_variable_force,
          claim_first_order_impedance)


def evaluate_claims(runs: dict) -> list:
    """The claims whose groups are in ``runs`` ({group: {label: RunSeries}})."""
    return [c for c in (check(runs) for check in CLAIMS) if c is not None]
