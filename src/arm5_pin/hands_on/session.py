"""The jog loop against the hardware: :class:`JogSession` runs a
:class:`~arm5_pin.motion.jog.JogController` at its rate through a
:class:`~arm5_pin.hardware.driver.ServoDriver`.

One live setpoint (:meth:`~arm5_pin.hardware.driver.ServoDriver.send_setpoint`) per period
(50 Hz by default) while a motion key is held (a key pressed while the arm is still starts a
period at once, not at the next tick); when the keys are released it sends a stop (halt) in the
next period (the deadman: the arm stops within one period); the hardware's watchdog holds the
arm if the host dies mid-motion; ``space`` sends an emergency stop; ``q`` quits with the arm
holding its pose. Recorded poses are :class:`~arm5_pin.planning.program.Waypoint` s.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..motion.jog import JogController, JogError, JogStep
from ..planning.program import Waypoint
from .keys import ScriptedKeys

if TYPE_CHECKING:
    from ..hardware.driver import ServoDriver

log = logging.getLogger(__name__)


@dataclass
class JogReport:
    """What a jog session did.

    Attributes:
        periods: Control periods run.
        setpoints: Setpoints sent.
        stops: STOPs sent on key release (deadman).
        estopped: The session ended with an emergency stop.
        q: Final commanded pose (rad).
        waypoints: Poses recorded (``p``, ``l``) and I/O steps (``g``).
        timeline: ``(t [s], moving, q)`` per period (host clock).
        key_times: ``(t [s], key, down)`` of the events as they were applied (host clock).
        send_times: ``t [s]`` at which each setpoint was sent (the session's clock).
        max_step_time: Longest computation of one period (s).
        late_periods: Periods whose deadline was missed.
    """

    periods: int = 0
    setpoints: int = 0
    stops: int = 0
    estopped: bool = False
    q: np.ndarray | None = None
    waypoints: list[Waypoint] = field(default_factory=list)
    timeline: list[tuple[float, bool, np.ndarray]] = field(default_factory=list)
    key_times: list[tuple[float, str, bool]] = field(default_factory=list)
    send_times: list[float] = field(default_factory=list)
    max_step_time: float = 0.0
    late_periods: int = 0


def start_pose(driver: ServoDriver, q_start: np.ndarray | None) -> np.ndarray:
    """Enable the hardware and give the pose to jog from (rad).

    When the hardware already holds a pose on every joint (outputs on), jogging starts from it
    and nothing moves. Otherwise it is enabled and ``q_start`` is sent as the first pose: the
    hardware ramps there (at the joints' speed limits) from the pose it remembers, and this
    waits until it is there; when it remembers none a servo takes it at once (send the pose the
    arm is in).

    Raises:
        JogError: The hardware holds no pose and no ``q_start`` was given.
        ServoRangeError: ``q_start`` is outside the joint limits (nothing is sent).
    """
    limits = driver.limits
    st = driver.joint_state()
    held = st.q
    if st.enabled and held is not None and np.isfinite(held).all():
        q = np.clip(held, limits.lower, limits.upper)
        log.info("the board holds a pose: jogging from %s deg", np.degrees(q).round(2).tolist())
        return q
    if q_start is None:
        raise JogError("start", "the board holds no pose: give the pose the arm is in (--start)")
    q = limits.check(q_start, field="start")
    driver.enable()
    driver.move_to(q, 0.0)
    driver.wait_settled()  # from a remembered pose the hardware ramps there first
    log.info("enabled; first pose %s deg", np.degrees(q).round(2).tolist())
    return q


class JogSession:
    """Runs a :class:`JogController` against the hardware at the controller's rate.

    Args:
        driver: An opened :class:`~arm5_pin.hardware.driver.ServoDriver` (enabled, with a pose:
            see :func:`start_pose`).
        controller: The jog logic.
        keys: A key source (:class:`ScriptedKeys`, :class:`TerminalKeys` or anything with
            ``poll(now) -> [KeyEvent]``, ``done`` and ``end``).
        twin: A :class:`~arm5_pin.hands_on.twin.LiveTwin` sampled at its rate (optional).
        tail: With scripted keys, seconds to keep running after the last event.
        names: Names for recorded waypoints, in order (then ``wp<k>``).
        on_step: Called with ``(t, JogStep)`` after each period (for a display).
        on_event: Called with ``(t, text)`` when something happens that a display should say:
            ``"waypoint recorded: NAME (joint move)"``, ``"gripper step recorded"``, ``"ESTOP"``.
        clock: The clock of the periods and the keys (s). Default: the hardware's own clock
            for scripted keys where it has one (:meth:`~arm5_pin.hardware.driver.ServoDriver.clock`:
            an emulated board's may run slower than real time, and a script's seconds are then
            the board's), else the host's. A
            script's key events fall on the grid of periods (a key held 0.3 s is held for 15
            periods of 20 ms), also when the host runs late and catches up.

    The twin, when it has a sampling thread (:meth:`~arm5_pin.hands_on.twin.LiveTwin.start`),
    samples and draws on its own; the loop only hands it each setpoint.
    """

    def __init__(
        self,
        driver: ServoDriver,
        controller: JogController,
        keys: object,
        *,
        twin: object | None = None,
        tail: float = 0.3,
        names: Iterable[str] = (),
        on_step: Callable[[float, JogStep], None] | None = None,
        on_event: Callable[[float, str], None] | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.on_event = on_event
        self.driver = driver
        if clock is None:
            scripted = isinstance(keys, ScriptedKeys) and driver.capabilities.board_clock
            clock = driver.clock if scripted else time.monotonic
        self.clock = clock
        self.c = controller
        self.keys = keys
        self.twin = twin
        self.tail = tail
        self._names: Iterator[str] = iter(list(names))
        self.on_step = on_step
        self._streaming = False

    def _event(self, t: float, text: str) -> None:
        if self.on_event is not None:
            self.on_event(t, text)

    def _name(self, n: int) -> str:
        return next(self._names, f"wp{n}")

    def _send(self, q: np.ndarray) -> None:
        self.driver.send_setpoint(q, self.c.dt)

    def run(self, max_seconds: float = math.inf) -> JogReport:
        """Run until ``q``, ESTOP, the end of a script (plus ``tail``) or ``max_seconds``."""
        rep = JogReport()
        period = self.c.dt
        clock = self.clock
        twin_every = 1
        threaded = self.twin is not None and getattr(self.twin, "running", False)
        if self.twin is not None:
            twin_every = max(1, int(self.c.rate_hz // max(20.0, self.twin.rate_hz)))  # type: ignore[attr-defined]
        t0 = grid = clock()  # t0: the clock of keys and reports; grid: of periods
        k = 0
        try:
            while True:
                deadline = grid + k * period
                wait = deadline - clock()
                if wait < -period:
                    rep.late_periods += 1
                while wait > 0:  # (a board clock never runs ahead of the host's: sleep, then look again)
                    woke = self.keys.wait(wait, clock() - t0) if hasattr(self.keys, "wait") else None
                    if woke is None:
                        time.sleep(wait)
                    elif woke and not self._streaming:
                        # idle and a key came: start a period now rather than at the next tick
                        grid = clock() - k * period
                        break
                    wait = grid + k * period - clock()
                now = clock() - t0
                if isinstance(self.keys, ScriptedKeys):
                    # a script's times are on the grid of periods: a key held 0.3 s is held for
                    # 15 periods of 20 ms even when the host runs late behind the board's clock
                    # (the late periods then follow each other at once, as many as are due)
                    now = grid + k * period - t0
                t_start = time.perf_counter()
                quit_now = False
                for ev in self.keys.poll(now):  # type: ignore[attr-defined]
                    rep.key_times.append((now, ev.key, ev.down))
                    action = self.c.handle(ev)
                    if action == "estop":
                        self.driver.estop()
                        log.warning("ESTOP: the pulses are off; enable again to continue")
                        rep.estopped = True
                        self._event(now, "ESTOP: the pulses are off")
                        quit_now = True
                        break
                    if action == "quit":
                        quit_now = True
                        break
                    if action in ("record", "record-line"):
                        wp = Waypoint(
                            self._name(len(rep.waypoints) + 1),
                            self.c.q.copy(),
                            "joint" if action == "record" else "line",
                        )
                        rep.waypoints.append(wp)
                        log.info("recorded %s (%s move): %s deg", wp.name, wp.move, np.degrees(wp.q).round(2).tolist())
                        self._event(now, f"waypoint recorded: {wp.name} ({wp.move} move)")
                    elif action == "io":
                        rep.waypoints.append(Waypoint(f"io{len(rep.waypoints) + 1}", self.c.q.copy(), "io"))
                        self._event(now, "gripper step recorded")
                if quit_now:
                    break
                s = self.c.step()
                if s.moving:
                    rep.send_times.append(clock() - t0)
                    self._send(s.q)
                    self._streaming = True
                    rep.setpoints += 1
                elif self._streaming:
                    self.driver.stop(halt=True)
                    self._streaming = False
                    rep.stops += 1
                rep.max_step_time = max(rep.max_step_time, time.perf_counter() - t_start)
                rep.timeline.append((now, s.moving, s.q))
                if self.twin is not None:
                    self.twin.command(s.q)  # type: ignore[attr-defined]
                    if not threaded and k % twin_every == 0:
                        self.twin.sample()  # type: ignore[attr-defined]
                if self.on_step is not None:
                    self.on_step(now, s)
                rep.periods += 1
                k += 1
                if getattr(self.keys, "done", False) and now >= self.keys.end + self.tail:  # type: ignore[attr-defined]
                    break
                if now >= max_seconds:
                    break
        finally:
            if self._streaming and not rep.estopped:
                self.driver.stop(halt=True)
                rep.stops += 1
            self._streaming = False
        rep.q = self.c.q.copy()
        return rep
