"""The emulated bus's own clock (board time).

:class:`BusClock` runs at ``rate`` times real time from its start (``rate=1``: real time, the
default) or, with ``rate=None``, only when told (:meth:`BusClock.advance`): a test then steps
the servos' motion exactly. Everything on the bus (the servos' motion, the hand, the idle stop)
is timed by it, and tests wait on it, not on the wall clock.

Example:
    >>> clock = BusClock(rate=None)
    >>> clock.advance(0.25)
    >>> clock.now()
    0.25
"""

from __future__ import annotations

import time

from ...exceptions import InputError


class BusClock:
    """Board time (s) since the start: scaled real time, or manual."""

    def __init__(self, rate: float | None = 1.0) -> None:
        if rate is not None and not rate > 0.0:
            raise InputError("rate", f"must be > 0 (times real time) or None (a manual clock), got {rate!r}")
        self.rate = rate
        self._t0 = time.monotonic()
        self._manual = 0.0

    @property
    def manual(self) -> bool:
        """Whether the clock moves only by :meth:`advance`."""
        return self.rate is None

    def now(self) -> float:
        """Board time (s)."""
        if self.rate is None:
            return self._manual
        return (time.monotonic() - self._t0) * self.rate

    def advance(self, seconds: float) -> None:
        """Move a manual clock on by ``seconds``.

        Raises:
            InputError: The clock is not manual, or ``seconds`` < 0.
        """
        if self.rate is not None:
            raise InputError("rate", "advance() needs a manual clock (rate=None)")
        if not seconds >= 0.0:
            raise InputError("seconds", f"must be >= 0, got {seconds!r}")
        self._manual += float(seconds)
