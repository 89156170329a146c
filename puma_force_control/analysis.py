"""Metrics of one run from its time series (ROS-free): what the experiment report tabulates.

A run is sampled on one time base: tip position, contact force F (the force the tool applies to the
environment, world), reference tip position and desired force F_D. The force-controlled direction
at each sample is F_D / |F_D|; the contact force "along the normal" is F . n.
"""
from dataclasses import asdict, dataclass, field

import numpy as np

CONTACT_ON = 0.5         # N: |F| above this is contact
CONTACT_OFF = 0.1        # N: below this (after contact) the contact is lost (hysteresis)
SETTLING_BAND = 0.02     # +-2 % of F_D
IMPACT_WINDOW = 0.2      # s after first contact (and around the corner) for the peak force
STEADY_FRACTION = 0.25   # the last quarter of the contact window (to the run's end) is "steady"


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

    def as_dict(self):
        return asdict(self)


def normal_force(run: RunSeries):
    """F along the desired force direction, and |F_D| (both (N,))."""
    magnitude = np.linalg.norm(run.desired_force, axis=1)
    safe = np.where(magnitude > 1e-9, magnitude, 1.0)
    n = run.desired_force / safe[:, None]
    return np.einsum("ij,ij->i", run.force, n), magnitude


def contact_mask(force_magnitude):
    """Contact with hysteresis: on above CONTACT_ON, off below CONTACT_OFF."""
    mask = np.zeros(len(force_magnitude), bool)
    state = False
    for i, f in enumerate(force_magnitude):
        state = f > CONTACT_ON if not state else f > CONTACT_OFF
        mask[i] = state
    return mask


def _nan_if_empty(values, fn):
    return float(fn(values)) if len(values) else float("nan")


def compute_metrics(run: RunSeries) -> RunMetrics:
    t = run.t
    f_n, f_d = normal_force(run)
    f_abs = np.linalg.norm(run.force, axis=1)
    finite = np.all(np.isfinite(run.tip)) and np.all(np.isfinite(run.force))
    diverged = (not finite) or float(np.nanmax(f_abs)) > 1e4
    contact = contact_mask(np.nan_to_num(f_abs))
    if not contact.any():
        nan = float("nan")
        return RunMetrics(nan, nan, nan, nan, nan, nan, nan, nan, 0, _path_rmse(run),
                          float(np.nanmax(f_abs)), diverged)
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
    return RunMetrics(
        time_to_first_contact=float(t_contact),
        force_rmse=float(np.sqrt(np.mean(error ** 2))),
        overshoot_percent=float(overshoot),
        settling_time=_settling_time(t[window], f_n[window], f_d[window], t_contact),
        steady_state_mean=_nan_if_empty(f_n[steady], np.mean),
        steady_state_std=_nan_if_empty(f_n[steady], np.std),
        peak_impact_force=float(np.max(f_abs[(t >= t_contact) & (t <= t_contact + IMPACT_WINDOW)])),
        peak_corner_force=corner,
        contact_losses=losses,
        path_rmse=_path_rmse(run),
        max_force=float(np.nanmax(f_abs)),
        diverged=bool(diverged),
    )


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
