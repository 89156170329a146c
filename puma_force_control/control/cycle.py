"""One control cycle, from a joint state and an F/T reading to the torque command (ROS-free).

What the force_controller node runs for every joint state it answers, without the ROS plumbing
(parameters, stamp matching, deferral, messages), so an in-process loop runs the very same code::

    cycle = ControlCycle(PumaModel(), "admittance", {"kp": 8e-4})   # + wn, zeta, error_mapping, ...
    tau = cycle.step(t, q, qd, ft_force, reference)   # ft_force: F/T force reading, sensor frame
    cycle.switch("hybrid")   # bumpless swap at the next step (starts from the last command)
    cycle.restart()          # next step starts afresh (law state, sensing, IK target); bumpless=True
                             # starts it from the last command instead (e.g. after a hold)
    cycle.force, cycle.modified_position, cycle.force_error, cycle.backing_off   # diagnostics

Each step: ``inner.observe(q, qd)`` -> tool centre-of-mass acceleration -> F
(``force_sensing.ToolCompensation``; weight only if ``tool_inertia_compensation`` is false) ->
tare (``force_sensing.ForceTare``: the zero offset, sensor frame, subtracted after the
compensation; ``tare()`` sets it from the last readings at rest, ``tare_at_start`` from the run's
first ones) -> ``Measurement`` -> the law. ``hold`` takes the F/T reading too (optional), so a
held arm at rest can be tared. Before the law:

* restart / switch: the first step, a step after ``restart()`` or a detected discontinuity resets
  the law (``torque=None``: fresh state); a switch, or a restart with ``bumpless=True``, resets the
  new law with the last command, so the first command reproduces it.
* discontinuity (e.g. a simulator reset, which moves the clock by just one step, so a time gap
  never shows it): time does not advance, or some joint moved more than its velocity explains,
  ``|wrap(q_k - q_k-1)| > max|qd| dt 10 + 1e-3`` rad; also a sim-time gap above ``stale_timeout``.
  The cycle restarts afresh and logs a warning (once per event). After a gap (a controller
  starved in real time, while the simulator's watchdog held the arm and the reference moved on)
  the restarted law is blended in over ``RESUME_TIME`` from a hold at the joint angles where the
  gap ended: its full command at once would jerk the arm after the reference.
* desired force: |F_D| above ``max_contact_force`` is clamped to it (same direction), with a
  warning when the clamp starts and a line when it ends; the laws see the clamped F_D.
* over-force: |F| > ``max_contact_force``: the inner loop aims ``BACKOFF_DISTANCE`` behind the tip
  along F (and at X_D across it), until |F| drops below ``OVERFORCE_RELEASE`` times the limit;
  then the law resumes, reset bumplessly from the last command, and its command is blended in
  over ``RESUME_TIME`` from the hold at the depth where the back-off ended (a law whose own
  target lies deep in the surface, e.g. a stateless one, would otherwise press straight back
  through the limit). ``max_contact_force`` is also each law's ``force_limit`` (anti-windup).
* non-finite output: a torque with a NaN or inf (an absurd but finite joint state can overflow
  the model, e.g. qd = 1e200) is never returned: the gravity hold G(q) goes out instead, the law
  restarts afresh at the next step and a throttled error says why; ``non_finite_outputs`` counts
  these cycles. ``hold`` is checked the same way.

``hold(t, q, qd, q_hold=None)`` is the node's hold command on stale inputs (gravity compensation and
PD to the joint angles where the hold began); the step after a hold restarts bumplessly.
"""
import logging
import math
from dataclasses import replace

import numpy as np

from puma_force_control.control.base import JointSpaceInnerLoop, Measurement, wrap_angles
from puma_force_control.force_sensing import ForceTare, ToolCompensation
from puma_force_control.reporting import Reporter

BACKOFF_DISTANCE = 0.005
OVERFORCE_RELEASE = 0.9
RESUME_TIME = 0.5  # s: after a back-off, the law's command is blended in over this time
# a joint step above max|qd| dt JUMP_FACTOR + JUMP_SLACK (rad) is a discontinuity
JUMP_FACTOR = 10.0
JUMP_SLACK = 1e-3


class ControlCycle:
    """The control cycle of one arm; see the module docstring.

    ``algorithm``: a name of ``control.ALGORITHMS``; ``gains``: that law's gains; ``law_gains``:
    {law name: gains} for the others (all seven laws exist, so a switch keeps their tuning).
    ``tip_offset``: the tip in the sensor frame (default: the robot model's).
    ``ft_lowpass_hz``: the cut-off of the F/T sensor's own low-pass (0: none), which the tool
    compensation then applies to its model term too (force_sensing).
    ``logger``: anything with info/warning/error (an rclpy logger, a logging.Logger).
    """

    def __init__(self, model, algorithm="admittance", gains=None, *, law_gains=None, wn=50.0,
                 zeta=0.8, error_mapping="ik", tool_inertia_compensation=True,
                 max_contact_force=100.0, stale_timeout=math.inf, tip_offset=None,
                 ft_lowpass_hz=0.0, tare_samples=50, tare_max_force=10.0, tare_max_speed=0.01,
                 tare_at_start=False, logger=None):
        from puma_force_control.control import ALGORITHMS  # the package imports this module
        if algorithm not in ALGORITHMS:
            raise ValueError(f"unknown algorithm {algorithm!r}: one of {', '.join(ALGORITHMS)}")
        self.model = model
        self.inner = JointSpaceInnerLoop(model, wn, zeta, error_mapping)
        law_gains = dict(law_gains or {})
        if gains:
            law_gains[algorithm] = {**law_gains.get(algorithm, {}), **gains}
        self.laws = {name: cls(self.inner, **law_gains.get(name, {}))
                     for name, cls in ALGORITHMS.items()}
        self.law = self.laws[algorithm]
        self._requested = self.law
        if tip_offset is None:
            tip_offset = model.tip_offset
        self.sensing = ToolCompensation(model, tip_offset, ft_lowpass_hz)
        self.zero = ForceTare(tare_samples, tare_max_force, tare_max_speed, tare_at_start)
        self.tool_inertia_compensation = bool(tool_inertia_compensation)
        self.max_contact_force = max_contact_force
        self.stale_timeout = float(stale_timeout)
        self.log = logger or logging.getLogger(__name__)
        self._report = Reporter(self.log)
        self.non_finite_outputs = 0
        # diagnostics of the last step
        self.force = np.zeros(3)
        self.modified_position = np.zeros(3)
        self.force_error = np.zeros(3)
        self.backing_off = False
        self.backoffs = 0          # over-force back-offs begun (a run's fact: the reports flag it)
        self.force_clamped = False
        self._resume = None        # (t, hold) of a blend-in: after a back-off or a gap
        self._gap = False          # the discontinuity found was a gap in time
        self.last_torque = None
        self.restarts = 0          # restarts caused by discontinuities and gaps
        self._started = False
        self._restart = None       # None, "fresh" or "bumpless": what the next step does
        self._last = None          # (t, q, qd) of the previous step or hold
        self._hold_q = None

    # -- control ---------------------------------------------------------------------------------
    @property
    def max_contact_force(self) -> float:
        """|F| above which the tool backs off, and the bound of |F_D| (N)."""
        return self._max_contact_force

    @max_contact_force.setter
    def max_contact_force(self, value):
        self._max_contact_force = float(value)
        for law in self.laws.values():
            law.force_limit = self._max_contact_force

    @property
    def algorithm(self) -> str:
        """The active law's name (a requested switch takes effect at the next step)."""
        return self.law.name

    def switch(self, algorithm):
        """Swap to ``algorithm`` at the next step, bumplessly (from the last command)."""
        if algorithm not in self.laws:
            raise ValueError(f"unknown algorithm {algorithm!r}: one of {', '.join(self.laws)}")
        self._requested = self.laws[algorithm]

    def restart(self, bumpless=False):
        """Start the law over at the next step: fresh (``bumpless`` false: law state, sensing
        and the inner loop's last IK target forgotten) or from the last command."""
        if bumpless and self._started and self._restart != "fresh":
            self._restart = "bumpless"
        else:
            self._restart = "fresh"

    def step(self, t, q, qd, ft_force, reference, dt=None) -> np.ndarray:
        """tau (dof,) for the state (t, q, qd), the F/T force reading ``ft_force`` (sensor frame)
        and ``reference`` (control.Reference at t). ``dt`` defaults to t minus the last step's t
        (0 on the first step and after a fresh restart)."""
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        self._check_continuity(t, q, qd)
        reference = self._limit_desired_force(t, reference)
        restart = self._restart if self._started else "fresh"
        if restart == "fresh":
            self.sensing.reset()
            self.inner._last_target = None  # noqa: SLF001 (no public reset on the inner loop)
            dt = 0.0 if dt is None else dt
        elif dt is None:
            dt = t - self._last[0]
        self._last = (t, q, qd)
        state = self.inner.observe(q, qd)
        acceleration = self.sensing.com_acceleration(t, state.rotation, state.jacobian @ qd)
        force = self.sensing(state.rotation, ft_force,
                             acceleration if self.tool_inertia_compensation else None, dt)
        force = self.zero.observe(state.rotation, force, qd)
        self.zero.pressing = bool(np.any(reference.force))
        self.force = force
        measurement = Measurement(t, q, qd, force)
        if restart or self._requested is not self.law:
            if self._requested is not self.law:
                self.log.info(f"switching {self.law.name} -> {self._requested.name} at t={t:.3f} s")
                self.law = self._requested
            self.law.reset(measurement, reference,
                           None if restart == "fresh" else self.last_torque)
            self._started, self._restart, self._hold_q = True, None, None
            if restart == "fresh":
                self.backing_off, self._resume = False, None
                if self._gap:
                    self._resume = (t, ("joints", q.copy()))
            self._gap = False
        torque = self._finite(t, q, qd, self._backoff_or_step(t, state, measurement, reference,
                                                              force, dt))
        self.last_torque = torque
        return torque

    def hold(self, t, q, qd, q_hold=None, ft_force=None) -> np.ndarray:
        """Gravity compensation and PD to ``q_hold`` (default: where the hold began) for the state
        at t; the next step restarts the law bumplessly from this command (afresh if the states
        were discontinuous). ``ft_force`` (the F/T reading, if there is one) feeds the tare and
        ``force`` (weight compensated only: a held arm is at rest or nearly)."""
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        self._check_continuity(t, q, qd)
        if ft_force is not None:
            rotation = self.inner.observe(q, qd).rotation
            dt = t - self._last[0] if self._last is not None and t > self._last[0] else 0.0
            self.force = self.zero.observe(rotation, self.sensing(rotation, ft_force, None, dt), qd)
            self.zero.pressing = False
        if self._restart == "fresh":
            self._hold_q = None
        if q_hold is not None:
            self._hold_q = np.array(q_hold, float)
        elif self._hold_q is None:
            self._hold_q = q.copy()
        torque = self.inner.hold_torque(self.inner.observe(q, qd), self._hold_q)
        self.restart(bumpless=True)
        torque = self._finite(t, q, qd, torque)
        self._last = (t, q, qd)
        self.last_torque = torque
        return torque

    def tare(self):
        """(success, message): zero the compensated reading now (ForceTare.tare: from the last
        readings at rest; refused, with the reason, while in contact, moving or pressing)."""
        return self.zero.tare()

    # -- internals -------------------------------------------------------------------------------
    def _finite(self, t, q, qd, torque):
        """``torque`` if every value is finite, else the gravity hold (see the module docstring)."""
        if np.isfinite(torque).all():
            return torque
        self.non_finite_outputs += 1
        fallback = self.model.gravity_torque(q)
        if not np.isfinite(fallback).all():
            fallback = np.zeros(len(q))
        magnitude = math.hypot(*self.force)
        self._report.error(
            "non-finite", f"non-finite torque from {self.law.name} at t={t:.3f} s (max |qd| "
            f"{float(np.max(np.abs(qd))):.3g} rad/s, |F| {magnitude:.3g} N): sending the gravity "
            f"hold instead, restarting the law ({self.non_finite_outputs} such cycles so far)")
        self._restart = "fresh"
        return fallback

    def _limit_desired_force(self, t, reference):
        """``reference`` with |F_D| clamped to max_contact_force (a copy; the same one if not)."""
        desired = reference.force
        magnitude = math.hypot(*desired)  # no overflow, whatever the finite values
        if magnitude <= self.max_contact_force:
            if self.force_clamped:
                self.force_clamped = False
                self.log.info(f"desired force {magnitude:.1f} N within max_contact_force again "
                              f"at t={t:.3f} s")
            return reference
        if not self.force_clamped:
            self.force_clamped = True
            self.log.warning(f"desired force {magnitude:.4g} N exceeds max_contact_force "
                             f"{self.max_contact_force} N at t={t:.3f} s: clamped to it")
        return replace(reference, force=desired * (self.max_contact_force / magnitude))

    def _check_continuity(self, t, q, qd):
        if self._last is None or not self._started or self._restart == "fresh":
            return
        t_last, q_last, qd_last = self._last
        dt = t - t_last
        reason = None
        if not dt > 0.0:
            reason = f"time did not advance ({t_last:.6f} s -> {t:.6f} s)"
        elif dt > self.stale_timeout:
            reason = f"a {dt:.3f} s gap in the joint states"
            self._gap = True
        else:
            speed = max(float(np.max(np.abs(qd))), float(np.max(np.abs(qd_last))))
            jump = float(np.max(np.abs(wrap_angles(q - q_last))))
            if jump > speed * dt * JUMP_FACTOR + JUMP_SLACK:
                reason = f"the joints jumped {jump:.4f} rad in {dt * 1e3:.3f} ms"
        if reason:
            self.restarts += 1
            self.log.warning(f"discontinuity at t={t:.3f} s: {reason} (simulator reset?); "
                             f"restarting {self._requested.name} from the current state")
            self._restart = "fresh"

    def _backoff_or_step(self, t, state, measurement, reference, force, dt):
        magnitude = math.sqrt(float(force @ force))
        limit = self.max_contact_force * (OVERFORCE_RELEASE if self.backing_off else 1.0)
        if magnitude > limit:
            if not self.backing_off:
                self.backoffs += 1
                self.log.error(
                    f"contact force {magnitude:.1f} N exceeds max_contact_force "
                    f"{self.max_contact_force} N at t={t:.3f} s: backing off")
            self.backing_off = True
            self._resume = None
            direction = force / magnitude
            # BACKOFF_DISTANCE behind the tip along F, X_D across it
            depth = float(direction @ (state.position - reference.position)) - BACKOFF_DISTANCE
            retreat = reference.position + depth * direction
            self.modified_position = retreat
            self.force_error = np.zeros(3)
            return self.inner.torque(state, retreat, reference.rotation)
        if self.backing_off:
            self.backing_off = False
            self.log.warning(f"contact force back to {magnitude:.1f} N: resuming {self.law.name} "
                             f"over {RESUME_TIME} s")
            self.law.reset(measurement, reference, self.last_torque)
            direction = force / magnitude if magnitude > 0.0 else np.zeros(3)
            depth = float(direction @ (state.position - reference.position)) - BACKOFF_DISTANCE
            self._resume = (t, ("depth", (direction, depth)))
        self.law.set_point_clamped = self.force_clamped
        torque = self.law.step(measurement, reference, dt, state)
        self.modified_position = self.law.modified_position
        self.force_error = self.law.force_error
        if self._resume is not None:
            torque = self._resuming(t, state, reference, torque)
        return torque

    def _resuming(self, t, state, reference, torque):
        """The law's command blended in over RESUME_TIME from a hold: after a back-off, at the
        depth (along F) where it ended, following X_D across F; after a gap, at the joint
        angles where it ended."""
        since, (kind, where) = self._resume
        share = (t - since) / RESUME_TIME
        if share >= 1.0:
            self._resume = None
            return torque
        if kind == "depth":
            direction, depth = where
            hold = reference.position + depth * direction
            held = self.inner.torque(state, hold, reference.rotation)
            self.modified_position = hold + share * (self.modified_position - hold)
        else:
            held = self.inner.hold_torque(state, where)
        return held + share * (torque - held)
