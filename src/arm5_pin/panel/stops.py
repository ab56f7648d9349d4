"""The panel's stops: E-STOP, the Stop button, enable and disable, the heartbeat, and why a
motion stopped.

:class:`Stops` is the part of :class:`~arm5_pin.panel.controller.PanelController` that stops
the arm and arms it again. E-STOP (:meth:`Stops.estop`) runs in the caller's thread: it writes
the ESTOP frame first (:meth:`Stops.estop_now`: no lock of the controller is taken before the
frame is on the port, so neither a control tick nor a command being checked can delay it), then
cancels the motion and confirms the board's state (:meth:`Stops.estop_confirm`); the board stays
in ESTOP until an explicit :meth:`Stops.enable`, and no motion starts in between
(:meth:`Stops._start` refuses it). Every stop that was not the normal end of a motion is kept
with its reason for the page (:meth:`Stops._stopped`), and what happens goes to the event list
the page shows (:meth:`Stops._event`).
"""

from __future__ import annotations

import logging
import time

from ..hardware.driver import DriverError
from .errors import PanelError
from .motions import Motion

__all__ = ["Stops"]

log = logging.getLogger("arm5_pin.panel.controller")  # the controller's log


class Stops:
    """E-STOP, stop, enable and disable of :class:`~arm5_pin.panel.controller.PanelController`
    (see the module docstring)."""

    # -- events --------------------------------------------------------------------------
    def _event(self, text: str) -> None:
        log.info("%s", text)
        with self._lock:
            self.events.append((time.time(), text))
            del self.events[:-50]

    # -- safety ---------------------------------------------------------------------------
    def estop_now(self) -> float:
        """Write the ESTOP frame now and cancel the motion, without waiting for anything.

        No lock of the controller is taken before the frame is on the port (the bridge's own
        write lock is held only while a frame is written), so this never waits for a control
        tick, a collision check or a plan in another thread. Safe from any thread; follow it
        with :meth:`estop_confirm` (or call :meth:`estop`, which does both). Returns the
        ``perf_counter`` time at which the frame was written (s).
        """
        t0 = time.perf_counter()
        self._estop_gen += 1  # an enable in progress sees it and re-asserts the E-STOP
        self._estopped.set()  # before the frame: no tick or command starts a motion after it
        self._motion = None  # a plain assignment: the tick re-checks it before it writes a setpoint
        try:
            self.driver.estop_now()
        except (DriverError, OSError) as exc:
            self._event(f"E-STOP: the immediate frame failed: {exc}")
        t1 = time.perf_counter()
        self.last_estop = {"entered": t0, "written": t1}
        return t1

    def estop_confirm(self) -> float:
        """After :meth:`estop_now`: clear the motion state, send the bridge's own ESTOP (which
        waits for the frame in flight) and read the board's state. Returns the time from
        :meth:`estop_now` to the board's answer (s); 0 when that E-STOP was confirmed already
        (:meth:`enable` confirms a pending one first, so that a late confirmation never
        undoes the enable that followed it)."""
        with self._confirm_lock:
            return self._confirm()

    def _confirm(self) -> float:
        gen = self._estop_gen
        if gen == self._confirmed_gen:
            return 0.0
        with self._lock:
            self._motion = None
            self._stop_pending = None
            self.preview = None
        with self._bridge_lock:
            self._streaming = False
            self._try(self.driver.estop)
        t0 = self.last_estop.get("entered", time.perf_counter())
        dt = time.perf_counter() - t0
        self.last_estop = {**self.last_estop, "answered": t0 + dt}
        self._confirmed_gen = gen
        self._stopped("E-STOP", "estop")
        self._event(f"E-STOP ({dt * 1e3:.1f} ms to the board's answer)")
        self._poll_status()
        return dt

    def estop(self) -> float:
        """Emergency stop from any state: the ESTOP frame first (:meth:`estop_now`), then the
        motion state cleared and the board's answer (:meth:`estop_confirm`).

        Returns the time to the board's answer (s), waiting for the frame in flight included.
        The board stays in ESTOP, and no motion starts, until :meth:`enable`.
        """
        self.estop_now()
        return self.estop_confirm()

    def _stopped(self, reason: str, kind: str = "stop") -> None:
        """Keep the reason of a stop for the page (see :attr:`stop`)."""
        with self._lock:
            self._stops += 1
            self.stop = {"reason": reason, "kind": kind, "time": time.time(), "id": self._stops}

    def _start(self, motion: Motion) -> None:
        """Make ``motion`` the current one (state lock held): refused after an E-STOP until
        :meth:`enable`; clears the previous stop's reason."""
        if self._estopped.is_set():
            raise PanelError("the board is in E-STOP: enable it first")
        self._motion = motion
        self.stop = None

    def halt(self, reason: str = "stop") -> None:
        """Stop the motion where it is now; the board holds the pose."""
        with self._lock:
            had = self._motion is not None
            self._motion = None
            if self._streaming:
                self._stop_pending = True
        if had:
            self._stopped(reason, "stop")
            self._event(f"motion stopped: {reason}")

    def heartbeat(self) -> None:
        """The controlling page is alive (call at least every ``heartbeat_timeout`` s)."""
        self._last_beat = time.monotonic()

    def enable(self) -> None:
        """Arm the outputs (also the way out of an E-STOP); pulses start with the first motion, at
        the commanded pose (the ghost).

        Raises:
            PanelError: An E-STOP came while the board was being enabled (it stays in ESTOP).
        """
        with self._confirm_lock:
            self._confirm()  # an E-STOP not confirmed yet: before the enable, never after it
            gen = self._estop_gen
            with self._bridge_lock:
                self._streaming = False
                self._try(self.driver.enable, raise_=True)
                if self._estop_gen != gen:  # its frame may have reached the board before ENABLE
                    self._try(self.driver.estop)
                else:
                    self._estopped.clear()
        if self._estop_gen != gen:
            self._poll_status()
            raise PanelError("an E-STOP came during the enable: the board stays in ESTOP")
        self._event("enabled")
        self._poll_status()

    def disable(self) -> None:
        """Stop any motion and the pulses (the servos go limp)."""
        with self._lock:
            self._motion = None
            self._stop_pending = None
        with self._bridge_lock:
            self._streaming = False
            self._try(self.driver.disable, raise_=True)
        self._event("disabled")
        self._poll_status()

    def _require_enabled(self) -> None:
        if self._estopped.is_set():
            raise PanelError("the board is in E-STOP: enable it first")
        st = self.status
        if st is None or not st.enabled:
            name = str(st.detail.get("state", st.state.name)) if st is not None else "unknown"
            raise PanelError(f"the board is {name}: enable it first")
