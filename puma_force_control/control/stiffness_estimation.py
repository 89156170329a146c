"""Online estimate of the contact stiffness the arm feels (ROS-free).

Along the direction n of the desired force, the contact behaves as a spring (eq. 4.16: the sensor
k_S in series with the environment k_E, k_SE = k_S k_E / (k_S + k_E)):

    f = n.F = k (n.p - x_0) + b    (x_0: n.p at the first contact sample, so that the regressor
                                    is well conditioned; b: the force there, unknown like x_E)

Recursive least squares with exponential forgetting (Ljung and Soderstrom, "Theory and Practice
of Recursive Identification", 1983, section 2.6; applied to contact stiffness by Erickson, Weber
and Sharf, "Contact stiffness and damping estimation for robotic systems", IJRR 22(1), 2003)
estimates theta = (k, b) from the measured tip position and force, in contact only: f above
``contact_force`` for ``contact_cycles`` samples in a row (off the surface the spring law does
not hold, and the F/T reading of a fast-moving arm carries a few newtons of tool-compensation
error: learnt as contact, that reads as a very soft wall).

A pressing arm at rest excites nothing; plain forgetting then lets the covariance grow without
bound and one noisy sample throws the estimate (estimator windup). Two guards, both standard:
the covariance trace is bounded (``max_covariance``), and a sample updates only when the tip
moved along n by ``min_motion`` since the last update. The estimate is clamped to
[min_stiffness, max_stiffness]; on a change of n (the discontinuous task's second plane) the
covariance restarts, the stiffness estimate is kept as the prior.
"""
import numpy as np

_PRIOR_OFFSET_VARIANCE = 100.0   # N^2: b is the first contact force, known to ~10 N


class ContactStiffnessEstimator:
    """RLS estimate of the contact stiffness k along the desired-force direction."""

    def __init__(self, initial_stiffness, forgetting=0.995, contact_force=3.0, contact_cycles=10,
                 min_stiffness=50.0, max_stiffness=1.0e6, min_motion=2.0e-5,
                 max_covariance=1.0e12):
        self.initial_stiffness = float(initial_stiffness)
        self.forgetting = float(forgetting)
        self.contact_force = float(contact_force)
        self.contact_cycles = int(contact_cycles)
        self.min_stiffness = float(min_stiffness)
        self.max_stiffness = float(max_stiffness)
        self.min_motion = float(min_motion)
        self.max_covariance = float(max_covariance)
        self.reset()

    def reset(self, stiffness=None):
        """Forget the samples; start from ``stiffness`` (default: the initial one)."""
        self.stiffness = self.initial_stiffness if stiffness is None else float(stiffness)
        self._theta = np.array([self.stiffness, 0.0])
        # RLS weighs samples by a unit force-noise variance (N^2): the prior on k has one prior
        # value of spread, a few millimetres of travel outweigh it
        self._covariance = np.diag([self.stiffness ** 2, _PRIOR_OFFSET_VARIANCE])
        self._direction = None
        self._origin = None              # x_0
        self._last_position = None
        self._in_contact = 0             # samples in a row above contact_force
        self.updates = 0

    def update(self, position, force, direction) -> float:
        """One sample (tip position and measured force in world, n the unit desired-force
        direction); returns the stiffness estimate (N/m)."""
        n = np.asarray(direction, float)
        if self._direction is None or float(n @ self._direction) < 0.99:
            self.reset(self.stiffness)   # a new surface: keep k as the prior, forget the rest
            self._direction = n
        x, f = float(n @ position), float(n @ force)
        if f < self.contact_force:
            self._last_position = None   # off the surface: the spring law does not hold
            self._in_contact = 0
            return self.stiffness
        self._in_contact += 1
        if self._in_contact < self.contact_cycles:
            return self.stiffness
        if self._origin is None:
            self._origin, self._theta[1] = x, f
        if self._last_position is not None and abs(x - self._last_position) < self.min_motion:
            return self.stiffness
        self._last_position = x
        phi = np.array([x - self._origin, 1.0])
        P = self._covariance
        Pphi = P @ phi
        gain = Pphi / (self.forgetting + phi @ Pphi)
        self._theta = self._theta + gain * (f - phi @ self._theta)
        P = (P - np.outer(gain, Pphi)) / self.forgetting
        trace = np.trace(P)
        if trace > self.max_covariance:
            P *= self.max_covariance / trace
        self._covariance = 0.5 * (P + P.T)
        self.updates += 1
        self.stiffness = float(np.clip(self._theta[0], self.min_stiffness, self.max_stiffness))
        return self.stiffness
