"""Adaptive admittance control: the PID admittance of 3.3 with gains scheduled on an online
estimate of the contact stiffness (the thesis' future work, chapters 3 and 6: preset gains "could
fail and may cause destabilization" when k_E changes, "which can be stabilized by applying an
adaptive algorithm").

Indirect adaptive control by certainty equivalence (Astrom and Wittenmark, "Adaptive Control",
2nd ed., 1995, chapter 3: estimate the plant, design for the estimate). The plant of the
admittance loop is the contact: with the stiff inner position loop, F = k (X_c - x_E) at low
frequency (k = k_SE of eq. 4.16). With X_f = k_p E + k_i int E dt (3.10-3.12) the force loop is

    F / F_D = k (k_p s + k_i) / ((1 + k k_p) s + k k_i)

one pole at w_c = k k_i / (1 + k k_p): fixed gains make the force bandwidth (and, with the
sampling and the inner loop, the stability margin) proportional to the wall's stiffness. Holding
the loop gain G = k k_p and the bandwidth w_c instead:

    k_p = G / k^,    k_i = w_c (1 + G) / k^,    k_d = G_d / k^

with k^ from ContactStiffnessEstimator (recursive least squares with forgetting on the force
against the tip's penetration). The defaults give the thesis' gains on the thesis' wall
(k_p = 0.0008, k_i = 0.01 at k_SE = 4975 N/m: G = 3.98, w_c = 10 rad/s), so on that wall both
laws behave alike; the estimate starts at the thesis' k_SE. Everything else (the PID, the
integrator in metres so that a gain change does not step X_c, anti-windup, the bumpless switch)
is AdmittanceControl's.
"""
import numpy as np

from puma_force_control import geometry
from puma_force_control.control.admittance import AdmittanceControl
from puma_force_control.control.base import ADDED, Gain
from puma_force_control.control.stiffness_estimation import ContactStiffnessEstimator

_NOMINAL = "the thesis' admittance gains (k_p = 0.0008, k_i = 0.01, fig. 5.42) on its wall"
_ESTIMATOR = ("initial_stiffness", "forgetting", "contact_force", "contact_cycles",
              "min_stiffness", "max_stiffness")


class AdaptiveAdmittanceControl(AdmittanceControl):
    name = "adaptive_admittance"
    ORIGIN = ADDED   # the thesis' future work
    GAINS = {
        "loop_gain": Gain(0.0008 * geometry.CONTACT_STIFFNESS, "force loop gain G = k k_p (1)",
                          0.0, 1000.0, note=_NOMINAL),
        "bandwidth": Gain(0.01 * geometry.CONTACT_STIFFNESS
                          / (1.0 + 0.0008 * geometry.CONTACT_STIFFNESS),
                          "force loop bandwidth w_c = k k_i / (1 + k k_p) (rad/s)", 0.0, 1000.0,
                          note=_NOMINAL),
        "derivative_gain": Gain(0.0, "G_d = k k_d (s)", 0.0, 10.0,
                                note="like admittance's k_d: none on the planar surface"),
        "initial_stiffness": Gain(geometry.CONTACT_STIFFNESS,
                                  "the estimate's start, k_SE (N/m)", 1.0, 1.0e9,
                                  note="the thesis' k_SE (eq. 4.16, k_S = 5000, k_E = 1e6 N/m)"),
        "forgetting": Gain(0.995, "RLS forgetting factor per control cycle (1)", 0.5, 1.0,
                           note="a memory of 200 cycles (0.2 s at the thesis setup's 1 ms; "
                           "chosen as 0.4 s at 2 ms, kept)"),
        "contact_force": Gain(3.0, "the estimator learns only above this force (N)", 0.0, 1000.0,
                              note="a fifth of F_D: off the surface the spring law does not "
                              "hold, and a fast arm's F/T reading carries newtons of "
                              "tool-compensation error"),
        "contact_cycles": Gain(10.0, "... and only after this many control cycles in contact",
                               1.0, 1e6, note="10 ms at 1 ms (chosen as 20 ms at 2 ms, kept): "
                               "an impact's first samples are not the spring"),
        "min_stiffness": Gain(50.0, "lower clamp of the estimate (N/m)", 1.0, 1.0e9,
                              note="bounds k_p = G / k^ on a barely touched surface"),
        "max_stiffness": Gain(1.0e6, "upper clamp of the estimate (N/m)", 1.0, 1.0e9,
                              note="the thesis' stiffest wall, k_E = 1e6 N/m"),
    }

    @staticmethod
    def check_combination(gains):
        if gains["min_stiffness"] > gains["max_stiffness"]:
            return "min_stiffness must not exceed max_stiffness"
        return None

    @property
    def estimated_stiffness(self) -> float:
        return self.estimator.stiffness

    def _configure(self):
        settings = {key: self.gains[key] for key in _ESTIMATOR}
        if not hasattr(self, "estimator"):
            self.estimator = ContactStiffnessEstimator(**settings)
        else:  # live tuning keeps what was learnt
            for key, value in settings.items():
                setattr(self.estimator, key, value)
        self._schedule()

    def _schedule(self):
        k = self.estimator.stiffness
        g = self.gains
        self._kp = np.full(3, g["loop_gain"] / k)
        self._ki = np.full(3, g["bandwidth"] * (1.0 + g["loop_gain"]) / k)
        self._kd = np.full(3, g["derivative_gain"] / k)

    def _reset(self, state, measurement, reference, torque):
        if torque is None:  # a fresh start forgets; a bumpless switch back keeps the estimate
            self.estimator.reset()
            self._schedule()
        super()._reset(state, measurement, reference, torque)

    def _step(self, state, measurement, reference, dt):
        magnitude = float(np.linalg.norm(reference.force))
        if magnitude > 0.0:
            self.estimator.update(state.position, measurement.force, reference.force / magnitude)
            self._schedule()
        return super()._step(state, measurement, reference, dt)
