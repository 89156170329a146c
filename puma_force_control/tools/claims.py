"""The thesis' findings (chapters 5 and 6), each checked from the data of a reproduce campaign.

A claim that does not hold is reported as FAIL with the numbers: a finding, not something to tune
away. Claims whose groups were not run are left out.
"""
import math
from dataclasses import dataclass

import numpy as np

from puma_force_control.analysis import contact_mask, normal_force

SET_POINT_BAND = 0.02      # "reaches the set-point": steady-state mean within 2 % of F_D
NO_TRACKING_BAND = 0.10    # "does not track": steady-state mean more than 10 % away from F_D
DECOUPLING_TOLERANCE = 1e-3  # m: u2/u3 paths of a sweep agree to 1 mm


@dataclass
class Claim:
    number: int
    text: str
    passed: bool
    evidence: str


def _results(groups, name):
    group = groups.get(name)
    if group is None:
        return None
    return {r.spec.label: r for r in group.results}


def _m(result, key):
    if result is None or result.metrics is None:
        return float("nan")
    return getattr(result.metrics, key)


def _f(x):
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


def _stable(result):
    return result is not None and result.metrics is not None and not result.metrics.diverged


def _mean_force(series, t_from, t_to, axis):
    sel = (series.t >= t_from) & (series.t <= t_to)
    return float(np.mean(series.force[sel, axis])) if sel.any() else float("nan")


def claim_stiffness(groups):
    runs = _results(groups, "stiffness_line_kf")
    if not runs:
        return None
    labels = list(runs)
    def steady(k):  # a run that never touched the wall pressed 0 N
        if runs[k].metrics is not None and math.isnan(runs[k].metrics.time_to_first_contact):
            return 0.0
        return _m(runs[k], "steady_state_mean")

    means = [steady(k) for k in labels]
    stable = [k for k in labels if _stable(runs[k])]
    stable_means = [steady(k) for k in stable]
    decreasing = len(stable_means) >= 2 and all(a > b for a, b in zip(stable_means, stable_means[1:]))
    # drift toward zero: over the contact window the force falls from its peak
    drifts = []
    for k in stable:
        s = runs[k].series
        f_n, _ = normal_force(s)
        contact = contact_mask(np.linalg.norm(s.force, axis=1))
        if contact.any():
            inside = f_n[contact]
            drifts.append(inside[-len(inside) // 10:].mean() < inside.max())
    largest = runs[labels[-1]]
    # a run that did not happen is no evidence: unstable means it ran and diverged or bounced
    largest_unstable = largest.metrics is not None and (
        largest.metrics.diverged or largest.metrics.contact_losses > 0)
    passed = decreasing and all(drifts) and largest_unstable
    evidence = ("steady force by K_F: " + ", ".join(f"{k}: {_f(v)} N" for k, v in zip(labels, means))
                + f"; decreasing: {decreasing}; force below its peak at the end: {all(drifts)}; "
                f"largest K_F unstable or bouncing: {largest_unstable}")
    return Claim(1, "Stiffness: larger K_F lowers the contact force; the force drifts toward zero; "
                    "too large K_F goes unstable", passed, evidence)


def claim_decoupling(groups):
    worst, found = 0.0, False
    for name in ("stiffness_line_kf", "impedance_line_wn", "hybrid_line_gains", "admittance_line_pid"):
        runs = _results(groups, name)
        if not runs:
            continue
        series = [r.series for r in runs.values() if _stable(r)]
        if len(series) < 2:
            continue
        found = True
        base = series[0]
        for other in series[1:]:
            for axis in (1, 2):
                sel = base.t >= base.path_start
                other_axis = np.interp(base.t[sel], other.t, other.tip[:, axis])
                worst = max(worst, float(np.max(np.abs(base.tip[sel, axis] - other_axis))))
    if not found:
        return None
    return Claim(2, "The force gain changes nothing along u2 and u3 (decoupling)",
                 worst < DECOUPLING_TOLERANCE,
                 f"largest u2/u3 difference between the runs of a gain sweep after the approach: "
                 f"{worst * 1000:.3g} mm (tolerance {DECOUPLING_TOLERANCE * 1000:g} mm)")


def claim_impedance(groups):
    runs = _results(groups, "impedance_line_wn")
    if not runs or len(runs) < 2:
        return None
    high, low = runs.get("impedance.wn=15.0"), runs.get("impedance.wn=6.0")
    if high is None or low is None or high.series is None or low.series is None:
        return None

    def free_overshoot(series):
        # tip beyond its reference along u1 before first contact: the unconstrained motion
        contact = contact_mask(np.linalg.norm(series.force, axis=1))
        end = int(np.argmax(contact)) if contact.any() else len(series.t)
        lag = series.reference[:end, 0] - series.tip[:end, 0]
        return float(np.max(np.abs(lag))) if end else 0.0

    o_high, o_low = free_overshoot(high.series), free_overshoot(low.series)
    f_high, f_low = _m(high, "steady_state_mean"), _m(low, "steady_state_mean")
    passed = o_low > o_high and f_low < f_high
    note = (" (eq. 3.6 with F = 0 leaves X_I = X_D: the impedance filter is transparent in free "
            "motion, so wn cannot change it there)" if abs(o_low - o_high) < 1e-6 else "")
    return Claim(3, "Impedance: lower wn gives more overshoot in free motion and lower contact force",
                 passed, f"free-motion deviation from the reference along u1: wn=15 {_f(o_high * 1000)} mm, "
                         f"wn=6 {_f(o_low * 1000)} mm; steady force: wn=15 {_f(f_high)} N, wn=6 {_f(f_low)} N"
                         + note)


def claim_set_point(groups):
    runs = _results(groups, "line_all")
    if not runs:
        return None

    def off(label):
        r = runs.get(label)
        target = 15.0
        return abs(_m(r, "steady_state_mean") - target) / target

    tracking = {k: off(k) for k in ("admittance", "hybrid")}
    not_tracking = {k: off(k) for k in ("stiffness", "impedance")}
    passed = all(v <= SET_POINT_BAND for v in tracking.values()) and all(
        v > NO_TRACKING_BAND for v in not_tracking.values())
    evidence = "; ".join(f"{k}: {_f(_m(runs.get(k), 'steady_state_mean'))} N" for k in
                         ("admittance", "hybrid", "stiffness", "impedance"))
    return Claim(4, "Admittance and hybrid reach the 15 N set-point; stiffness and impedance do not track "
                    "a set-point", passed, evidence + f" (set-point band +-{SET_POINT_BAND:.0%})")


def claim_hybrid_gains(groups):
    runs = _results(groups, "hybrid_line_gains")
    if not runs:
        return None
    base, low_ki, high_ki, high_kp = (runs.get(k) for k in ("kp=10 ki=7", "kp=10 ki=2", "kp=10 ki=15", "kp=20 ki=7"))
    o_base, o_low, o_high = (_m(r, "overshoot_percent") for r in (base, low_ki, high_ki))
    e_base = abs(_m(base, "steady_state_mean") - 15.0)
    e_low = abs(_m(low_ki, "steady_state_mean") - 15.0)
    s_base, s_kp = _m(base, "settling_time"), _m(high_kp, "settling_time")
    kp_changes = (math.isnan(s_base) != math.isnan(s_kp)) or (
        not math.isnan(s_base) and abs(s_kp - s_base) > 0.1 * max(s_base, 1e-3))
    passed = o_high > o_base >= o_low and e_low > e_base and kp_changes
    return Claim(5, "Hybrid: larger ki gives more overshoot, smaller ki a steady-state error; kp changes the "
                    "time to steady state", passed,
                 f"overshoot ki=2/7/15: {_f(o_low)}/{_f(o_base)}/{_f(o_high)} %; steady error ki=2: {_f(e_low)} N "
                 f"vs ki=7: {_f(e_base)} N; settling kp=10: {_f(s_base)} s, kp=20: {_f(s_kp)} s")


def claim_hybrid_later(groups):
    evidence, passed, found = [], True, False
    for name in ("line_all", "circle_all"):
        runs = _results(groups, name)
        if not runs or "hybrid" not in runs or "admittance" not in runs:
            continue
        found = True
        t_h, t_a = _m(runs["hybrid"], "time_to_first_contact"), _m(runs["admittance"], "time_to_first_contact")
        passed = passed and t_h > t_a
        evidence.append(f"{name}: hybrid {_f(t_h)} s, admittance {_f(t_a)} s")
    if not found:
        return None
    return Claim(6, "Hybrid reaches the surface later than admittance with the same position gains", passed,
                 "first contact: " + "; ".join(evidence))


def claim_discontinuous(groups):
    runs = _results(groups, "discontinuous_all")
    if not runs:
        return None
    evidence, passed = [], True
    for label in ("stiffness", "admittance"):
        r = runs.get(label)
        if r is None or r.series is None:
            passed = False
            evidence.append(f"{label}: no data")
            continue
        s, t_sw = r.series, r.series.switch_time
        before_u1 = _mean_force(s, t_sw - 1.0, t_sw - 0.1, 0)
        after_u1 = _mean_force(s, t_sw + 0.5, s.path_end, 0)
        after_u2 = _mean_force(s, t_sw + 0.5, s.path_end, 1)
        steady = _mean_force(s, t_sw - 1.0, t_sw - 0.1, 0)
        corner = _m(r, "peak_corner_force")
        moved = before_u1 > 1.0 and after_u2 > 1.0 and abs(after_u1) < after_u2
        transient = corner > 1.2 * max(steady, 1e-3)
        passed = passed and moved and transient
        evidence.append(f"{label}: F_u1 before {_f(before_u1)} N, after: F_u1 {_f(after_u1)} N, F_u2 {_f(after_u2)} N; "
                        f"corner peak {_f(corner)} N")
    return Claim(7, "Discontinuous surface: a transient when the surface changes at 3 s, the force moves "
                    "from u1 to u2", passed, "; ".join(evidence))


def claim_bounce(groups):
    """After a contact loss the tip leaves faster than it came in (stiffness, impedance)."""
    evidence, speeds, found = [], [], False
    names = [n for n in ("stiffness_line_kf", "impedance_line_wn", "discontinuous_all", "line_all",
                         "circle_all") if n in groups]
    if not names:
        return None
    for name in names:
        runs = _results(groups, name)
        for label, r in runs.items():
            if r.series is None or not any(a in (label + name) for a in ("stiffness", "impedance")):
                continue
            if name in ("line_all", "circle_all", "discontinuous_all") and label not in ("stiffness", "impedance"):
                continue
            s = r.series
            f_mag = np.linalg.norm(s.force, axis=1)
            contact = contact_mask(f_mag)
            losses = np.nonzero(contact[:-1] & ~contact[1:])[0]
            if not contact.any() or not len(losses):
                continue
            found = True
            f_n, f_d = normal_force(s)
            n = s.desired_force / np.maximum(np.linalg.norm(s.desired_force, axis=1), 1e-9)[:, None]
            v = np.gradient(s.tip, s.t, axis=0)
            v_n = np.einsum("ij,ij->i", v, n)  # + into the surface
            first = int(np.argmax(contact))
            approach = float(np.max(v_n[max(first - 20, 0):first + 1]))
            leave = float(max(-np.min(v_n[i:i + 50]) for i in losses))
            speeds.append(leave > approach)
            evidence.append(f"{name}/{label}: in {approach * 1000:.3g} mm/s, out {leave * 1000:.3g} mm/s")
    if not found:
        return Claim(8, "Losing contact makes stiffness/impedance bounce off faster than they approached", False,
                     "no stiffness or impedance run lost contact in this simulation, so the bounce could not "
                     "be observed")
    return Claim(8, "Losing contact makes stiffness/impedance bounce off faster than they approached",
                 all(speeds), "; ".join(evidence))


def claim_error_mapping(groups):
    runs = _results(groups, "error_mapping_large_error")
    if not runs:
        return None
    ik, jac = runs.get("ik"), runs.get("jacobian_inverse")

    def recovered(r):  # did not diverge and presses the set-point at the end
        return _stable(r) and abs(_m(r, "steady_state_mean") - 15.0) < NO_TRACKING_BAND * 15.0

    ik_ok, jac_ok = recovered(ik), recovered(jac)
    return Claim(9, "Comparing in joint space through IK stays stable for large Cartesian errors where the "
                    "inverse Jacobian does not", ik_ok and not jac_ok,
                 f"start 0.43 m and 110 deg off the reference: IK recovered {ik_ok} (path RMSE "
                 f"{_f(_m(ik, 'path_rmse') * 1000)} mm, peak force {_f(_m(ik, 'max_force'))} N); inverse "
                 f"Jacobian recovered {jac_ok} (path RMSE {_f(_m(jac, 'path_rmse') * 1000)} mm, peak force "
                 f"{_f(_m(jac, 'max_force'))} N)")


CLAIMS = (claim_stiffness, claim_decoupling, claim_impedance, claim_set_point, claim_hybrid_gains,
          claim_hybrid_later, claim_discontinuous, claim_bounce, claim_error_mapping)


# Why a claim can fail in this simulation (reported with the numbers when it does).
WHY_NOT = {
    1: "K_F k_SE ~ 100 at K_F = 0.02: a stiff position servo with a force-to-position feedback K_F "
       "stays stable in continuous time (it only loses damping, zeta / sqrt(1 + K_F k_SE)); here the "
       "tip floats on the wall at ~0 N instead. The thesis' instability above 0.01 points at its "
       "simulation (solver step, sensor dynamics), which this one does not have.",
    2: "the joint-space PD is not decoupled in Cartesian space: another normal force means other "
       "joint torques, which move the tangential path by a millimetre or two through the arm's "
       "coupled inertia (the path lags the reference by ~8 mm anyway: the inner loop has no "
       "velocity feedforward).",
    3: "with F = 0 eq. 3.6 gives X_I = X_D exactly, so the impedance filter cannot change free "
       "motion; only the contact force depends on wn.",
    4: "hybrid with the thesis' PI (kp = 10, ki = 7) converges with a time constant (1 + kp)/ki = "
       "1.6 s and is still a few per cent short at the end of the run.",
    5: "with the position subspace removed along the normal, the force loop J^T (kp E + ki int E) "
       "against the compliant wall is first order: no gain set overshoots, so the ki trend of the "
       "thesis' figures 5.50/5.53 cannot appear.",
    6: "",
    7: "the reference stops at the seam (a 90 deg corner keeps a continuous velocity only by "
       "stopping) with the tool on the corner bisector, so the force laws cross it with little "
       "transient; the thesis' reference turned the corner at speed.",
    8: "the inner loop's damping (K_v = 2 zeta wn M) acts with or without contact, so the tip does "
       "not leave the wall faster than it came.",
    9: "away from singular configurations and with the torque limits, the inverse-Jacobian mapping "
       "still points the right way even for a 0.43 m / 110 deg error; both recover.",
}


def evaluate_claims(groups: dict) -> list:
    claims = [c for c in (check(groups) for check in CLAIMS) if c is not None]
    for claim in claims:
        if not claim.passed and WHY_NOT.get(claim.number):
            claim.evidence += f". Why not here: {WHY_NOT[claim.number]}"
    return claims
