"""Whose /effort_controller/commands the simulator takes (issue 19, HIGH 5).

Any process on the ROS domain can publish torques; without a rule a second publisher drives the
arm between the controller's commands. The simulator takes commands only from the controller it
handshook with, identified by its publisher's gid (rmw's message info names the publisher of
every message; the graph maps gids to node names):

* lockstep: the publishers of the nodes of ``lockstep_wait_for`` at the ready handshake (else the
  only publisher then on the graph);
* real time (or a lockstep handshake that found none): the first publisher whose command
  arrives, a node named /force_controller preferred when the graph shows one.

Publishers of ``allowed_command_publishers`` (node names) are taken too, and every publisher
with ``accept_any_command_publisher``. A controller that restarts (its node name back on the
graph with a new gid, the old one gone) is taken again. Everything else is refused and named
once per publisher in a warning (then once per REPORT_PERIOD with the count), never stepping the
arm nor releasing a lockstep step. The graph lookup runs once per new publisher, not per
message (decisions are cached; one not yet named on the graph is looked up again after
RETRY_PERIOD).
"""
import time

CONTROLLER = "/force_controller"
RETRY_PERIOD = 0.2   # s before a publisher the graph did not name yet is looked up again
UNNAMED = "an unnamed publisher"
HANDSHAKE_NAMING = 1.0   # s the handshake waits for the graph to name the command publishers


def _absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


class CommandOwnership:
    """``accepts(gid)``: take this publisher's command? ``lookup()`` -> {gid: node name} of the
    command topic's publishers; ``report``: a reporting.Reporter; ``logger``: for the info
    lines."""

    def __init__(self, lookup, report, logger, allowed=(), accept_any=False):
        self._lookup, self._report, self._logger = lookup, report, logger
        self.allowed = {_absolute(n) for n in allowed if n.strip()}
        self.accept_any = accept_any
        self.owners = {}        # gid -> node name
        self._decided = {}      # gid -> True/False
        self._retry = {}        # gid -> monotonic time of the next lookup (name unknown)
        self.refused = {}       # node name (or gid text) -> refused messages
        self._names = {}        # gid -> node name, as last seen on the graph
        self._next_names = 0.0

    def handshake(self, wait_for=()):
        """Lockstep's ready handshake: the command publishers of ``wait_for``'s nodes become the
        owners (else the only publisher on the graph; else the first to send decides)."""
        publishers = self._lookup()
        end = time.monotonic() + HANDSHAKE_NAMING
        while None in publishers.values() and time.monotonic() < end:
            time.sleep(0.01)   # discovery names the nodes a moment after their endpoints
            publishers = self._lookup()
        self._names.update(publishers)
        names = {_absolute(n) for n in wait_for}
        owners = {g: n for g, n in publishers.items() if n in names}
        if not owners and len(publishers) == 1:
            owners = dict(publishers)
        if owners:
            self._own(owners, "at the lockstep handshake")

    def _name(self, gid) -> str:
        """The node of ``gid`` as the graph names it (looked up again, at most once per
        RETRY_PERIOD, while discovery has not named it yet)."""
        if self._names.get(gid) is None and time.monotonic() >= self._next_names:
            self._next_names = time.monotonic() + RETRY_PERIOD
            self._names.update(self._lookup())
        return self._names.get(gid) or f"{UNNAMED} ({gid.hex()[:12]})"

    def owner_names(self) -> str:
        return ", ".join(sorted({self._name(g) for g in self.owners}))

    def _own(self, owners: dict, when: str):
        self.owners.update(owners)
        for gid in owners:
            self._decided[gid] = True
        names = ", ".join(sorted({self._name(g) for g in owners}))
        self._logger.info(f"takes /effort_controller/commands from {names} ({when}); "
                          "others are refused")

    def accepts(self, gid) -> bool:
        if self.accept_any or gid is None:   # no gid from this rmw: no way to tell them apart
            return True
        decided = self._decided.get(gid)
        if decided is not None:
            if not decided:
                self._refuse(gid)
            return decided
        if time.monotonic() < self._retry.get(gid, 0.0):
            self._refuse(gid)
            return False
        return self._decide(gid)

    def _decide(self, gid) -> bool:
        publishers = self._lookup()
        self._names.update(publishers)
        name = publishers.get(gid)
        if name is not None and name in self.allowed:
            self._decided[gid] = True
            return True
        if not self.owners:
            # no handshake: the first sender owns the arm, unless the controller is on the graph
            controller = {g: n for g, n in publishers.items() if n == CONTROLLER}
            if controller and gid not in controller:
                self._own(controller, "the controller on the graph")
            else:
                self._own({gid: name}, "the first to send")
                return True
        elif name is not None and name in {self._names.get(g) for g in self.owners} \
                and not any(g in publishers for g in self.owners):
            self._own({gid: name}, "the controller again, with a new publisher")
            return True
        if name is None:   # the graph has not named it yet: refuse, look again soon
            self._retry[gid] = time.monotonic() + RETRY_PERIOD
        else:
            self._decided[gid] = False
        self._refuse(gid, name)
        return False

    def _refuse(self, gid, name=None):
        key = name or self._name(gid)
        self.refused[key] = self.refused.get(key, 0) + 1
        owners = self.owner_names()
        self._report.warning(
            f"foreign command {key}", f"command from {key} refused: puma_sim takes "
            f"/effort_controller/commands only from {owners} (parameters "
            "allowed_command_publishers, accept_any_command_publisher); "
            f"{self.refused[key]} refused from it so far")
