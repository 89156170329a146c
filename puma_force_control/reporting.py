"""Throttled reporting for the loops (ROS-free): one line per kind of event per period."""
import math
import time

REPORT_PERIOD = 1.0  # s of wall time between two reports of one kind


class Reporter:
    """Throttled logging: one line per kind per REPORT_PERIOD, telling how many were suppressed.

    (One call site per severity: rclpy refuses a call site whose severity changes.)
    """

    def __init__(self, logger):
        self._logger = logger
        self._last = {}
        self._suppressed = {}

    def info(self, kind, text):
        if (text := self._due(kind, text)) is not None:
            self._logger.info(text)

    def warning(self, kind, text):
        if (text := self._due(kind, text)) is not None:
            self._logger.warning(text)

    def error(self, kind, text):
        if (text := self._due(kind, text)) is not None:
            self._logger.error(text)

    def _due(self, kind, text):
        """``text`` (with the count of suppressed ones) if this kind may be logged now, or None."""
        now = time.monotonic()
        if now - self._last.get(kind, -math.inf) < REPORT_PERIOD:
            self._suppressed[kind] = self._suppressed.get(kind, 0) + 1
            return None
        self._last[kind] = now
        suppressed = self._suppressed.pop(kind, 0)
        return text + (f" ({suppressed} more since the last report)" if suppressed else "")
