"""The panel's control thread: one setpoint per period, the hardware's state polled, faults checked.

:class:`ControlLoop` is the part of :class:`~arm5_pin.panel.controller.PanelController` that runs
the thread at ``rate_hz``: each period it takes the next setpoint of the current motion
(:meth:`~arm5_pin.panel.motions.Motion.next_setpoint`), checks it (the driver's limits, the
collision callable) and sends it (:meth:`~arm5_pin.hardware.driver.ServoDriver.send_setpoint`),
or ends the stream (``STOP``) when the motion ended or was stopped; every ``status_every``
periods it reads the hardware's state (:meth:`~arm5_pin.hardware.driver.ServoDriver.joint_state`),
samples the live twin with it (the tracking error) and stops the motion on a new servo fault
(its reason naming the joint and the fault). A motion that runs without the controlling page's
heartbeat for ``heartbeat_timeout`` s stops.

The state it works on (the motion, the commanded pose, the locks) is the controller's, declared
in :class:`~arm5_pin.panel.controller.PanelController`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..hardware.driver import CommandRefusedError, DriverError, JointState, ServoRangeError
from . import view
from .errors import PanelError

__all__ = ["ControlLoop"]

log = logging.getLogger("arm5_pin.panel.controller")  # the controller's log


class ControlLoop:
    """The control thread of :class:`~arm5_pin.panel.controller.PanelController` (see the module
    docstring)."""

    # -- life cycle ------------------------------------------------------------------------
    def start(self) -> None:
        """Start the control thread."""
        if self._thread is not None:
            return
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="arm5-panel-control", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop any motion (the board holds its pose) and the control thread."""
        self.halt("the panel stops")
        if self._thread is not None:
            time.sleep(2 * self.dt)
            self._running.clear()
            self._thread.join(timeout=5.0)
            self._thread = None
        with self._bridge_lock:
            if self._streaming:
                self._try(lambda: self.driver.stop(halt=True))
                self._streaming = False

    # -- the control thread ----------------------------------------------------------------
    def _try(self, fn: Callable[[], Any], raise_: bool = False) -> Any:
        """Call a driver function (driver lock held by the caller); count and log refusals."""
        t0 = time.perf_counter()
        try:
            out = fn()
        except CommandRefusedError as exc:
            self.naks += 1
            self._event(str(exc))
            if raise_:
                raise
            return None
        except DriverError as exc:
            self.errors += 1
            self._event(str(exc))
            if raise_:
                raise
            return None
        self.rtt = time.perf_counter() - t0
        return out

    def _poll_status(self) -> JointState | None:
        """Read the hardware's state (and sample the twin); ``None`` when the read failed."""
        with self._bridge_lock:
            st = self._try(self.driver.joint_state)
        if st is not None:
            with self._lock:
                self.status = st
                self.status_time = time.monotonic()
                q = self.board_q()
                if q is not None:
                    with self._plan_lock:
                        p = self.arm.fk(q)[:3, 3]
                    self.trace.append(p.tolist())
                    del self.trace[:-300]
                # the twin: this state (measured positions where the servos measure them),
                # the servo model of an emulated board (no serial traffic), the commanded pose
                s = self.twin.sample(st)
                self.twin_sample = s
                if s.error is not None:
                    self.error_history.append(float(np.max(np.abs(s.error))))
                    del self.error_history[:-100]
                self._check_faults(st)
        return st

    def _check_faults(self, st: JointState) -> bool:
        """A new fault reported by the servos stops the motion, its reason naming the joint and the
        fault (state lock held). Whether the servos report a fault now."""
        key = tuple((f.joint, f.kind) for f in st.faults)
        new = bool(key) and key != self._fault_key
        self._fault_key = key
        if new:
            if self._motion is not None:
                self._motion = None
                if self._streaming:
                    self._stop_pending = True
            why = view.fault_reason(st.faults)
            self._stopped(why, "fault")
            self._event(f"motion stopped: {why}")
        return bool(key)

    def board_q(self) -> np.ndarray | None:
        """The pose the hardware reports (rad), or None while it reports none on every joint."""
        st = self.status
        q = st.q if st is not None else None
        if q is None or not np.all(np.isfinite(q)):
            return None
        return np.array(q, dtype=float)

    def _tick(self, tick: int) -> None:
        now = time.monotonic()
        with self._lock:
            m = self._motion
            q_next = None
            if m is not None:
                if now - self._last_beat > self.heartbeat_timeout:
                    self._motion = None
                    self._stop_pending = True if self._streaming else None
                    m = None
                    why = f"no heartbeat from the controlling page for {self.heartbeat_timeout:g} s"
                    self._stopped(why, "fault")
                    self._event(f"motion stopped: {why}")
            if m is not None:
                q_next = m.next_setpoint(self.q_cmd, now)
                events, m.events = m.events, []
                for text in events:
                    self._event(text)
                if m.fault is not None:
                    self._stopped(m.fault, "fault")
                    self._event(m.fault)
                if q_next is None and not m.paused:
                    self._motion = None
                    if self._streaming:
                        self._stop_pending = False
            if q_next is not None:
                try:
                    q_next = self.limits.check(q_next, field="setpoint")
                    if self.is_free is not None and not self.is_free(q_next):
                        self._refuse(q_next, "the next setpoint is in collision")
                except (ServoRangeError, PanelError) as exc:
                    self._motion = None
                    self._stop_pending = True if self._streaming else None
                    self._stopped(str(exc), "fault")
                    self._event(f"motion stopped: {exc}")
                    q_next = None
            stop = self._stop_pending
            self._stop_pending = None
        if q_next is not None:

            def send(q: np.ndarray = q_next) -> bool:
                self.driver.send_setpoint(q, self.dt)
                return True

            refused = False
            with self._bridge_lock:
                with self._lock:
                    # not cancelled (E-STOP, halt) since it was computed
                    still = self._motion is m and not self._estopped.is_set()
                if still:
                    if m.first_sent is None:
                        m.first_sent = time.perf_counter()
                        self.last_motion_start = {"created": m.created, "sent": m.first_sent}
                    sent = self._try(send)
                    with self._lock:
                        if sent:
                            self._streaming = True
                            self.q_cmd = q_next
                            self.twin.command(q_next)
                        elif self._motion is m:
                            self._motion = None
                            refused = not self._estopped.is_set()
            if refused:  # a servo's fault names itself (its reason); anything else: see the events
                st = self._poll_status()
                with self._lock:
                    if st is None or not st.faults:
                        self._stopped("the board did not take the setpoint (see the events)", "fault")
        elif stop is not None:
            with self._bridge_lock:
                if self._streaming:
                    self._try(lambda: self.driver.stop(halt=stop))
                    self._streaming = False
        if tick % self.status_every == 0:
            self._poll_status()

    def _run(self) -> None:
        tick = 0
        t0 = time.monotonic()
        while self._running.is_set():
            try:
                self._tick(tick)
            except Exception:  # noqa: BLE001 - the loop must survive; the board watchdog covers the rest
                log.exception("panel control tick failed")
                with self._lock:
                    self._motion = None
            tick += 1
            self.ticks = tick
            wait = t0 + tick * self.dt - time.monotonic()
            if wait > 0 and self._wake.wait(wait):  # a new motion: its first setpoint now
                t0 = time.monotonic() - tick * self.dt
            elif wait <= 0:
                t0 = time.monotonic() - tick * self.dt  # late: do not try to catch up
            self._wake.clear()
