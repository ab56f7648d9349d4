"""The host's watchdog of a live stream of setpoints: the STS3215 has no watchdog of its own
(when the host stops sending, the servos keep their last goal), so a thread of the host's
process watches the time since the last setpoint and stops the stream when it is too long."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager


class HostWatchdog:
    """Calls ``trip`` (with ``lock`` held) once when ``live()`` and no setpoint came for longer
    than ``limit`` s (``last()``: the host's monotonic time of the last one, s).

    Args:
        limit: The longest gap between two setpoints (s).
        lock: The lock of the driver's state, held while it trips.
        live: Whether a live stream is under way (read without and again with the lock).
        last: When the last setpoint was sent (s, host monotonic clock).
        trip: What stopping the stream does (it ends ``live()``).
    """

    def __init__(
        self,
        limit: float,
        lock: AbstractContextManager[object],
        live: Callable[[], bool],
        last: Callable[[], float],
        trip: Callable[[], None],
    ) -> None:
        self.limit = limit
        self._lock = lock
        self._live = live
        self._last = last
        self._trip = trip
        self._thread: threading.Thread | None = None
        self._closing = threading.Event()
        #: How often the watchdog stopped a live stream.
        self.trips = 0

    def start(self) -> None:
        """Start watching (a thread of its own) unless already watching."""
        if self._thread is not None and self._thread.is_alive():
            return
        self._closing.clear()
        self._thread = threading.Thread(target=self._watch, name="feetech-watchdog", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Stop watching; waits up to ``timeout`` s for the thread (not when called from it)."""
        self._closing.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        self._thread = None

    def _overdue(self) -> bool:
        return self._live() and time.monotonic() - self._last() > self.limit

    def _watch(self) -> None:
        while not self._closing.wait(min(0.02, self.limit / 4)):
            if not self._overdue():
                continue
            with self._lock:
                if not self._overdue():
                    continue
                self.trips += 1
                self._trip()


__all__ = ["HostWatchdog"]
