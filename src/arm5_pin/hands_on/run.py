"""Replay: a planned program (:class:`~arm5_pin.planning.program.Plan`) streamed to the
hardware through a :class:`~arm5_pin.hardware.driver.ServoDriver`."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..planning.program import Plan

if TYPE_CHECKING:
    from ..hardware.driver import ServoDriver

log = logging.getLogger(__name__)


@dataclass
class RunReport:
    """What :func:`run_plan` streamed."""

    segments: int
    setpoints: int
    duration: float
    commands: list[str]


def run_plan(
    driver: ServoDriver, plan: Plan, rate_hz: float = 50.0, twin: object | None = None, settle_timeout: float = 10.0
) -> RunReport:
    """Stream a plan to hardware that holds ``plan.q0`` (see :func:`~arm5_pin.hands_on.session.start_pose`).

    One live setpoint per period (:meth:`~arm5_pin.hardware.driver.ServoDriver.send_setpoint`),
    every one checked against the limits before the first is sent, paced by the driver's clock
    (an emulated board's own, which may run slower than real time); the twin (optional) is told
    each setpoint and, unless its threads run (:meth:`~arm5_pin.hands_on.twin.LiveTwin.start`),
    sampled at its rate; command segments are logged as placeholders. Ends with a stop that
    lets the last setpoint finish, and returns when the hardware reports that it no longer moves
    (or after ``settle_timeout`` s); then the arm holds.
    """
    times, q, events = plan.samples(rate_hz)
    q = driver.limits.check(q)
    starts = {n: seg for n, seg in events}
    dt = 1.0 / rate_hz
    every = 1 if twin is None else max(1, int(rate_hz // max(20.0, twin.rate_hz)))  # type: ignore[attr-defined]
    threaded = twin is not None and getattr(twin, "running", False)
    commands = []
    clock = driver.clock
    t0 = clock()
    for k, row in enumerate(q):
        wait = t0 + times[k] - clock()
        while wait > 0:  # a board clock never runs ahead of the host's: sleep, then look again
            time.sleep(wait)
            wait = t0 + times[k] - clock()
        if k in starts:
            log.info("placeholder command: %s (no output on the board)", starts[k].command)
            commands.append(starts[k].command)
        driver.send_setpoint(row, dt)
        if twin is not None:
            twin.command(q[k])  # type: ignore[attr-defined]
            if not threaded and k % every == 0:
                twin.sample()  # type: ignore[attr-defined]
    driver.stop(halt=False)
    try:
        driver.wait_settled(timeout=settle_timeout)
    except TimeoutError:
        log.warning("the arm still moved %g s after the plan's last setpoint", settle_timeout)
    return RunReport(len(plan.segments), len(q), clock() - t0, commands)
