"""The emulated board's servo model: hobby servos as the harness models them, and their shafts read
back from the board's pulse log.

:class:`ServoModel` (dead band, speed limit, first-order lag) gives the emulated Mega2560's
harness its ``--servo`` arguments (:meth:`ServoModel.sim_args`); :class:`ServoTrace` reads the
shaft positions the harness logs, incrementally; :func:`emulated_servos` finds them behind a
driver. The live twin (:mod:`arm5_pin.hands_on.twin`) compares these shafts with the commanded
arm.

Example:
    >>> m = ServoModel(seconds_per_60deg=0.15)
    >>> round(m.speed_us_s(636.6197723675813))   # 2000 us per 180 deg
    4444
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._validate import nonnegative, positive
from ..description.params import ArmParams
from ..exceptions import InputError

__all__ = ["F_CPU", "ServoModel", "ServoTrace", "TwinError", "emulated_servos"]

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


def emulated_servos(driver: object) -> tuple[ServoTrace, object] | None:
    """The servo model of an emulated Mega2560 board behind ``driver``: its shafts' trace and the
    servo map that turns their pulse widths into angles; ``None`` for any other hardware."""
    from .bridge import ServoBridge

    if not isinstance(driver, ServoBridge) or driver.board is None or driver.board.pulse_file is None:
        return None
    return ServoTrace(driver.board.pulse_file, [j.servo.pin for j in driver.params.joints]), driver.servo
