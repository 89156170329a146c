"""Metrics of one run from its time series (ROS-free): what the experiment report tabulates.

A run is sampled on one time base: tip position, contact force F (the force the tool applies to the
environment, world), reference tip position and desired force F_D. The force-controlled direction
at each sample is F_D / |F_D|; the contact force "along the normal" is F . n.
"""
from dataclasses import asdict, dataclass, field

import numpy as np

from puma_force_control.control import ALGORITHMS

# The series' F is the simulator's ground truth, exactly zero out of contact: any force is
# contact, however small (a 0.25 N run is still in contact).
CONTACT_EPS = 1e-6       # N
SETTLING_BAND = 0.02     # +-2 % of F_D
IMPACT_WINDOW = 0.2      # s after first contact (and around the corner) for the peak force
STEADY_FRACTION = 0.25   # the last quarter of the contact window (to the run's end) is "steady"
# The laws whose command does not depend on F_D: the force follows from the position reference,
# the law's compliance and the surface (X_D* = X_D - K_F F, a target impedance). F_D still comes
# with their runs (it selects the force axes) but is no target: the metrics against it (force
# RMSE, overshoot, settling) are n/a for them, and the figures draw no "desired" line.
NO_FORCE_SET_POINT = frozenset(name for name, law in ALGORITHMS.items() if not law.FORCE_SET_POINT)
SET_POINT_METRICS = ("force_rmse", "overshoot_percent", "settling_time")


@dataclass
class RunSeries:
    t: np.ndarray                 # (N,) s
    tip: np.ndarray               # (N, 3) m
    force: np.ndarray             # (N, 3) N, F applied by the tool
    reference: np.ndarray         # (N, 3) m, desired tip position
    desired_force: np.ndarray     # (N, 3) N
    path_start: float = 0.0       # s, end of the approach phase
    path_end: float = np.inf      # s, end of the path phase
    switch_time: float = None     # s, surface change of the discontinuous task
    labels: dict = field(default_factory=dict)
    # further series on the same time base, e.g. "force_error" (N, 3) of the controller, and
    # run facts, e.g. "divergences" (the simulator's count)
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        n = len(self.t)
        for name in ("tip", "force", "reference", "desired_force"):
            arr = np.asarray(getattr(self, name), float)
            if arr.shape != (n, 3):
                raise ValueError(f"{name} must have shape ({n}, 3), got {arr.shape}")
            setattr(self, name, arr)
        self.t = np.asarray(self.t, float)
        if n < 2 or np.any(np.diff(self.t) <= 0):
            raise ValueError("t must be strictly increasing with at least two samples")


@dataclass
class RunMetrics:
    time_to_first_contact: float
    force_rmse: float
    overshoot_percent: float
    settling_time: float
    steady_state_mean: float
    steady_state_std: float
    peak_impact_force: float
    peak_corner_force: float
    contact_losses: int
    path_rmse: float
    max_force: float
    diverged: bool
    force_set_point: bool = True  # False: SET_POINT_METRICS are n/a (nan), NO_FORCE_SET_POINT
    # the controller's max_contact_force back-offs (extra["backoffs"]): a run where it fired is
    # not the law's own response, and every table and claim it feeds says so
    backoffs: int = 0

    def as_dict(self):
        return asdict(self)


def has_force_set_point(run: RunSeries) -> bool:
    """Whether the run's law tracks F_D: False for the NO_FORCE_SET_POINT laws, by the run's
    labels["parameters"]["force_controller"]["algorithm"] (True where the labels do not say)."""
    parameters = (run.labels or {}).get("parameters") or {}
    return (parameters.get("force_controller") or {}).get("algorithm") not in NO_FORCE_SET_POINT


def normal_force(run: RunSeries):
    """F along the desired force direction, and |F_D| (both (N,))."""
    magnitude = np.linalg.norm(run.desired_force, axis=1)
    safe = np.where(magnitude > 1e-9, magnitude, 1.0)
    n = run.desired_force / safe[:, None]
    return np.einsum("ij,ij->i", run.force, n), magnitude


def contact_mask(force_magnitude):
    """Contact at each sample: any (ground-truth) force."""
    return np.asarray(force_magnitude) > CONTACT_EPS


def normal_directions(run: RunSeries) -> np.ndarray:
    """(N, 3) unit normals into the surface: F_D / |F_D|, or the last such one where F_D = 0."""
    f_d = run.desired_force
    norm = np.linalg.norm(f_d, axis=1)
    n = np.zeros_like(f_d)
    last = np.array([1.0, 0.0, 0.0])
    for i in range(len(norm)):
        if norm[i] > 1e-9:
            last = f_d[i] / norm[i]
        n[i] = last
    return n


def contact_episodes(run: RunSeries) -> list:
    """[(first, end), ...] sample index ranges in contact; ``end`` is the first free sample after
    the episode (len(t) if the run ends in contact)."""
    contact = contact_mask(np.linalg.norm(run.force, axis=1))
    edges = np.flatnonzero(np.diff(contact.astype(int)))
    starts = list(edges[contact[edges + 1]] + 1)
    ends = list(edges[~contact[edges + 1]] + 1)
    if contact[0]:
        starts.insert(0, 0)
    if len(ends) < len(starts):
        ends.append(len(contact))
    return list(zip(starts, ends))


def normal_speed(run: RunSeries) -> np.ndarray:
    """The tip's speed along the surface normal (m/s, positive into the surface)."""
    velocity = np.gradient(run.tip, run.t, axis=0)
    return np.einsum("ij,ij->i", velocity, normal_directions(run))


BOUNCE_FLIGHT = 0.02      # s: a bounce flies free this long at least (shorter is chatter)


def bounces(run: RunSeries, min_flight=BOUNCE_FLIGHT) -> list:
    """Each contact episode followed by at least ``min_flight`` s of free flight, as (t_in,
    speed_in, t_out, speed_out): the free-flight approach speed (into the surface, at the last
    free sample before contact) and the leaving speed (away from it, at the first free sample
    after). An episode that starts the run has no approach speed (nan)."""
    v = normal_speed(run)
    episodes = contact_episodes(run)
    out = []
    for k, (first, end) in enumerate(episodes):
        if end >= len(run.t):
            continue
        next_contact = episodes[k + 1][0] if k + 1 < len(episodes) else len(run.t) - 1
        if run.t[next_contact] - run.t[end] < min_flight:
            continue
        v_in = float(v[first - 1]) if first > 0 else float("nan")
        out.append((float(run.t[first]), v_in, float(run.t[end]), float(-v[end])))
    return out


def holds_contact(run: RunSeries, tail=0.5) -> bool:
    """In contact at every sample of the last ``tail`` s."""
    sel = run.t >= run.t[-1] - tail
    return bool(np.all(contact_mask(np.linalg.norm(run.force[sel], axis=1))))


def force_slope(run: RunSeries, t_from, t_to) -> float:
    """Least-squares slope of F along the normal over [t_from, t_to] (N/s); nan if < 10 samples."""
    f_n, _ = normal_force(run)
    sel = (run.t >= t_from) & (run.t <= t_to)
    if np.count_nonzero(sel) < 10:
        return float("nan")
    return float(np.polyfit(run.t[sel], f_n[sel], 1)[0])


NO_CONTACT = "no contact"  # instability()'s verdict for a run that never touched: not stable
UNSTABLE_LOSSES = 3       # contact losses after the impact: a sustained bounce or chatter
IMPACT_SETTLE = 0.3       # s after the first contact in which an impact may bounce
UNSTABLE_SWING = 0.5      # peak-to-peak of F over its mean in the final window: an oscillation
STABILITY_WINDOW = 1.0    # s


def instability(run: RunSeries, window=STABILITY_WINDOW) -> str:
    """'' if the contact is stable, else why not: diverged (non-finite or > 1e4 N), repeated
    contact losses from IMPACT_SETTLE s after the first contact on (at any force level: a contact
    loss is F returning to exactly 0; a tip that chatters and then floats off the wall lost it
    too), or a sustained force oscillation in the last ``window`` s (peak-to-peak above
    UNSTABLE_SWING of the mean). A run that never touched the wall gets NO_CONTACT: no evidence
    of stability (a gain that keeps the tip off the wall tells nothing of the contact loop), so
    it is never '' and every ``not instability(run)`` test counts it as not stable."""
    f_abs = np.linalg.norm(run.force, axis=1)
    if not (np.all(np.isfinite(run.force)) and np.all(np.isfinite(run.tip))) or \
            float(np.nanmax(f_abs)) > 1e4:
        return "diverged"
    contact = contact_mask(f_abs)
    if not contact.any():
        return NO_CONTACT
    after = run.t >= run.t[int(np.argmax(contact))] + IMPACT_SETTLE
    losses = int(np.count_nonzero(contact[after][:-1] & ~contact[after][1:]))
    if losses >= UNSTABLE_LOSSES:
        return f"{losses} contact losses after the impact"
    tail = run.t >= run.t[-1] - window
    f_n, _ = normal_force(run)
    mean = float(np.mean(f_n[tail]))
    swing = float(np.ptp(f_n[tail]))
    if mean > CONTACT_EPS and swing > UNSTABLE_SWING * mean:
        return f"the force swings {swing:.3g} N about {mean:.3g} N in the last {window:g} s"
    return ""


def _nan_if_empty(values, fn):
    return float(fn(values)) if len(values) else float("nan")


def compute_metrics(run: RunSeries) -> RunMetrics:
    t = run.t
    f_n, f_d = normal_force(run)
    f_abs = np.linalg.norm(run.force, axis=1)
    finite = np.all(np.isfinite(run.tip)) and np.all(np.isfinite(run.force))
    diverged = (not finite) or float(np.nanmax(f_abs)) > 1e4
    contact = contact_mask(np.nan_to_num(f_abs))
    set_point = has_force_set_point(run)
    if not contact.any():
        nan = float("nan")
        return RunMetrics(nan, nan, nan, nan, nan, nan, nan, nan, 0, _path_rmse(run),
                          float(np.nanmax(f_abs)), diverged, set_point, backoffs(run))
    first = int(np.argmax(contact))
    t_contact = t[first]
    # the contact window runs to the end of the run: the hold after the path still presses
    end = t[-1]
    window = (t >= t_contact) & (t <= end)
    error = f_n[window] - f_d[window]
    target = float(np.median(f_d[window]))
    peak = float(np.max(f_n[window]))
    overshoot = max(0.0, (peak - target) / target * 100.0) if target > 0 else float("nan")
    steady = window & (t >= end - STEADY_FRACTION * (end - t_contact))
    losses = int(np.count_nonzero(contact[first:-1] & ~contact[first + 1:]))
    corner = float("nan")
    if run.switch_time is not None:
        around = np.abs(t - run.switch_time) <= IMPACT_WINDOW
        corner = _nan_if_empty(f_abs[around], np.max)
    nan = float("nan")
    return RunMetrics(
        time_to_first_contact=float(t_contact),
        force_rmse=float(np.sqrt(np.mean(error ** 2))) if set_point else nan,
        overshoot_percent=float(overshoot) if set_point else nan,
        settling_time=(_settling_time(t[window], f_n[window], f_d[window], t_contact)
                       if set_point else nan),
        steady_state_mean=_nan_if_empty(f_n[steady], np.mean),
        steady_state_std=_nan_if_empty(f_n[steady], np.std),
        peak_impact_force=float(np.max(f_abs[(t >= t_contact) & (t <= t_contact + IMPACT_WINDOW)])),
        peak_corner_force=corner,
        contact_losses=losses,
        path_rmse=_path_rmse(run),
        max_force=float(np.nanmax(f_abs)),
        diverged=bool(diverged),
        force_set_point=set_point,
        backoffs=backoffs(run),
    )


def backoffs(run: RunSeries) -> int:
    """How often the controller's max_contact_force back-off fired in the run (0 if not told)."""
    return int((run.extra or {}).get("backoffs", 0))


def _settling_time(t, f_n, f_d, t_contact):
    """Time from first contact until F . n stays inside +-2 % of F_D to the end of the window."""
    outside = np.abs(f_n - f_d) > SETTLING_BAND * np.maximum(np.abs(f_d), 1e-9)
    if not len(t) or outside[-1]:
        return float("nan")
    last_out = np.nonzero(outside)[0]
    if not len(last_out):
        return 0.0
    return float(t[last_out[-1] + 1] - t_contact)


def _path_rmse(run: RunSeries):
    """Tangential tracking error during the path phase: the component along F_D is removed."""
    sel = (run.t >= run.path_start) & (run.t <= run.path_end)
    if not sel.any():
        return float("nan")
    error = run.tip[sel] - run.reference[sel]
    f_d = run.desired_force[sel]
    norm = np.linalg.norm(f_d, axis=1)
    n = np.where(norm[:, None] > 1e-9, f_d / np.where(norm > 1e-9, norm, 1.0)[:, None], 0.0)
    tangential = error - np.einsum("ij,ij->i", error, n)[:, None] * n
    return float(np.sqrt(np.mean(np.sum(tangential ** 2, axis=1))))
