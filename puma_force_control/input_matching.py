"""Which inputs answer a joint state, and when (ROS-free; force_controller feeds it messages).

Each joint state is answered exactly once, from the inputs stamped for its time: the F/T sample
with the same stamp and the reference the ReferenceBuffer has for that time. The rules, each a
branch of ``decide`` / ``watchdog``:

* both there: answer (``ANSWER``);
* one missing: wait for it, at most ``wait_timeout`` s of the injected clock (wall time: in
  lockstep, sim time stands still while an answer waits); then answer with the hold command
  (``HOLD``) and treat that input as stale: until it delivers again, joint states lacking it are
  held at once, so a lockstep simulator never waits in vain;
* a newer joint state arriving while one waits (only in real time: a lockstep simulator sends
  the next state only after the answer) shows that the inputs lag: the newest state is answered
  at once (``LATE``) with the newest F/T sample up to its stamp and the reference held at its
  last sample; the hold if an input never came at all;
* a state whose stamp was answered already (a lockstep simulator publishes it again when its
  answer is missing) gets the same answer again (``REPEAT``), the law not run twice;
* ``ft_max_age``: a state whose own F/T sample is late may take the newest earlier one at most
  this old (real time).

The data of a lockstep run therefore never depend on message timing.
"""
import math
import time
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from puma_force_control.reference_buffer import ReferenceBuffer

ANSWER, HOLD, LATE, REPEAT = "answer", "hold", "late", "repeat"
FT, REFERENCE = "F/T sample", "reference"
SILENCE_REPORT = 2.0   # s without a joint state before saying so
FT_KEEP = 1000         # F/T samples kept while no joint state asks for them (the newest 100 stay)


@dataclass
class Decision:
    """What to send for the joint state of ``t_ns``: the law's answer from ``ft`` (a sensor-frame
    force; for LATE with the reference held at its last sample; for HOLD the state's own sample
    if it came, else None), the hold, or the previous
    answer again (``command``). ``message``: what to log (a warning for HOLD and LATE)."""

    kind: str
    t_ns: int
    q: np.ndarray = None
    qd: np.ndarray = None
    ft: tuple = None
    command: list = None
    message: str = ""


class InputMatcher:
    def __init__(self, buffer: ReferenceBuffer, wait_timeout=0.5, ft_max_age=0.0,
                 clock: Callable[[], float] = time.monotonic):
        self.buffer = buffer
        self.wait_timeout = float(wait_timeout)
        self.ft_max_age = ft_max_age
        self._clock = clock
        self._pending = None          # (t_ns, q, qd): the latest unanswered joint state
        self._pending_since = None    # clock time the oldest unanswered joint state arrived
        self._superseded = False      # a newer joint state came while one waited
        self._answered = None         # (t_ns, command) of the last answer
        self._ft = {}                 # stamp (ns) -> force (sensor frame)
        self.stale = set()            # inputs that timed out and have not delivered since
        self._last_state = None       # clock time of the last joint state
        self._silence_reported = False

    @property
    def ft_max_age(self) -> float:
        return self._ft_max_age_ns * 1e-9

    @ft_max_age.setter
    def ft_max_age(self, seconds):
        self._ft_max_age_ns = round(float(seconds) * 1e9)

    @property
    def pending(self) -> bool:
        return self._pending is not None

    # -- inputs ----------------------------------------------------------------------------------
    def add_ft(self, stamp_ns: int, force):
        self._ft[stamp_ns] = force
        if len(self._ft) > FT_KEEP:   # nobody asked for these (no joint states): keep the newest
            for key in sorted(self._ft)[:-100]:
                del self._ft[key]
        self.stale.discard(FT)

    def reference_arrived(self):
        """Call after adding to the buffer."""
        self.stale.discard(REFERENCE)

    def add_joint_state(self, t_ns: int, q, qd) -> Optional[Decision]:
        """A joint state; a REPEAT decision if its stamp was answered already."""
        now = self._clock()
        self._last_state = now
        self._silence_reported = False
        if self._answered is not None and t_ns == self._answered[0]:
            return Decision(REPEAT, t_ns, command=self._answered[1],
                            message=f"joint state of t={t_ns * 1e-9:.3f} s again: sent the same "
                                    "answer again")
        if self._pending is None:
            self._pending_since = now
        elif t_ns != self._pending[0]:
            self._superseded = True
        self._pending = (t_ns, q, qd)
        return None

    # -- decisions -------------------------------------------------------------------------------
    def missing(self, t_ns: int) -> list:
        missing = []
        if self._ft_stamp(t_ns) is None:
            missing.append(FT)
        if not self.buffer.covers(t_ns * 1e-9):
            missing.append(REFERENCE)
        return missing

    def decide(self) -> Optional[Decision]:
        """After taking the inputs of a wake-up: the decision for the pending state, or None
        (nothing pending, or waiting for an input)."""
        if self._pending is None:
            return None
        t_ns = self._pending[0]
        missing = self.missing(t_ns)
        if not missing:
            return self._take(ANSWER, self._ft[self._ft_stamp(t_ns)])
        if self.stale.issuperset(missing):
            return self._take(HOLD)
        if self._superseded:
            return self._late(missing)
        return None

    def watchdog(self) -> Optional[Decision]:
        """Call at least every few tens of ms: the hold for a state that waited too long (its
        missing inputs become stale), or a Decision-less notice of silence (kind '')."""
        now = self._clock()
        if self._pending is not None and now - self._pending_since > self.wait_timeout:
            missing = self.missing(self._pending[0])
            self.stale.update(missing)
            what = "reference horizon ran dry" if REFERENCE in missing else "no F/T sample"
            if len(missing) == 2:
                what += " (and no F/T sample)"
            return self._take(HOLD, message=f"{what} at t={self._pending[0] * 1e-9:.3f} s: "
                              f"nothing within {self.wait_timeout} s, holding position")
        if (self._last_state is not None and not self._silence_reported
                and now - self._last_state > SILENCE_REPORT):
            self._silence_reported = True
            return Decision("", -1, message=f"no joint state for {SILENCE_REPORT} s (simulator "
                                            "paused or stopped?)")
        return None

    def answered(self, t_ns: int, command):
        """The command sent for the state of ``t_ns`` (a REPEAT sends it again); the F/T samples
        up to it are dropped but the newest (with ft_max_age it may serve the next state)."""
        self._answered = (t_ns, command)
        used = sorted(s for s in self._ft if s <= t_ns)
        for stamp in used[:-1]:
            del self._ft[stamp]

    # -- helpers ---------------------------------------------------------------------------------
    def _ft_stamp(self, t_ns):
        if t_ns in self._ft:
            return t_ns
        if self._ft_max_age_ns > 0:
            earlier = [s for s in self._ft if t_ns - self._ft_max_age_ns <= s < t_ns]
            if earlier:
                return max(earlier)
        return None

    def _late(self, missing) -> Decision:
        t_ns = self._pending[0]
        ft_stamp = max((s for s in self._ft if s <= t_ns), default=None)
        if ft_stamp is None or not self.buffer.has_reference():
            return self._take(HOLD)
        what = []
        if FT in missing:
            what.append(f"an F/T sample {(t_ns - ft_stamp) * 1e-6:.1f} ms old")
        if REFERENCE in missing:
            what.append(f"the reference held at {self.buffer.end_time():.3f} s")
        return self._take(LATE, self._ft[ft_stamp],
                          message=f"inputs late at t={t_ns * 1e-9:.3f} s (joint states come "
                                  "faster): answering with " + " and ".join(what))

    def _take(self, kind, ft=None, message="") -> Decision:
        t_ns, q, qd = self._pending
        if kind == HOLD and ft is None:
            ft = self._ft.get(t_ns)   # a held state's own sample, if any: it feeds the tare
        self._pending = None
        self._superseded = False
        return Decision(kind, t_ns, q, qd, ft, message=message)



class StampGuard:
    """Refuses inputs stamped far from the run's clock, so that one of them never prunes or
    deletes buffered references (docs/architecture.md, faults table).

    The run's clock is T, the stamp of the last joint state accepted; the window is the
    controller's ``stale_timeout`` (s; the sim-time gap above which it already treats the run as
    broken). The rules:

    * a joint state stamped more than the window before or after T is refused (answering it would
      prune the buffer at its time), unless the one before it was refused too and this one lies
      within the window of it: two states in a row agree, the clock really jumped (a restarted
      simulator; in lockstep the simulator's resend of the unanswered state confirms it);
    * a desired-force sample stamped t > 0 before T is refused: a sample replaces the buffered
      ones from its stamp on, so one from the past could only delete the future the trajectory
      sent (its own past has been answered already); one repeating the force held at its stamp
      (the trajectory node's replay to a new subscriber) is dropped quietly;
    * a desired-force sample stamped in the future is taken, however far: it replaces only the
      samples after its own stamp, and the next one stamped before it replaces it (a set-point
      sequence sends its samples at the changes, seconds apart).

    Each check returns '' (accept) or the reason, to be logged with the topic and the stamp."""

    def __init__(self, window: float):
        self.window = window
        self.clock_ns = None        # T: the last accepted joint state's stamp
        self._candidate = None      # stamp of the joint state refused last (a possible new clock)

    def _window_ns(self):
        return math.inf if math.isinf(self.window) else round(self.window * 1e9)

    def joint_state(self, t_ns: int) -> str:
        window = self._window_ns()
        if self.clock_ns is None or abs(t_ns - self.clock_ns) <= window:
            self._accept(t_ns)
            return ""
        if self._candidate is not None and abs(t_ns - self._candidate) <= window:
            self._accept(t_ns)   # confirmed by the state before it
            return ""
        self._candidate = t_ns
        side = "ahead of" if t_ns > self.clock_ns else "behind"
        return (f"{abs(t_ns - self.clock_ns) * 1e-9:.6g} s {side} the run's clock (last accepted "
                f"joint state {self.clock_ns * 1e-9:.6f} s; window stale_timeout = {self.window} s)"
                ": refused, nothing pruned (a second state agreeing with it would confirm a jump)")

    def _accept(self, t_ns):
        self.clock_ns = t_ns
        self._candidate = None

    def force(self, t_ns: int, force, buffer: ReferenceBuffer) -> Optional[str]:
        """'' to accept, None to drop quietly (a replayed sample), else the reason."""
        if t_ns == 0:
            return ""
        if self.clock_ns is not None and t_ns < self.clock_ns:
            if buffer.force_at(t_ns) is not None and np.array_equal(buffer.force_at(t_ns),
                                                                     np.asarray(force, float)):
                return None
            return (f"{(self.clock_ns - t_ns) * 1e-9:.6g} s before the run's clock (last accepted "
                    f"joint state {self.clock_ns * 1e-9:.6f} s): refused, it would delete the "
                    "buffered samples after it")
        return ""
