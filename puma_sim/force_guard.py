"""The simulator's own bound on the contact force (ROS-free): hold and back off along the surface
normal when commands go stale or the force nears the bound.

A real arm's safety layer does not trust a controller that fell behind. ``ForceGuard`` takes over
from the commands when

* the commands are stale (no fresh one for ``command_timeout`` s of sim time, the node's
  watchdog), or
* the predicted force reaches ``ENGAGE`` x ``bound``: the larger of |F| (F: SimState.contact_force,
  the tool on the environment) and the contact force at the tip's position one ``horizon``
  ahead at its present velocity, x + v h, h = T + 1 / (2 ZETA WN): the control period T for
  which a torque chosen now acts, then the time constant of the hold's damping. A force checked
  only where the tip is let a tip arriving at metres per second overrun the bound by one braking
  distance's penetration (240 N for a 200 N bound at 2.2 m/s, 345 N at 4.2 m/s); the look-ahead
  holds it before it gets there, in contact or just before it. A longer look-ahead (the braking
  distance v^2 / 2a of clamped torques added) would hold normal runs too: every law of the
  thesis' tasks lunges toward the path's start at 4 m/s 10 cm from the wall and brakes by itself
  (peak 16-35 N). What it does not bound: torques clamped at their limits from the start (218 N
  in-process for a 10 kN push from the start pose; 1 of 25 real-time runs under two busy
  processes, 219.8 N), and a wrist spun up by them (the tip at 10-40 m/s),

and commands the joint hold of the watchdog, tau = G(q) + K (q_w - q) - D qd (K, D the
controller's inner-loop gains, eq. 5.7), with the held angles q_w moved back along the surface
normal (-F/|F|) by the penetration in excess of ``TARGET`` x ``bound``, from where the arm is:
q_w = q + J_v^+ dx, dx = (|F| - TARGET bound) / k_c (k_c the contact's series stiffness, J_v the
tool tip's linear Jacobian at q), at most ``MAX_STEP`` m, recomputed each step (no build-up).
Below the target it only holds (a tool pressing a wall stays on it, as the watchdog always did).
It hands back to the commands once they are fresh and the predicted force is at most ``TARGET``
x ``bound``.

``peak`` is the largest |F| seen, ``exceeded`` whether it passed the bound (the node reports it,
the launcher ends such a run non-zero).
"""
import math

import numpy as np

from puma_sim.world import contact_force_tuple

ENGAGE = 0.9      # of the bound: the guard takes over (so that the force stays below the bound)
TARGET = 0.8      # of the bound: where the back-off brings the force, and where it hands back
MAX_STEP = 0.002  # m per step: the held tip moves back at most this much (2 m/s at 1 kHz)
WN = 50.0         # rad/s: the hold's joint PD, the controller's inner loop (eq. 5.7)
ZETA = 0.8


class ForceGuard:
    def __init__(self, model, bound: float, contact, surfaces=(), period: float = 0.001):
        """``contact``: the world's ContactParameters, ``surfaces`` its surfaces (the look-ahead's
        contact model), ``period``: the control period T (s)."""
        self.model = model
        self.bound = float(bound)          # N; 0 or less: no bound (only the stale hold)
        self.contact = contact
        self.surfaces = tuple(surfaces)
        self.stiffness = contact.stiffness
        self.horizon = float(period) + 1.0 / (2.0 * ZETA * WN)   # s, at low speed
        self.holding = None                # q_w while the guard holds, else None
        self.reason = ""                   # "stale" or "force" while holding
        self.peak = 0.0
        self.exceeded_steps = 0            # steps with |F| above the bound
        self.engagements = 0

    @property
    def exceeded(self) -> bool:
        return self.exceeded_steps > 0

    def torque(self, state, command, stale: bool):
        """The torque for the next step from ``state`` (SimState): ``command`` (the held command)
        when the guard does not hold, else its hold with back-off."""
        force = state.contact_force
        fx, fy, fz = float(force[0]), float(force[1]), float(force[2])
        magnitude = math.sqrt(fx * fx + fy * fy + fz * fz)   # scalar math: every step
        self.peak = max(self.peak, magnitude)
        if self.bound > 0.0 and magnitude > self.bound:
            self.exceeded_steps += 1
        predicted = max(magnitude, self._ahead(state))
        over = self.bound > 0.0 and predicted >= ENGAGE * self.bound
        if self.holding is None:
            if not (stale or over):
                return command
            self.holding = np.array(state.q, float)
            self.engagements += 1
        elif not stale and (self.bound <= 0.0 or predicted <= TARGET * self.bound):
            self.holding, self.reason = None, ""
            return command
        self.reason = "force" if over else ("stale" if stale else self.reason)
        q, qd = np.asarray(state.q, float), np.asarray(state.qd, float)
        if self.bound > 0.0 and magnitude > TARGET * self.bound:
            self._back_off(q, np.array([fx, fy, fz]), magnitude)
        m = self.model.mass_matrix_diagonal(q)
        return (self.model.gravity_torque(q) + WN ** 2 * m * (self.holding - q)
                - 2.0 * ZETA * WN * m * qd)

    def _ahead(self, state) -> float:
        """|F| at x + v h (0 without a bound: nothing to predict)."""
        if self.bound <= 0.0 or not self.surfaces:
            return 0.0
        x, v, h = state.tip_position, state.tip_velocity, self.horizon
        ahead = (float(x[0] + v[0] * h), float(x[1] + v[1] * h), float(x[2] + v[2] * h))
        fx, fy, fz = contact_force_tuple(self.surfaces, self.contact, ahead, v.tolist())
        return math.sqrt(fx * fx + fy * fy + fz * fz)

    def _back_off(self, q, force, magnitude):
        """q_w: where the tip is, moved back along the normal by the excess penetration."""
        excess = (magnitude - TARGET * self.bound) / self.stiffness
        step = min(excess, MAX_STEP) * (-force / magnitude)
        J = np.asarray(self.model.jacobian(q))[:3]
        self.holding = q + np.linalg.pinv(J) @ step
