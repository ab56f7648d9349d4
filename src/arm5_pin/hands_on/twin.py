"""The live twin: the arm as the hardware reports it next to the commanded arm, with the error.

Four poses of the arm exist while it moves:

* **commanded**: what the host sends (the jog loop's or the stream's setpoint);
* **reported**: what the board says it outputs (STATUS pulse widths turned back into joint
  angles by the servo calibration). The firmware ramps towards every setpoint at the joint's
  speed limit, so this lags the command a little. **A real board reports only what it
  commands**: hobby servos have no position feedback, and a servo that stalls, slips or
  cannot keep up is not seen;
* **servo** (the emulated board only): the shaft of the harness's servo model
  (:class:`~arm5_pin.hardware.servo_model.ServoModel`: dead band, speed limit, first-order lag), read from the harness's
  pulse log, which is what a real shaft would roughly do;
* **measured** (servos with position feedback, such as Feetech bus servos:
  :attr:`~arm5_pin.hardware.driver.DriverCapabilities.position_feedback`): the positions the
  servos measure (:attr:`~arm5_pin.hardware.driver.JointState.q_measured`), so a servo that
  lags, stalls or is pushed away is seen.

:class:`LiveTwin` samples these (at 20 Hz or more), keeps the tracking error (commanded -
actual, where actual is the measured pose when the servos measure it, else the servo model when
there is one, else the reported pose: :attr:`LiveTwin.source`) and, with an
:class:`~arm5_pin.viz.ArmViewer`, shows the actual arm solid and the commanded one as a ghost.
Given the arm (``arm=``) whose description has servo models, each sample also carries the
torque margin of every servo holding the actual pose (:class:`MarginMonitor`, at most every
``margin_every`` s of the twin's clock), and :meth:`LiveTwin.status_line` names the worst joint.
With :meth:`LiveTwin.start` it samples in a thread of its own and draws in another,
which always draws the newest sample (older ones are skipped while the viewer is busy): the
loop that streams only hands over each setpoint (:meth:`LiveTwin.command`) and is never
slowed by the twin.

It sits above the driver and the viewer it feeds (the layer of the loops a person drives); the
emulated board's servo model it reads is :mod:`arm5_pin.hardware.servo_model`.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .._validate import nonnegative, positive
from ..dynamics import payload, set_payload
from ..dynamics.check import check_pose, has_servo_models
from ..exceptions import InputError
from ..hardware.servo_model import TwinError, emulated_servos
from ..kinematics.model import Arm

if TYPE_CHECKING:
    from ..hardware.driver import JointState, ServoDriver

__all__ = ["LOW_MARGIN", "LiveTwin", "MarginMonitor", "TwinError", "TwinSample", "margin_flag"]

log = logging.getLogger("arm5_pin.hardware.twin")  # the twin's log, under the name it always had

#: A torque margin under this fraction of the usable stall torque is flagged ``low`` (under 0: ``stall``).
LOW_MARGIN = 0.2


def margin_flag(margin: float | None) -> str | None:
    """``"stall"`` (margin < 0: the servo cannot hold it), ``"low"`` (under :data:`LOW_MARGIN`),
    ``"ok"``, or ``None`` for a joint without a servo model.

    Example:
        >>> [margin_flag(m) for m in (0.5, 0.1, -0.2, None)]
        ['ok', 'low', 'stall', None]
    """
    if margin is None:
        return None
    if margin < 0.0:
        return "stall"
    return "low" if margin < LOW_MARGIN else "ok"


class MarginMonitor:
    """The servos' torque margin holding a pose (gravity and the payload against each joint's
    servo model: :func:`~arm5_pin.dynamics.check.check_pose`), throttled for a control loop.

    :meth:`update` recomputes only when the pose changed by more than ``tolerance`` and at
    least ``interval`` s (by ``clock``) after the last computation; otherwise it returns the
    last view. The monitor keeps an arm model of its own (a copy of ``arm``'s description and
    payload), so it may run in another thread than the one that plans.

    Args:
        arm: The arm; its description gives at least one joint a servo model.
        interval: Shortest time between two computations (s).
        tolerance: A pose within this of the last one (rad, every joint) is the same pose.
        clock: The clock of ``interval`` (s; the host's monotonic clock by default).

    Raises:
        InputError: No joint has a servo model (field ``servos``), or a bad ``interval``.
    """

    def __init__(
        self,
        arm: Arm,
        interval: float = 0.2,
        tolerance: float = 1e-4,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not has_servo_models(arm):
            raise InputError("servos", "no joint of the description has a servo model ([servos.<joint>] model = ...)")
        if not (isinstance(interval, int | float) and interval >= 0.0):
            raise InputError("interval", f"must be a number >= 0 s, got {interval!r}")
        self.arm = Arm(arm.params)
        set_payload(self.arm, *payload(arm))
        self.interval = float(interval)
        self.tolerance = float(tolerance)
        self.clock = clock
        self.computations = 0  #: how often the margins were computed
        self._lock = threading.Lock()
        self._q: np.ndarray | None = None
        self._t = -np.inf
        self._view: dict[str, Any] | None = None

    def update(self, q: object) -> dict[str, Any] | None:
        """The margin view of holding ``q`` (rad): recomputed when due (see the class), else the last.

        The view: ``margins`` (per joint, ``None`` without a servo model), ``flags``
        (:func:`margin_flag`), ``worst_joint`` and ``worst`` (its margin), ``servos`` (model
        names), ``payload_kg``, ``q`` (the pose it is for) and ``low`` (:data:`LOW_MARGIN`).
        """
        qq = np.asarray(q, dtype=float)
        with self._lock:
            now = self.clock()
            same = self._q is not None and qq.shape == self._q.shape and np.all(np.abs(qq - self._q) <= self.tolerance)
            if self._view is not None and (same or now - self._t < self.interval):
                return self._view
            report = check_pose(self.arm, qq)
            self.computations += 1
            self._q, self._t = qq.copy(), now
            margins = [None if not np.isfinite(m) else float(m) for m in report.margins[0]]
            self._view = {
                "margins": margins,
                "flags": [margin_flag(m) for m in margins],
                "worst_joint": report.worst_joint,
                "worst": None if report.worst_joint is None else float(report.margin),
                "servos": list(report.servo_names),
                "payload_kg": float(payload(self.arm)[0]),
                "q": qq.tolist(),
                "low": LOW_MARGIN,
            }
            return self._view


@dataclass
class TwinSample:
    """One look at the arm.

    Attributes:
        t: Time since the twin started by the driver's clock (s): an emulated board's own.
        commanded: Joint angles the host commanded last (rad), or ``None``.
        reported: Joint angles the hardware reports it commands (rad; the Mega2560: its STATUS
            pulses), or ``None`` (outputs off, or not asked).
        servo: Joint angles of the servo shafts (rad): the emulated servo model, or the measured
            positions of servos with position feedback; ``None`` when unknown (a real PWM board).
        error: ``commanded - actual`` (rad), actual = ``servo`` if known, else reported.
        margin: Per joint, the torque margin of its servo holding the actual pose (a fraction
            of the stall torque; NaN without a servo model), or ``None`` (no servo models, or
            no pose known).
        worst_joint: The joint with the smallest margin (``None`` without margins).
        worst_margin: Its margin.
    """

    t: float
    commanded: np.ndarray | None
    reported: np.ndarray | None
    servo: np.ndarray | None
    error: np.ndarray | None
    margin: np.ndarray | None = None
    worst_joint: str | None = None
    worst_margin: float | None = None

    @property
    def max_error_deg(self) -> float:
        """Largest tracking error over the joints (deg; NaN when unknown)."""
        return float(np.degrees(np.max(np.abs(self.error)))) if self.error is not None else math.nan


@dataclass
class LiveTwin:
    """Samples the hardware's pose next to the commanded one and shows both in a viewer.

    Args:
        driver: The opened :class:`~arm5_pin.hardware.driver.ServoDriver`.
        viewer: An :class:`~arm5_pin.viz.ArmViewer` (optional): the actual arm solid, the
            commanded arm as its planned ghost.
        rate_hz: Sampling rate of :meth:`start` (Hz, at least 20), by the twin's clock.
        use_status: Ask the hardware for its state at each sample
            (:meth:`~arm5_pin.hardware.driver.ServoDriver.joint_state`: a round trip, shared with
            the streaming loop: the driver takes one exchange at a time). Off, only the servo
            model of an emulated board is read (no traffic), or the state handed to
            :meth:`sample`.
        arm: The arm model (optional): with servo models in its description, every sample
            carries the torque margins holding the actual pose.
        margin_every: Shortest time between two margin computations (s of the twin's clock).
        max_samples: Keep only this many of the newest samples (``None``: all).

    Call :meth:`command` with every pose sent, then :meth:`sample` (or run :meth:`start` /
    :meth:`stop`: threads of their own). ``samples`` keeps every sample. The twin's clock is
    the driver's (:meth:`~arm5_pin.hardware.driver.ServoDriver.clock`: an emulated board's own).
    """

    driver: ServoDriver
    viewer: object | None = None
    rate_hz: float = 25.0
    use_status: bool = True
    samples: list[TwinSample] = field(default_factory=list)
    arm: Arm | None = None
    margin_every: float = 0.2
    max_samples: int | None = None

    def __post_init__(self) -> None:
        positive(self.rate_hz, "rate_hz", error=TwinError, unit="Hz")
        if self.rate_hz < 20.0:
            raise TwinError("rate_hz", f"must be at least 20 Hz, got {self.rate_hz:g}")
        nonnegative(self.margin_every, "margin_every", error=TwinError, unit="s")
        if self.max_samples is not None and (isinstance(self.max_samples, bool) or int(self.max_samples) < 1):
            raise TwinError("max_samples", f"must be a positive number of samples or None, got {self.max_samples!r}")
        self.limits = self.driver.limits
        self.measures = bool(self.driver.capabilities.position_feedback)
        model = None if self.measures else emulated_servos(self.driver)
        self.trace, self._trace_map = model if model is not None else (None, None)
        self._commanded: np.ndarray | None = None
        self._thread: threading.Thread | None = None
        self._drawer: threading.Thread | None = None
        self._stop = threading.Event()
        self._fresh = threading.Event()  # a sample waits to be drawn
        self._latest: TwinSample | None = None
        self.drawn = 0  #: samples the viewer showed (the newest each time it was free)
        self.clock = self.driver.clock
        self._t0 = self.clock()
        self.margins: MarginMonitor | None = None
        if self.arm is not None and tuple(self.arm.joint_names) != tuple(self.limits.names):
            raise TwinError(
                "arm", f"the arm's joints {list(self.arm.joint_names)} are not the driver's {list(self.limits.names)}"
            )
        if self.arm is not None and has_servo_models(self.arm):
            self.margins = MarginMonitor(self.arm, self.margin_every, clock=self.clock)

    @property
    def source(self) -> str:
        """What the actual arm is: ``"measured"`` (servos with position feedback), ``"servo
        model"`` (an emulated Mega2560 board's) or ``"reported"`` (what the hardware says it
        commands)."""
        if self.measures:
            return "measured"
        return "servo model" if self.trace is not None else "reported"

    def command(self, q: np.ndarray) -> None:
        """Tell the twin the pose just commanded (rad)."""
        self._commanded = np.array(q, dtype=float)

    def sample(self, state: JointState | None = None) -> TwinSample:
        """Read the hardware (its state, the servo model) once and update the viewer (while the
        threads run: hand the sample to the drawing thread). With ``state`` (a
        :class:`~arm5_pin.hardware.driver.JointState` just read by the caller), that state
        stands in for the hardware's: no exchange with it."""
        reported = servo = None
        if state is None and self.use_status:
            state = self.driver.joint_state()
        if state is not None:
            reported = _complete(state.q_command)
            servo = _complete(state.q_measured)
        if self.trace is not None:
            shaft = self.trace.poll().copy()
            if np.all(np.isfinite(shaft)) and np.all(shaft > 0):
                servo = self._trace_map.angle_unchecked(shaft)  # type: ignore[union-attr]
        cmd = self._commanded
        actual = servo if servo is not None else reported
        error = cmd - actual if cmd is not None and actual is not None else None
        s = TwinSample(self.clock() - self._t0, cmd, reported, servo, error)
        held = actual if actual is not None else cmd
        if self.margins is not None and held is not None:
            view = self.margins.update(np.clip(held, self.limits.lower, self.limits.upper))
            if view is not None:
                s.margin = np.array([np.nan if m is None else m for m in view["margins"]])
                s.worst_joint, s.worst_margin = view["worst_joint"], view["worst"]
        self.samples.append(s)
        if self.max_samples is not None and len(self.samples) > self.max_samples:
            del self.samples[: len(self.samples) - int(self.max_samples)]
        if self._drawer is not None:
            self._latest = s  # latest-value handoff: the drawing thread takes the newest
            self._fresh.set()
        else:
            self._draw(s)
        return s

    def _draw(self, s: TwinSample) -> None:
        if self.viewer is None:
            return
        actual = s.servo if s.servo is not None else s.reported
        if actual is not None:
            self.viewer.show(np.clip(actual, self.limits.lower, self.limits.upper))  # type: ignore[attr-defined]
        if s.commanded is not None:
            self.viewer.show_planned(s.commanded)  # type: ignore[attr-defined]
        self.drawn += 1

    # -- threads of its own (the streaming loop only calls command) ---------------------------
    @property
    def running(self) -> bool:
        """Whether the sampling thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        """Sample at ``rate_hz`` (by the twin's clock) in a thread until :meth:`stop`, and draw
        the newest sample in another whenever the viewer is free."""
        self._stop.clear()
        if self.viewer is not None:
            self._drawer = threading.Thread(target=self._draw_loop, name="arm5-twin-view", daemon=True)
            self._drawer.start()
        self._thread = threading.Thread(target=self._run, name="arm5-twin", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        nxt = self.clock()
        while not self._stop.is_set():
            try:
                self.sample()
            except Exception as exc:  # the port went away: the main loop reports it
                log.warning("twin sample failed: %s", exc)
                return
            nxt += period
            wait = nxt - self.clock()
            while wait > 0 and not self._stop.is_set():  # a board clock never runs ahead of the host's
                self._stop.wait(wait)
                wait = nxt - self.clock()

    def _draw_loop(self) -> None:
        while not self._stop.is_set():
            if not self._fresh.wait(0.1):
                continue
            self._fresh.clear()
            s = self._latest
            if s is None:
                continue
            try:
                self._draw(s)
            except Exception as exc:  # the viewer went away
                log.warning("twin drawing failed: %s", exc)
                return

    def stop(self) -> None:
        """Stop the threads (the newest sample is drawn first)."""
        self._stop.set()
        for t in (self._thread, self._drawer):
            if t is not None:
                t.join(timeout=5.0)
        self._thread = None
        if self._drawer is not None:
            self._drawer = None
            if self._latest is not None:
                self._draw(self._latest)

    def status_line(self, s: TwinSample | None = None) -> str:
        """One line for a person about sample ``s`` (default: the newest): the largest tracking
        error and what the actual arm is, and, with servo models, the worst joint's torque
        margin (flagged ``LOW`` under 20 %, ``STALL`` under 0).

        Example: ``tracking error 1.2 deg (measured); torque margin 64 % (shoulder_lift)``.
        """
        if s is None:
            s = self.samples[-1] if self.samples else None
        if s is None:
            return "no sample yet"
        err = "-" if s.error is None else f"{s.max_error_deg:.1f} deg"
        text = f"tracking error {err} ({self.source})"
        if s.worst_joint is not None and s.worst_margin is not None:
            flag = {"low": " LOW", "stall": " STALL"}.get(margin_flag(s.worst_margin) or "", "")
            text += f"; torque margin {100 * s.worst_margin:.0f} %{flag} ({s.worst_joint})"
        return text

    def summary(self) -> str:
        """The samples so far for a person: their count and rate, the largest tracking error,
        and with servo models the smallest torque margin and its joint."""
        errs = [s.max_error_deg for s in self.samples if s.error is not None]
        text = (
            f"{len(self.samples)} samples at {self.rate():.1f} Hz, {self.drawn} drawn, "
            f"largest tracking error {max(errs, default=math.nan):.1f} deg ({self.source})"
        )
        worst = self.smallest_margin()
        if worst is not None:
            text += f", smallest torque margin {100 * worst[1]:.0f} % ({worst[0]})"
        return text

    def smallest_margin(self) -> tuple[str, float] | None:
        """The smallest torque margin of the samples so far and its joint, ``(joint, margin)``;
        ``None`` without margins (no arm with servo models)."""
        got = [(s.worst_joint, s.worst_margin) for s in self.samples if s.worst_margin is not None]
        if not got:
            return None
        joint, margin = min(got, key=lambda p: p[1])  # type: ignore[arg-type,return-value]
        return str(joint), float(margin)  # type: ignore[arg-type]

    def rate(self) -> float:
        """Achieved sampling rate so far (Hz)."""
        if len(self.samples) < 2:
            return 0.0
        return (len(self.samples) - 1) / (self.samples[-1].t - self.samples[0].t)


def _complete(q: np.ndarray | None) -> np.ndarray | None:
    """``q`` when every joint's angle is known, else ``None``."""
    return q if q is not None and np.all(np.isfinite(q)) else None
