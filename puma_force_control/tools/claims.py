"""The thesis' findings (chapters 3, 5 and 6), each checked against the runs of a reproduce campaign.

Every claim states what the thesis says (with where, quoted), tests that with a criterion fixed
here (effect sizes, not a bare ">" on numerical noise), and reports the numbers it used. Its
verdict is one word (VERDICTS):

* REPRODUCED: our runs show what the thesis says, by the criterion;
* NOT REPRODUCED: they do not, with the measured reason (a finding, not something to tune away);
* CONTRADICTED: the thesis' statement is wrong under its own model, with the evidence;
* CHECK: holds by construction, or tests our code against its own formula: not a reproduction.

A run in which the controller's max_contact_force back-off fired (analysis.backoffs) is not the
law's own response: every claim it feeds names it (``Claim.backoffs``). A claim whose groups were
not run is left out.

``evaluate_claims(runs)`` takes {group name: {run label: analysis.RunSeries}}; the group names and
run labels are those of config/experiments/reproduce.yaml.
"""
import math
from dataclasses import dataclass, field

import numpy as np

from puma_force_control.analysis import (
    BOUNCE_FLIGHT,
    CONTACT_EPS,
    backoffs,
    bounces,
    contact_episodes,
    contact_mask,
    force_slope,
    instability,
    normal_force,
    normal_speed,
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
SAME = 0.02                 # "came out to be the same": within 2 % of the force

REPRODUCED, NOT_REPRODUCED, CONTRADICTED, CHECK = (
    "REPRODUCED", "NOT REPRODUCED", "CONTRADICTED", "CHECK")
VERDICTS = (REPRODUCED, NOT_REPRODUCED, CONTRADICTED, CHECK)


@dataclass
class Claim:
    number: str
    text: str
    verdict: str
    evidence: str
    reason: str = ""        # why not (NOT REPRODUCED, CONTRADICTED), or what a CHECK checks
    backoffs: list = field(default_factory=list)   # "group/run: N" where the back-off fired

    def __post_init__(self):
        if isinstance(self.verdict, (bool, np.bool_)):
            raise TypeError("a claim's verdict is one of VERDICTS, not a bool")
        if self.verdict not in VERDICTS:
            raise ValueError(f"verdict {self.verdict!r}: one of {', '.join(VERDICTS)}")

    @property
    def holds(self) -> bool:
        """REPRODUCED or CHECK."""
        return self.verdict in (REPRODUCED, CHECK)


def _reproduced(ok) -> str:
    return REPRODUCED if ok else NOT_REPRODUCED


def _f(x, digits=3):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}g}"


_READ = []   # (group, labels) a claim read: evaluate_claims flags the back-offs among them


def _group(runs, name, *labels):
    """The group's {label: series} if every label is there (and the group at all), else None.
    Records the runs read (``labels``, or all the group's) for the claim's back-off flags."""
    group = runs.get(name)
    if not group or any(label not in group or group[label] is None for label in labels):
        return None
    _READ.append((name, labels or tuple(group)))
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
    ok = decreasing and respectable and limit_ok
    evidence = ("mean contact force by K_F (stable runs): " + ", ".join(
        f"{k}: {_f(forces[k])} N" for k in stable) + "; stability: " + ", ".join(
        f"{k}: {verdicts[k] or 'stable'}" for k in labels))
    reason = "; ".join(r for r, bad in (
        ("the force does not fall with every K_F step", not decreasing),
        ("the largest stable K_F keeps more than half the force", not respectable),
        ("the stability boundary is not at 0.01 m/N in this setup", not limit_ok)) if bad)
    return Claim("1", "Stiffness control (section 5.1, fig. 5.7): 'Applied force is decreased by a "
                      "respectable amount by increasing the K_F parameter. As the K_F parameter "
                      "increased over 0.01 for this simulation system becomes unstable' (to half "
                      "the force or less; stable up to 0.01, unstable above)", _reproduced(ok),
                 evidence, reason)


def claim_stiffness_drift(runs):
    """The drift 'to zero force in time', with an effect size: the force in contact falls by at
    least EFFECT (20 %) of its mean along the path, on the line and 'clearly' on the circle."""
    line = _group(runs, "stiffness_line_kf")
    circle = _group(runs, "stiffness_circle_kf")
    if not line and not circle:
        return None
    parts, ok, reasons = [], True, []
    for name, group in (("line", line), ("circle", circle)):
        if not group:
            continue
        stable = {k: s for k, s in sorted(group.items(), key=lambda kv: _value(kv[0]))
                  if not instability(s)}
        drifts = {k: _drift(s) for k, s in stable.items()}
        falls = bool(drifts) and all(rel <= -EFFECT for _, rel in drifts.values())
        ok = ok and falls
        parts.append(f"{name}: " + ", ".join(
            f"{k}: {_f(slope)} N/s, {_f(100 * rel)} % of the contact force over the path"
            for k, (slope, rel) in drifts.items()))
        if not falls:
            rising = [k for k, (_, rel) in drifts.items() if rel > 0.0]
            reasons.append(f"on the {name} the force does not fall by {100 * EFFECT:g} % along "
                           "the path" + (f" (it rises for {', '.join(rising)}: on the circle the "
                                         "contact force follows the arm's pose, its servo "
                                         "compliance changing along the path)" if rising else ""))
    return Claim("1b", "Stiffness control (section 5.1, fig. 5.7): 'Although the applied force "
                       "seems to reach steady state at a positive value ... it has a trend to "
                       "converge to zero force in time. This can be seen clearly in the circle "
                       "trajectory following case' (the force in contact falls by "
                       f"{100 * EFFECT:g} % of its mean or more along the path)", _reproduced(ok),
                 "; ".join(parts), "; ".join(reasons))


def _depth(series) -> np.ndarray:
    """The tip's position along the surface normal, into the surface (m)."""
    from puma_force_control.analysis import normal_directions
    return np.einsum("ij,ij->i", series.tip, normal_directions(series))


def claim_overrun(runs):
    """Fig. 5.4: the overrun into the surface falls as K_F rises; before the contact (K_F inactive)
    every run moves alike."""
    line = _group(runs, "stiffness_line_kf")
    if not line:
        return None
    stable = [k for k in sorted(line, key=_value) if not instability(line[k])]
    if len(stable) < 2:
        return None
    overrun = {}
    for k in stable:
        s = line[k]
        t0 = _first_contact(s)
        d = _depth(s)
        i0 = int(np.searchsorted(s.t, t0))
        overrun[k] = float(np.max(d[i0:]) - d[i0])
    values = [overrun[k] for k in stable]
    limited = all(b <= (1.0 - EFFECT) * a for a, b in zip(values, values[1:]))
    base = line[stable[0]]
    t_free = min(_first_contact(line[k]) for k in stable)
    free = base.t < t_free
    apart = {k: float(np.max(np.abs(base.tip[free] - np.column_stack(
        [np.interp(base.t[free], line[k].t, line[k].tip[:, a]) for a in range(3)]))))
        if free.any() else float("nan") for k in stable[1:]}
    same_free = bool(free.any()) and all(d <= 1e-4 for d in apart.values())
    ok = limited and same_free
    reason = "; ".join(r for r, bad in (
        (f"the overrun does not fall by {100 * EFFECT:g} % with every K_F step", not limited),
        ("the runs differ before the first contact: in free motion the compensated F/T reading "
         "is not exactly zero (the tool's weight and inertia removed by a model), and K_F times "
         "it moves the reference; the thesis feeds back the ideal contact force",
         not same_free)) if bad)
    return Claim("16", "Stiffness control (section 5.1, fig. 5.4): 'The overrun into the surface "
                       "is limited as K_F parameter rises but this parameter is not active when "
                       "the contact is lost. This causes the same response in all simulation for "
                       "no contact cases'", _reproduced(ok),
                 "overrun past the first-contact point along the normal: " + ", ".join(
                     f"{k}: {_f(1000 * overrun[k])} mm" for k in stable)
                 + f"; free motion alike before the first contact (to 0.1 mm): {same_free} "
                 "(largest difference to " + stable[0] + ": " + ", ".join(
                     f"{k}: {_f(1000 * d)} mm" for k, d in apart.items()) + ")",
                 reason)


def _drift(series):
    """(slope N/s, relative change over the path) of the force in contact, from 2 SETTLE s
    after the first contact to the path's end."""
    t0 = _first_contact(series) + 2 * SETTLE
    slope = force_slope(series, t0, series.path_end)
    change = slope * (series.path_end - t0) / max(_contact_window_force(series), CONTACT_EPS)
    return slope, change


def _predicted_coupling(series, d_force, normal_only=False):
    """|C_tn| dF: the tangential shift a normal force change causes through the servo's
    compliance C = J K_p^-1 J' (m), at the mid-path pose of the run's robot and task
    (``normal_only``: C_nn, the servo's compliance along the normal, m/N)."""
    from puma_force_control.tools import inprocess
    params = (series.labels or {}).get("parameters") or inprocess.load_params("scenarios/line.yaml")
    model, _, task = inprocess.task_of(params, _model(inprocess.robot_of(params)))
    point = task.sample(float(series.t[len(series.t) // 2]))
    q = model.ik(point.position, point.rotation, model.initial_joint_positions)
    Jv = model.jacobian(q)[:3]
    wn = float(params.get("force_controller", {}).get("inner_loop.wn", 50.0))
    compliance = (Jv / (wn ** 2 * model.mass_matrix_diagonal(q))) @ Jv.T
    if normal_only:
        return float(compliance[0, 0])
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
                      "on the motion along u2')", _reproduced(passed),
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
                      "magnitude of interaction forces'", _reproduced(passed),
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
    group = _group(runs, "set_point_step", "admittance", "hybrid")
    if not group:
        return None
    parts, follows = [], {}
    for label in ("admittance", "hybrid"):
        s = group[label]
        t_s, before, after = _step_time(s)
        end = _steady(s)
        follows[label] = abs(end - after) <= SET_POINT_BAND * after
        parts.append(f"{label}: F_D {_f(before)} -> {_f(after)} N at {_f(t_s)} s, force at the "
                     f"end {_f(end)} N")
    ok = all(follows.values())
    return Claim("4", "Position/force controllers: 'The first group is composed of admittance and "
                      "hybrid controls where there is a desired force trajectory specified' "
                      "(chapter 6): both follow a step of F_D (to 5 %)", _reproduced(ok),
                 "; ".join(parts), "; ".join(f"{k} does not reach the new set-point"
                                             for k, good in follows.items() if not good))


def claim_set_point_compensators(runs):
    group = _group(runs, "set_point_step", "stiffness", "impedance")
    if not group:
        return None
    parts, still = [], {}
    for label in ("stiffness", "impedance"):
        s = group[label]
        t_s, before, after = _step_time(s)
        f_before = _mean_normal_force(s, t_s - 1.0, t_s)
        f_after = _mean_normal_force(s, t_s + 1.0, t_s + 2.0)
        still[label] = abs(f_after - f_before) < 0.1 * abs(after - before)
        parts.append(f"{label}: force {_f(f_before)} N before, {_f(f_after)} N after")
    ok = all(still.values())
    return Claim("4b", "Position controllers/force compensators: 'stiffness and impedance "
                       "controls where there is no desired force trajectory specified' (chapter "
                       "6): their force does not move with F_D", CHECK if ok else NOT_REPRODUCED,
                 "; ".join(parts),
                 "holds by construction: neither law reads F_D (analysis.NO_FORCE_SET_POINT), so "
                 "this checks our code, not the thesis" if ok else "; ".join(
                     f"{k}'s force moves with F_D, which it does not read: a bug"
                     for k, good in still.items() if not good))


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


HYBRID_SETS = ("kp=10 ki=7", "kp=10 ki=2", "kp=10 ki=15", "kp=20 ki=7")
# the line's PI sets again with the path 20 mm (not 5 mm) behind the wall: the arm hits it at
# 0.7-0.9 m/s (by the physics step) instead of ~0.17 m/s (the overshoot comes from the impact)
HYBRID_OFFSET_GROUP = "hybrid_line_gains_offset20"


def _impact_speed(series) -> float:
    """The tip's speed into the surface at the last sample before the first contact (m/s)."""
    contact = contact_mask(np.linalg.norm(series.force, axis=1))
    if not contact.any():
        return float("nan")
    i = int(np.argmax(contact))
    return float(normal_speed(series)[max(i - 1, 0)])


def _hybrid_effects(group):
    """The thesis' ki and kp effects in one group of HYBRID_SETS: (ki overshoot effect, small-ki
    steady error, kp timing effect, evidence)."""
    o = {k: _overshoot(group[k]) for k in HYBRID_SETS}
    err = {k: abs(_steady(group[k]) - F_D) for k in HYBRID_SETS}
    t5 = {k: _time_to_band(group[k], SET_POINT_BAND) for k in HYBRID_SETS}
    v = {k: _impact_speed(group[k]) for k in HYBRID_SETS}
    more_overshoot = o["kp=10 ki=15"] >= o["kp=10 ki=2"] + OVERSHOOT_EFFECT and \
        o["kp=10 ki=15"] > o["kp=10 ki=7"]
    steady_error = err["kp=10 ki=2"] >= 0.02 * F_D and err["kp=10 ki=2"] >= 2 * err["kp=10 ki=7"]
    a, b = t5["kp=10 ki=7"], t5["kp=20 ki=7"]
    kp_time = (math.isnan(a) != math.isnan(b)) or (
        not math.isnan(a) and abs(b - a) >= EFFECT * max(a, 1e-3))
    evidence = ("impact speed: " + ", ".join(f"{k}: {_f(1000 * v[k])} mm/s" for k in HYBRID_SETS)
                + "; overshoot: " + ", ".join(f"{k}: {_f(o[k])} %" for k in HYBRID_SETS)
                + "; error at the end: " + ", ".join(f"{k}: {_f(err[k])} N" for k in HYBRID_SETS)
                + "; time to the 5 % band: " + ", ".join(f"{k}: {_f(t5[k])} s"
                                                          for k in HYBRID_SETS))
    return more_overshoot, steady_error, kp_time, evidence


def _ki_slow(group) -> str:
    """Why ki hardly moves the overshoot: the points it moves (measured), beside the integral's
    time constant (1 + k_p) / k_i of the hybrid's PI."""
    o_low, o_high = _overshoot(group["kp=10 ki=2"]), _overshoot(group["kp=10 ki=15"])
    return (f"ki 2 -> 15 moves it by {_f(o_high - o_low)} points; the overshoot follows the "
            "impact, and the integral's time constant (1 + k_p) / k_i, 0.7-5.5 s here, is far "
            "longer than the impact's transient")


def claim_hybrid_gains(runs):
    group = _group(runs, "hybrid_line_gains", *HYBRID_SETS)
    if not group:
        return None
    over, error, _, evidence = _hybrid_effects(group)
    parts = [f"the campaign's line (path 5 mm behind the wall): {evidence}"]
    fast = _group(runs, HYBRID_OFFSET_GROUP, *HYBRID_SETS)
    fast_over = None
    if fast:
        fast_over, fast_error, _, fast_evidence = _hybrid_effects(fast)
        parts.append(f"path 20 mm behind the wall: {fast_evidence}")
    ok = over and error
    reason = "; ".join(r for r, bad in (
        (f"at the campaign's impact ki changes the overshoot by less than {OVERSHOOT_EFFECT:g} "
         f"points ({_ki_slow(group)})" + (
             "; the ki effect does appear at the 20 mm offset's impact, which the thesis does "
             "not imply: its hybrid approaches under position control, slowing near the "
             "surface ('when the end-effector is near the surface the slope of the motion to "
             "the surface decreases', fig. 5.50)" if fast_over else
             "" if fast_over is None else "; nor at the 20 mm offset's faster impact"),
         not over),
        ("the small ki leaves no steady error of 2 %", not error)) if bad)
    return Claim("5", "Hybrid control (section 5.4, figs. 5.50, 5.53): 'when the integral gain, "
                      "k_i, rises the overshoot becomes bigger and when small values are selected "
                      "for the integral gain, overshoot becomes smaller but a steady state error "
                      "arises' (judged at the campaign's impact; the overshoot comes from the "
                      "impact, so each run's impact speed is stated)", _reproduced(ok),
                 "; ".join(parts), reason)


def claim_hybrid_kp(runs):
    group = _group(runs, "hybrid_line_gains", *HYBRID_SETS)
    if not group:
        return None
    *_, kp_time, evidence = _hybrid_effects(group)
    parts, ok = [f"the campaign's line: {evidence}"], kp_time
    fast = _group(runs, HYBRID_OFFSET_GROUP, *HYBRID_SETS)
    if fast:
        *_, fast_kp, fast_evidence = _hybrid_effects(fast)
        parts.append(f"path 20 mm behind the wall: {fast_evidence}")
        ok = ok or fast_kp
    return Claim("5b", "Hybrid control (section 5.4, figs. 5.50, 5.53): 'Change in the "
                       "proportional gain, k_p, changes the time to reach the steady state' "
                       "(kp 10 -> 20 moves the time to the 5 % band by 20 % or more, at either "
                       "impact)", _reproduced(ok), "; ".join(parts),
                 "" if ok else "kp changes the time to the 5 % band by less than 20 % at every "
                 "offset tried: the settling is the integral's, (1 + k_p) / k_i")


def claim_hybrid_circle(runs):
    group = _group(runs, "hybrid_circle_gains", *HYBRID_SETS)
    if not group:
        return None
    over, error, kp_time, evidence = _hybrid_effects(group)
    ok = over and error and kp_time
    reason = "; ".join(r for r, bad in (
        (f"ki changes the overshoot by less than {OVERSHOOT_EFFECT:g} points", not over),
        ("the small ki leaves no steady error of 2 %", not error),
        ("kp changes the time to the 5 % band by less than 20 %", not kp_time)) if bad)
    return Claim("20", "Hybrid control on the circle (section 5.4, figs. 5.54-5.57): 'Same kinds "
                       "of responses are measured for the circle drawing on a planar surface "
                       "task' (the line's ki and kp effects, claims 5 and 5b, on the circle)",
                 _reproduced(ok), evidence, reason)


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
                      "always active')", _reproduced(passed), "first contact: " + "; ".join(parts),
                 "" if passed else "hybrid touches first")


def claim_hybrid_switch_slope(runs):
    group = _group(runs, "line_all", "hybrid")
    if not group:
        return None
    s = group["hybrid"]
    t0 = _first_contact(s)
    if math.isnan(t0):
        return Claim("19", HYBRID_SLOPE_TEXT, NOT_REPRODUCED, "no contact", "hybrid never touched")
    v = normal_speed(s)
    i0 = int(np.searchsorted(s.t, t0))
    # the approach's mean speed (the misoriented start's first swing would dominate a peak)
    d = _depth(s)
    approach = float((d[i0] - d[0]) / max(s.t[i0] - s.t[0], 1e-9))
    v_in = float(v[max(i0 - 1, 0)])
    after = (s.t > t0) & (s.t <= t0 + 0.2)
    v_after = float(np.max(v[after])) if after.any() else float("nan")
    slows = v_in <= (1.0 - EFFECT) * approach
    steeper = v_after >= (1.0 + EFFECT) * max(v_in, 0.0)
    ok = slows and steeper
    reason = "; ".join(r for r, bad in (
        ("the approach does not slow near the surface", not slows),
        ("the motion into the surface does not get steeper after the switch: from the contact "
         "on the wall's spring (k_SE) decelerates the tip, faster than the force subspace "
         "accelerates it", not steeper)) if bad)
    return Claim("19", HYBRID_SLOPE_TEXT, _reproduced(ok),
                 f"speed into the surface: mean over the approach {_f(1000 * approach)} mm/s, at "
                 f"the contact {_f(1000 * v_in)} mm/s, fastest in the 0.2 s after the switch "
                 f"{_f(1000 * v_after)} mm/s", reason)


HYBRID_SLOPE_TEXT = (
    "Hybrid control (section 5.4, fig. 5.50): 'The slope of the motion along u1 changes and "
    "becomes steeper as the manipulator hits the surface and the control switches to Hybrid "
    "Control ... when the end-effector is near the surface the slope of the motion to the surface "
    "decreases' (the speed at the contact 20 % below the approach's mean; after the switch 20 % "
    "above the contact's)")


def _corner(series) -> dict:
    """Position transients of a run on the discontinuous surface, along each plane's normal (m):
    the overshoot past the settled depth after the first contact ("start") and after the
    switch ("corner"), and the settled penetration of each plane (the depth past the plane,
    which runs through the seam (wall_x, seam_y, z): at the corner the tip may touch the second
    plane while still on the first, so where it first touches is no reference)."""
    t, t_sw = series.t, series.switch_time
    seam = np.array([float(_parameter(series, "puma_sim", "wall_x", 0.6)),
                     float(_parameter(series, "puma_sim", "seam_y", 0.1)), 0.0])
    f_d = series.desired_force
    n1 = f_d[int(np.searchsorted(t, t_sw)) - 1]
    n2 = f_d[-1]
    n1, n2 = n1 / max(np.linalg.norm(n1), 1e-9), n2 / max(np.linalg.norm(n2), 1e-9)
    d1, d2 = series.tip @ n1, series.tip @ n2
    f1, f2 = series.force @ n1, series.force @ n2
    out = {}
    for key, d, f, t_from, t_to, settle_to in (
            ("start", d1, f1, 0.0, t_sw, t_sw),
            ("corner", d2, f2, t_sw, t[-1], min(series.path_end, t[-1]))):
        touch = np.flatnonzero((t >= t_from) & (f > CONTACT_EPS))
        if not len(touch):
            out[key] = out[key + "_penetration"] = float("nan")
            continue
        i0 = touch[0]
        settled_sel = (t >= settle_to - STEADY_TAIL) & (t <= settle_to - 0.1)
        settled = float(np.mean(d[settled_sel])) if settled_sel.any() else float("nan")
        window = (t >= t[i0]) & (t <= min(t[i0] + 1.0, t_to))
        out[key] = float(np.max(d[window]) - settled)
        out[key + "_penetration"] = settled - float(seam @ (n1 if key == "start" else n2))
    return out


def _corner_text(c) -> str:
    return (f"start overshoot {_f(1000 * c['start'])} mm past {_f(1000 * c['start_penetration'])}"
            f" mm settled, corner overshoot {_f(1000 * c['corner'])} mm past "
            f"{_f(1000 * c['corner_penetration'])} mm settled")


def _force_transient(series):
    """(|F| before the switch, its peak in the 0.3 s after): the corner's force transient."""
    f = np.linalg.norm(series.force, axis=1)
    t_sw = series.switch_time
    before = float(np.mean(f[(series.t >= t_sw - 1.0) & (series.t <= t_sw - 0.1)]))
    peak = float(np.max(f[(series.t >= t_sw) & (series.t <= t_sw + 0.3)]))
    return before, peak


def _like_start(c) -> bool:
    """A corner transient 'like the transient state at the start': past the settled depth by
    20 % of the penetration or more, and at least half the start's overshoot."""
    return c["corner"] >= (TRANSIENT - 1.0) * abs(c["corner_penetration"]) and \
        c["corner"] >= 0.5 * c["start"]


def claim_discontinuous(runs):
    group = _group(runs, "discontinuous_all", "stiffness")
    gains = _group(runs, "admittance_discontinuous_u2", "u2 as u1", "u2 softer")
    if not group and not gains:
        return None
    parts, reasons = [], []
    if group:
        s = group["stiffness"]
        before, peak = _force_transient(s)
        c = _corner(s)
        force_ok, position_ok = peak >= TRANSIENT * before, _like_start(c)
        parts.append(f"stiffness: |F| {_f(before)} N before the switch, peak {_f(peak)} N after; "
                     + _corner_text(c))
        if not force_ok:
            reasons.append("no force transient at the switch for stiffness")
        if not position_ok:
            reasons.append("stiffness' corner transient is not like its start's")
    if gains:
        same, soft = _corner(gains["u2 as u1"]), _corner(gains["u2 softer"])
        great = same["corner"] >= abs(same["corner_penetration"]) and \
            same["corner"] >= (1.0 + EFFECT) * max(soft["corner"], 0.0)
        parts.append(f"admittance, the thesis' u1 gains (kp 0.002, ki 0.01, kd 1e-7) on u2: "
                     f"{_corner_text(same)}; softer u2 gains: {_corner_text(soft)}")
        if not great:
            reasons.append("the u1 gains on u2 do not overshoot the corner by the settled "
                           "penetration or more, 20 % beyond the softer gains")
    return Claim("7", "Discontinuous surface (figs. 5.14-5.18, 5.44-5.48): 'as the surface "
                      "changes after 3 seconds, transient state is seen like the transient state "
                      "at the start of the motion' (stiffness: a force peak 20 % above the level "
                      "before, a position overshoot past the settled depth of 20 % of the "
                      "penetration and half the start's); admittance with the u1 PID gains on u2: "
                      "'great overshoots in position trajectories observed' (at least the settled "
                      "penetration, 20 % beyond the softer u2 gains)",
                 _reproduced(not reasons), "; ".join(parts), "; ".join(reasons))


def claim_impedance_discontinuous(runs):
    group = _group(runs, "impedance_discontinuous_wn")
    if not group:
        return None
    parts, reasons = [], []
    for label, s in sorted(group.items()):
        before, peak = _force_transient(s)
        c = _corner(s)
        ok = peak >= TRANSIENT * before or _like_start(c)
        parts.append(f"{label}: |F| {_f(before)} N before the switch, peak {_f(peak)} N after; "
                     + _corner_text(c))
        if not ok:
            reasons.append(f"no transient at the switch for {label}")
    return Claim("17", "Impedance control on the discontinuous surface (section 5.2, fig. 5.29): "
                       "'Transient state is visible just like in the stiffness control when "
                       "moving from one surface to the other' (a force peak or a position "
                       "overshoot as claim 7 judges stiffness')", _reproduced(not reasons),
                 "; ".join(parts), "; ".join(reasons))


def claim_same_u1_force(runs):
    group = _group(runs, "admittance_discontinuous_u2", "u2 as u1")
    if not group or len(group) < 2:
        return None
    base = group["u2 as u1"]
    f_base = base.force[:, 0]
    parts, worst = [], 0.0
    for label, s in sorted(group.items()):
        if label == "u2 as u1":
            continue
        f = np.interp(base.t, s.t, s.force[:, 0])
        diff = f - f_base
        before = base.t < base.switch_time
        rms = float(np.sqrt(np.mean(diff ** 2)))
        rms_before = float(np.sqrt(np.mean(diff[before] ** 2)))
        worst = max(worst, rms / F_D)
        parts.append(f"{label}: RMS difference of the u1 force to 'u2 as u1' {_f(rms)} N over the "
                     f"run ({_f(rms_before)} N before the switch)")
    ok = worst <= SAME
    return Claim("18", "Admittance on the discontinuous surface (fig. 5.47): 'The applied force "
                       "responses in u1 axis came out to be the same because the same PID force "
                       "control parameters are used for the force control in u1 axis' (RMS "
                       f"difference within {100 * SAME:g} % of F_D over the whole run)",
                 _reproduced(ok), "; ".join(parts),
                 "" if ok else "the u2 gains change the u1 force: the corner's u2 transient moves "
                 "the tip along u1 too (the servo couples the axes)")


BOUNCE_GROUPS = ("impedance_bounce", "impedance_line_wn", "stiffness_line_kf", "line_all",
                 "circle_all", "stiffness_circle_kf", "impedance_circle_wn")


def _fingerprint(series):
    """Identical runs (run once, listed in several groups) have identical series."""
    return (len(series.t), float(series.t[-1]), series.force.tobytes()[-4096:],
            series.tip.tobytes()[-4096:])


def _law_of(name, label):
    if name.startswith("stiffness") or label == "stiffness":
        return "stiffness"
    if name.startswith("impedance") or label == "impedance":
        return "impedance"
    return None


def claim_bounce(runs):
    ratios, parts, found, seen = {"stiffness": [], "impedance": []}, [], False, {}
    for name in BOUNCE_GROUPS:
        group = _group(runs, name)
        if not group:
            continue
        found = True
        for label, s in group.items():
            law = _law_of(name, label)
            if law is None:
                continue
            key = _fingerprint(s)
            if key in seen:       # each distinct run once
                continue
            seen[key] = f"{name}/{label}"
            episodes = [(v_in, v_out) for _, v_in, _, v_out in bounces(s)
                        if v_in > 0.0 and not math.isnan(v_in)]
            if not episodes:
                continue
            r = [v_out / v_in for v_in, v_out in episodes]
            ratios[law] += r
            parts.append(f"{name}/{label}: {len(r)} bounces, out/in {_f(float(np.median(r)))} "
                         f"(first: in {_f(1000 * episodes[0][0])} mm/s, out "
                         f"{_f(1000 * episodes[0][1])} mm/s)")
    if not found:
        return None
    judged = ratios["stiffness"] + ratios["impedance"]
    faster = sum(r > 1.0 for r in judged)
    ok = bool(judged) and faster >= 0.75 * len(judged)
    by_law = "; ".join(
        f"{law}: {sum(r > 1.0 for r in rs)} of {len(rs)} bounces leave faster" if rs else
        f"{law}: no bounce (a free flight of {1000 * BOUNCE_FLIGHT:g} ms or more after a "
        f"contact) in any of its {sum(_law_of(*n.split('/', 1)) == law for n in seen.values())} "
        "distinct runs" for law, rs in ratios.items())
    reason = ("no stiffness or impedance run bounced" if not judged else
              f"only {faster} of {len(judged)} bounces leave faster than they came")
    return Claim("8", "Stiffness and impedance control: 'when the contact is lost in transient "
                      "state ... the end-effector bounces off the contact surfaces with a higher "
                      "speed than it goes into the surface' (chapter 6); in = free-flight "
                      "approach speed before the contact, out = leaving speed after it, each "
                      "distinct run counted once (3 in 4 bounces leave faster)", _reproduced(ok),
                 f"{len(seen)} distinct runs; {by_law}; " + "; ".join(parts),
                 "" if ok else reason)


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
                      "in the Cartesian space is large' (chapter 6)", _reproduced(passed),
                 "; ".join(parts),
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
                       "and admittance)", _reproduced(ok), "; ".join(parts),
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
                       "crosses a slot in the wall", _reproduced(chatters), "; ".join(parts),
                 "" if chatters else "the plain switch leaves and re-enters force control once "
                 "per contact loss")


TOOL_MASS = 1.0     # kg: the tool the F/T sensor carries (the setup), put between the springs
SENSOR_STIFFNESS = 5000.0   # N/m: k_S of the setup (puma_sim's default)


def _effective_mass(series) -> float:
    """The tip's effective mass along the normal as the joint servo sees it (kg): 1 / (wn^2
    C_nn), C = J K_p^-1 J' at the run's mid-path pose (as _predicted_coupling)."""
    wn = float(_parameter(series, "force_controller", "inner_loop.wn", 50.0))
    return 1.0 / (wn ** 2 * _predicted_coupling(series, 1.0, normal_only=True))


def _model_radii(series, k_e):
    """The sampled admittance loop's spectral radius (environment_loop) at ``k_e`` for the run's
    gains and period: (without, with) the tool mass between the sensor spring and the wall."""
    from puma_force_control.environment_loop import admittance_radius
    k_s = float(_parameter(series, "puma_sim", "sensor_stiffness", SENSOR_STIFFNESS))
    period = float(_parameter(series, "puma_sim", "control_period", 0.001))
    gains = {k: _gain(series, "admittance", k) for k in ("kp", "ki", "kd")}
    wn = float(_parameter(series, "force_controller", "inner_loop.wn", 50.0))
    zeta = float(_parameter(series, "force_controller", "inner_loop.zeta", 0.8))
    m = _effective_mass(series)
    return tuple(admittance_radius(k_s, k_e, m, period, wn=wn, zeta=zeta, m_tool=m_tool, **gains)
                 for m_tool in (0.0, TOOL_MASS))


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
    measured = "; ".join(f"k_E {k.split('=', 1)[1]} N/m: {v or 'stable'}, overshoot {_f(o)} %, "
                         f"time to the 5 % band {_f(t)} s" for k, v, o, t in rows)
    series = group[labels[0]]
    k_s = float(_parameter(series, "puma_sim", "sensor_stiffness", SENSOR_STIFFNESS))
    # the thesis' own model around k_E = k_S (a decade each side), and the campaign's k_E
    grid = sorted({_value(k) for k in labels} | {k_s * f for f in (0.1, 0.5, 1.0, 2.0, 10.0)})
    radii = {k_e: _model_radii(series, k_e) for k_e in grid}
    near = [k_e for k_e in grid if 0.1 * k_s <= k_e <= 10.0 * k_s]
    model_stable_near = all(max(radii[k]) < 1.0 for k in near)
    model = ("the sampled 1-D loop (environment_loop, the run's gains and period, effective "
             f"mass {_f(_effective_mass(series))} kg) has spectral radius, without / with a "
             f"{TOOL_MASS:g} kg tool between the sensor spring and the wall: " + ", ".join(
                 f"k_E {k_e:g}: {radii[k_e][0]:.5f} / {radii[k_e][1]:.5f}" for k_e in grid))
    unstable = [f"k_E {k_e:g} with the tool" for k_e in grid if radii[k_e][1] >= 1.0] + [
        f"k_E {k_e:g}" for k_e in grid if radii[k_e][0] >= 1.0]
    where = ("; the model's only instability is at " + ", ".join(unstable) + ", the stiff "
             "wall's end: the tool on k_E is an undamped mode at sqrt(k_E / m_t), near 1 / T "
             "there, the opposite end from the thesis' k_E ~ k_S") if unstable else ""
    if worse:
        verdict, reason = REPRODUCED, ""
    elif model_stable_near:
        verdict = CONTRADICTED
        reason = ("the thesis never simulated it ('change in the stiffness of the environment "
                  "will not be considered', chapter 5); under its own model the softer the wall, "
                  "the calmer the loop: k_SE = 1/(1/k_E + 1/k_S) falls with k_E, and with it the "
                  "loop gains k_p k_SE and k_i k_SE; with or without a tool mass between the "
                  "springs the preset gains stay stable from k_E = k_S/10 to 10 k_S, and the "
                  "simulated runs settle calmer as k_E nears k_S" + where)
    else:
        verdict = NOT_REPRODUCED
        reason = ("the simulated runs stay stable near k_S, though the 1-D model with the tool "
                  "mass is unstable somewhere in k_S/10..10 k_S")
    return Claim("12", "Admittance control: 'when the stiffness of the environment is close to "
                       "the stiffness of the force sensor ... preset PID parameters ... could "
                       "fail and may cause destabilization of the contact force' (chapter 6)",
                 verdict, f"{measured}; {model}", reason)


TWO_SIDED = (("stiffness", "stiffness, one-sided", "stiffness, two-sided"),
             ("impedance wn=15", "impedance, one-sided", "impedance, two-sided"),
             ("impedance wn=6", "impedance wn=6, one-sided", "impedance wn=6, two-sided"))


def _first_peak(series) -> float:
    """The force peak in the first IMPACT window after the first contact (N)."""
    t0 = _first_contact(series)
    if math.isnan(t0):
        return float("nan")
    sel = (series.t >= t0) & (series.t <= t0 + 0.2)
    return float(np.max(np.linalg.norm(series.force[sel], axis=1)))


def _leaving_ratio(series) -> float:
    """Median out/in speed of the run's bounces (nan: none)."""
    r = [v_out / v_in for _, v_in, _, v_out in bounces(series) if v_in > 0.0]
    return float(np.median(r)) if r else float("nan")


def claim_two_sided(runs):
    group = _group(runs, "two_sided")
    if not group:
        return None
    parts, smaller, excessive, judged = [], [], [], 0
    for name, one_label, two_label in TWO_SIDED:
        one, two = group.get(one_label), group.get(two_label)
        if one is None or two is None:
            continue
        r1, r2 = _leaving_ratio(one), _leaving_ratio(two)
        p1, p2 = _first_peak(one), _first_peak(two)
        parts.append(f"{name}: leaving speed out/in {_f(r1)} one-sided -> {_f(r2)} two-sided, "
                     f"first-contact force peak {_f(p1)} -> {_f(p2)} N")
        if math.isnan(r1):
            parts[-1] += " (one-sided: no bounce to make smaller)"
            continue
        judged += 1
        smaller.append(math.isnan(r2) or r2 <= (1.0 - EFFECT) * r1)
        excessive.append(p2 >= (1.0 + EFFECT) * p1)
    if not parts:
        return None
    ok = judged > 0 and all(smaller) and all(excessive)
    reason = "; ".join(r for r, bad in (
        ("no one-sided run bounced", judged == 0),
        ("the two-sided law does not cut the leaving speed by 20 %", not all(smaller)),
        ("the predicted excess force at the first contact (20 % above the one-sided peak) does "
         "not appear", not all(excessive))) if bad)
    return Claim("13", "'To make this bouncing off smaller, stiffness and impedance controls can "
                       "be made to work for both sides ... The only problem that may rise is the "
                       "excessive amount of force exerted on the surface when the first contact "
                       "is achieved' (chapter 6, proposed): the leaving speed (out/in) falls by "
                       "20 %, the first-contact force peak rises by 20 %", _reproduced(ok),
                 "; ".join(parts), reason)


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
                       "sine of F_D (RMS error within 20 % of the variation)", _reproduced(ok),
                 "; ".join(parts),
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
                       "constant of the manipulator when it is in contact'",
                 CHECK if passed else NOT_REPRODUCED,
                 f"free motion as stiffness control's (to 0.1 mm): {same_free}; steady force: "
                 f"stiffness {_f(f_s)} N, first-order impedance {_f(f_1)} N (series springs "
                 f"with 2 zeta K_F2 / wn predict {_f(predicted)} N)",
                 "tests our law against its own formula (eq. 3.5 with the series springs), "
                 "not a result of the thesis (which has no figure of it)" if passed else
                 "the steady force does not follow the series-spring prediction within 10 %: "
                 "the law is not what eq. 3.5 says")


def claim_gains_environment(runs):
    """Sections 3.1-3.3: a preset gain exerts a different force on a different environment."""
    group = _group(runs, "stiffness_environment")
    if not group:
        return None
    setup = _group(runs, "line_all", "stiffness")   # the same law and K_F on the setup's wall
    group = {**({"k_E=1e+06": setup["stiffness"]} if setup else {}), **group}
    if len(group) < 2:
        return None
    labels = sorted(group, key=lambda k: -_value(k))
    forces = {k: _contact_window_force(group[k]) for k in labels}
    values = [forces[k] for k in labels]
    spread = (max(values) - min(values)) / max(max(values), CONTACT_EPS)
    ok = spread >= EFFECT
    parts = ["fixed K_F = " + _f(_gain(group[labels[0]], "stiffness", "k_f")) + " m/N, mean "
             "contact force by k_E: " + ", ".join(f"k_E {k.split('=', 1)[1]} N/m: {_f(forces[k])} N"
                                                 for k in labels)
             + f" (spread {_f(100 * spread)} % of the largest)"]
    admittance = _group(runs, "admittance_environment")
    if admittance:
        parts.append("admittance with preset gains holds F_D on every k_E (its integral) but its "
                     "time to the 5 % band moves: " + ", ".join(
                         f"{k}: {_f(_time_to_band(s, SET_POINT_BAND))} s"
                         for k, s in sorted(admittance.items(), key=lambda kv: -_value(kv[0]))))
    parts.append("the k_E maps (docs/results/map_kf_ke, docs/results/adaptive_admittance) show "
                 "where preset gains fail")
    return Claim("21", "'As the environment changes, the value of K_F should change to exert the "
                       "same force on different environments. This could be achieved with an "
                       "adaptive algorithm' (section 3.1; likewise the impedance and admittance "
                       "terms, 3.2-3.3): with K_F fixed the force moves by 20 % or more over the "
                       "k_E range", _reproduced(ok), "; ".join(parts),
                 "" if ok else "the force hardly changes with k_E: the series springs' compliance "
                 "is dominated by K_F and the servo's, not 1/k_SE")


CLAIMS = (claim_stiffness, claim_stiffness_drift, claim_decoupling, claim_impedance,
          claim_set_point, claim_set_point_compensators, claim_hybrid_gains, claim_hybrid_kp,
          claim_hybrid_later, claim_discontinuous, claim_bounce, claim_error_mapping,
          claim_start_transient, claim_hybrid_chattering, claim_admittance_environment,
          claim_two_sided, claim_variable_force, claim_first_order_impedance, claim_overrun,
          claim_impedance_discontinuous, claim_same_u1_force, claim_hybrid_switch_slope,
          claim_hybrid_circle, claim_gains_environment)


def evaluate_claims(runs: dict) -> list:
    """The claims whose groups are in ``runs`` ({group: {label: RunSeries}}), each with the runs
    it read in which the controller's max_contact_force back-off fired."""
    out = []
    for check in CLAIMS:
        _READ.clear()
        claim = check(runs)
        if claim is None:
            continue
        flagged = {}
        for name, labels in _READ:
            for label in labels:
                series = (runs.get(name) or {}).get(label)
                if series is not None and backoffs(series):
                    flagged[f"{name}/{label}"] = backoffs(series)
        claim.backoffs = [f"{k}: {n}" for k, n in flagged.items()]
        out.append(claim)
    return out


def summary(claims) -> str:
    """'N claims: a REPRODUCED, b NOT REPRODUCED, c CONTRADICTED, d CHECK'."""
    counts = {v: sum(c.verdict == v for c in claims) for v in VERDICTS}
    return f"{len(claims)} claims: " + ", ".join(f"{n} {v}" for v, n in counts.items())
