"""Key sources of the jog loop: a script of key events and a terminal's keys.

Scripted keys: lines ``SECONDS KEY down|up`` (seconds since the start; ``space``, ``plus``
and ``minus`` name those keys; ``#`` starts a comment).

Example:
    >>> events = parse_key_script("0.0 w down\\n0.5 w up\\n")
    >>> [(e.t, e.key, e.down) for e in events]
    [(0.0, 'w', True), (0.5, 'w', False)]
"""

from __future__ import annotations

import math
import os
import select
import sys
import time
from collections.abc import Iterable

from ..motion.jog import JogError, KeyEvent, key_name


def parse_key_script(text: str, source: str = "keys") -> list[KeyEvent]:
    """Parse lines ``SECONDS KEY down|up`` (sorted by time; ``#`` comments, blank lines skipped).

    Raises:
        JogError: A malformed line (named by ``source:line``), or times that go back.
    """
    events: list[KeyEvent] = []
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        where = f"{source}:{n}"
        if len(parts) != 3 or parts[2].lower() not in ("down", "up"):
            raise JogError(where, f"expected 'SECONDS KEY down|up', got {raw.strip()!r}")
        try:
            t = float(parts[0])
        except ValueError as exc:
            raise JogError(where, f"{parts[0]!r} is not a number of seconds") from exc
        if not math.isfinite(t) or t < 0:
            raise JogError(where, f"time must be >= 0 s, got {parts[0]}")
        if events and t < events[-1].t:
            raise JogError(where, f"time {t:g} s is before the previous line's {events[-1].t:g} s")
        events.append(KeyEvent(t, key_name(parts[1]), parts[2].lower() == "down"))
    return events


class ScriptedKeys:
    """Key events from a script, released by the loop's clock (see :func:`parse_key_script`)."""

    def __init__(self, events: Iterable[KeyEvent]) -> None:
        self.events = sorted(events, key=lambda e: e.t)
        self._next = 0

    def poll(self, now: float) -> list[KeyEvent]:
        """Events due at ``now`` (s since the start)."""
        out = []
        while self._next < len(self.events) and self.events[self._next].t <= now:
            out.append(self.events[self._next])
            self._next += 1
        return out

    def wait(self, timeout: float, now: float) -> bool:
        """Sleep up to ``timeout`` s, less when an event falls due first; ``True`` if one did."""
        if self._next < len(self.events):
            due = self.events[self._next].t - now
            if due < timeout:
                time.sleep(max(0.0, due))
                return True
        time.sleep(max(0.0, timeout))
        return False

    @property
    def done(self) -> bool:
        """Every event was delivered."""
        return self._next >= len(self.events)

    @property
    def end(self) -> float:
        """Time of the last event (s)."""
        return self.events[-1].t if self.events else 0.0


class TerminalKeys:
    """Keys from a terminal in cbreak mode.

    A terminal reports key presses (and their auto-repeat), never releases: a key counts as
    held while its repeats arrive and as released ``hold`` seconds after the last one. The
    deadman is therefore ``hold`` late (0.6 s; the first auto-repeat comes after about 0.5 s);
    scripted keys report releases exactly.
    """

    def __init__(self, hold: float = 0.6, stream: object = None) -> None:
        import termios
        import tty

        self.hold = hold
        self.fd = (stream or sys.stdin).fileno()  # type: ignore[union-attr]
        self._saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)
        self._last: dict[str, float] = {}
        self.done = False
        self.end = math.inf

    def wait(self, timeout: float, now: float) -> bool:
        """Sleep up to ``timeout`` s, less when a key arrives; ``True`` if one did."""
        return bool(select.select([self.fd], [], [], max(0.0, timeout))[0])

    def poll(self, now: float) -> list[KeyEvent]:
        out = []
        while select.select([self.fd], [], [], 0)[0]:
            ch = os.read(self.fd, 1).decode(errors="replace")
            if not ch:
                break
            if ch not in self._last:
                out.append(KeyEvent(now, ch, True))
            self._last[ch] = now
        for ch, t in list(self._last.items()):
            if now - t > self.hold:
                del self._last[ch]
                out.append(KeyEvent(now, ch, False))
        return out

    def close(self) -> None:
        import termios

        termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)
