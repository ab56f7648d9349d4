"""The live twin: the arm as the board reports it next to the commanded arm, with the error.

Three poses of the arm exist while it moves:

* **commanded**: what the host sends (the jog loop's or the stream's setpoint);
* **reported**: what the board says it outputs (STATUS pulse widths turned back into joint
  angles by the servo calibration). The firmware ramps towards every setpoint at the joint's
  speed limit, so this lags the command a little. **A real board reports only what it
  commands**: hobby servos have no position feedback, and a servo that stalls, slips or
  cannot keep up is not seen;
* **servo** (the emulated board only): the shaft of the harness's servo model
  (:class:`ServoModel`: dead band, speed limit, first-order lag), read from the harness's
  pulse log, which is what a real shaft would roughly do.

:class:`LiveTwin` samples these (at 20 Hz or more), keeps the tracking error (commanded -
actual, where actual is the servo model when there is one, else the reported pose) and, with
an :class:`~arm5_pin.viz.ArmViewer`, shows the actual arm solid and the commanded one as a
ghost. With :meth:`LiveTwin.start` it samples in a thread of its own and draws in another,
which always draws the newest sample (older ones are skipped while the viewer is busy): the
loop that streams only hands over each setpoint (:meth:`LiveTwin.command`) and is never
slowed by the twin.

Example:
    >>> m = ServoModel(seconds_per_60deg=0.15)
    >>> round(m.speed_us_s(636.6197723675813))   # 2000 us per 180 deg
    4444
"""

from __future__ import annotations

import logging
import math
import threading
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._validate import nonnegative, positive
from ..description.params import ArmParams
from ..exceptions import InputError

if TYPE_CHECKING:
    from .driver import ServoDriver

log = logging.getLogger(__name__)

#: Clock of the emulated ATmega2560 (Hz).
F_CPU = 16_000_000


class TwinError(InputError):
    """A bad servo-model parameter or twin setting (the field is named)."""


@dataclass(frozen=True)
class ServoModel:
    """A hobby servo as the emulated board models it.

    Attributes:
        deadband_us: A new pulse within this of the servo's reference is ignored (us).
        seconds_per_60deg: Top speed, as data sheets give it (s per 60 deg).
        tau: Time constant of the first-order lag towards the reference (s).

    Parameters may come from a ``[servo_model]`` table of a TOML file
    (``deadband_us``, ``seconds_per_60deg``, ``tau_ms``) via :meth:`from_toml`.
    """

    deadband_us: float = 2.0
    seconds_per_60deg: float = 0.15
    tau: float = 0.03

    def __post_init__(self) -> None:
        nonnegative(self.deadband_us, "deadband_us", error=TwinError, unit="us")
        positive(self.seconds_per_60deg, "seconds_per_60deg", error=TwinError, unit="s")
        nonnegative(self.tau, "tau", error=TwinError, unit="s")

    @classmethod
    def from_toml(cls, path: str | Path) -> ServoModel:
        """The ``[servo_model]`` table of a TOML file (defaults for what it leaves out)."""
        data = tomllib.loads(Path(path).read_text(encoding="utf-8")).get("servo_model", {})
        unknown = set(data) - {"deadband_us", "seconds_per_60deg", "tau_ms"}
        if unknown:
            raise TwinError(f"servo_model.{sorted(unknown)[0]}", "unknown key (deadband_us, seconds_per_60deg, tau_ms)")
        kw: dict[str, float] = {}
        if "deadband_us" in data:
            kw["deadband_us"] = float(data["deadband_us"])
        if "seconds_per_60deg" in data:
            kw["seconds_per_60deg"] = float(data["seconds_per_60deg"])
        if "tau_ms" in data:
            kw["tau"] = float(data["tau_ms"]) / 1e3
        return cls(**kw)

    def speed_us_s(self, us_per_rad: float) -> float:
        """Top speed in pulse units (us/s) for a servo calibrated at ``us_per_rad``."""
        return abs(us_per_rad) * (math.pi / 3.0) / self.seconds_per_60deg

    def sim_args(self, params: ArmParams) -> tuple[str, ...]:
        """The harness's ``--servo`` arguments, one per joint (its pin and calibration)."""
        out: list[str] = []
        for j in params.joints:
            speed = self.speed_us_s(j.servo.us_per_rad)
            out += ["--servo", f"{j.servo.pin}:{self.deadband_us:g}:{speed:.6g}:{self.tau:g}"]
        return tuple(out)


class ServoTrace:
    """Reads the servo model's shaft positions from the emulated board's pulse log, incrementally.

    Args:
        path: The board's pulse file (``EmulatedBoard.pulse_file``).
        pins: Pins in joint order.
    """

    def __init__(self, path: str | Path, pins: list[int]) -> None:
        self.path = Path(path)
        self.pins = list(pins)
        self._index = {p: k for k, p in enumerate(self.pins)}
        self._offset = 0
        self._rest = b""
        self.shaft_us = np.full(len(self.pins), np.nan)
        self.time = np.full(len(self.pins), np.nan)
        self.history: list[tuple[float, int, float]] = []  # (t [s], joint, shaft [us])

    def poll(self) -> np.ndarray:
        """Read what the harness logged since the last call; the latest shaft of each joint (us)."""
        try:
            with self.path.open("rb") as f:
                f.seek(self._offset)
                chunk = f.read()
        except FileNotFoundError:
            return self.shaft_us
        self._offset += len(chunk)
        data = self._rest + chunk
        lines = data.split(b"\n")
        self._rest = lines.pop()
        for line in lines:
            if not line.startswith(b"S "):
                continue
            parts = line.split()
            if len(parts) != 4:
                continue
            k = self._index.get(int(parts[1]))
            if k is None:
                continue
            t = int(parts[2]) / F_CPU
            us = int(parts[3]) / 1000.0
            self.shaft_us[k] = us
            self.time[k] = t
            self.history.append((t, k, us))
        return self.shaft_us

    def series(self, joint: int) -> tuple[np.ndarray, np.ndarray]:
        """``(t [s], shaft [us])`` of one joint, everything read so far."""
        rows = [(t, us) for t, k, us in self.history if k == joint]
        if not rows:
            return np.zeros(0), np.zeros(0)
        a = np.array(rows)
        return a[:, 0], a[:, 1]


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
        error: ``commanded - actual`` (rad), actual = servo model if known, else reported.
    """

    t: float
    commanded: np.ndarray | None
    reported: np.ndarray | None
    servo: np.ndarray | None
    error: np.ndarray | None

    @property
    def max_error_deg(self) -> float:
        """Largest tracking error over the joints (deg; NaN when unknown)."""
        return float(np.degrees(np.max(np.abs(self.error)))) if self.error is not None else math.nan


def emulated_servos(driver: object) -> tuple[ServoTrace, object] | None:
    """The servo model of an emulated Mega2560 board behind ``driver``: its shafts' trace and the
    servo map that turns their pulse widths into angles; ``None`` for any other hardware."""
    from .bridge import ServoBridge

    if not isinstance(driver, ServoBridge) or driver.board is None or driver.board.pulse_file is None:
        return None
    return ServoTrace(driver.board.pulse_file, [j.servo.pin for j in driver.params.joints]), driver.servo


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
            model of an emulated board is read (no traffic).

    Call :meth:`command` with every pose sent, then :meth:`sample` (or run :meth:`start` /
    :meth:`stop`: threads of their own). ``samples`` keeps every sample. The twin's clock is
    the driver's (:meth:`~arm5_pin.hardware.driver.ServoDriver.clock`: an emulated board's own).
    """

    driver: ServoDriver
    viewer: object | None = None
    rate_hz: float = 25.0
    use_status: bool = True
    samples: list[TwinSample] = field(default_factory=list)

    def __post_init__(self) -> None:
        positive(self.rate_hz, "rate_hz", error=TwinError, unit="Hz")
        if self.rate_hz < 20.0:
            raise TwinError("rate_hz", f"must be at least 20 Hz, got {self.rate_hz:g}")
        self.limits = self.driver.limits
        model = emulated_servos(self.driver)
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

    def command(self, q: np.ndarray) -> None:
        """Tell the twin the pose just commanded (rad)."""
        self._commanded = np.array(q, dtype=float)

    def sample(self) -> TwinSample:
        """Read the hardware (its state, the servo model) once and update the viewer (while the
        threads run: hand the sample to the drawing thread)."""
        reported = servo = None
        if self.use_status:
            st = self.driver.joint_state()
            reported = _complete(st.q_command)
            servo = _complete(st.q_measured)
        if self.trace is not None:
            shaft = self.trace.poll().copy()
            if np.all(np.isfinite(shaft)) and np.all(shaft > 0):
                servo = self._trace_map.angle_unchecked(shaft)  # type: ignore[union-attr]
        cmd = self._commanded
        actual = servo if servo is not None else reported
        error = cmd - actual if cmd is not None and actual is not None else None
        s = TwinSample(self.clock() - self._t0, cmd, reported, servo, error)
        self.samples.append(s)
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

    def rate(self) -> float:
        """Achieved sampling rate so far (Hz)."""
        if len(self.samples) < 2:
            return 0.0
        return (len(self.samples) - 1) / (self.samples[-1].t - self.samples[0].t)


def _complete(q: np.ndarray | None) -> np.ndarray | None:
    """``q`` when every joint's angle is known, else ``None``."""
    return q if q is not None and np.all(np.isfinite(q)) else None
