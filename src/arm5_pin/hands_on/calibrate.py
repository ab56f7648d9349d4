"""The servo calibration session (``arm5 calibrate``): one joint's pulse stepped at a time on
the board, reference points recorded, fitted and written into the description
(:mod:`arm5_pin.hardware.calibrate` fits and writes)."""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..description.params import ArmParams
from ..hardware.calibrate import (
    COARSE_US,
    FINE_US,
    CalibrationError,
    ServoFit,
    fit_servo,
    write_servo_calibration,
)
from ..hardware.firmware_config import TICKS_PER_US
from ..hardware.servo import ServoMap

if TYPE_CHECKING:
    from ..hardware.driver import ServoDriver

log = logging.getLogger(__name__)


class CalibrationSession:
    """Steps one joint's pulse at a time on the board and records reference points.

    The pulses are sent as the joint angles the description's servo map gives them (every pulse
    of the map's range is an angle within the joint's range, and maps back to the same tick).

    Args:
        driver: An opened :class:`~arm5_pin.hardware.driver.ServoDriver` whose servos the
            description's pulse calibration drives (the Mega2560 firmware's).
        params: The arm description (its servo calibration is the one refined here).
        joints: Indices of the joints to calibrate, in order.
        say: Where messages for the person go (default: the log).
    """

    def __init__(self, driver: ServoDriver, params: ArmParams, joints: list[int], say=None) -> None:
        self.driver = driver
        self.params = params
        self.servo = ServoMap(params)
        self.joints = joints
        self.k = 0
        self.say = say or log.info
        self.points: dict[int, list[tuple[float, float]]] = {j: [] for j in joints}
        self.fits: dict[int, ServoFit] = {}
        self.pulse = 0.5 * (self.servo.min_us + self.servo.max_us)
        self.enabled = False

    @property
    def joint(self) -> int:
        return self.joints[self.k]

    def _name(self) -> str:
        return self.servo.names[self.joint]

    def start(self) -> None:
        """Enable and send the start pose: every joint in the middle of its pulse range."""
        self.driver.enable()
        self.enabled = True
        self._send(0.0)
        self.say(f"calibrating {self._name()}: pulse {self.pulse[self.joint]:.1f} us")

    def _send(self, duration: float) -> None:
        self.driver.move_to(self.servo.angle(self.pulse), duration)

    def set_pulse(self, us: float) -> float:
        """Move the current joint to ``us`` (clamped into the description's pulse range)."""
        j = self.joint
        lo, hi = float(self.servo.min_us[j]), float(self.servo.max_us[j])
        target = min(max(us, lo), hi)
        if target != us:
            self.say(f"{self._name()}: {us:.1f} us is outside the pulse range {lo:g}..{hi:g} us; stopped at {target:g}")
        step = abs(target - self.pulse[j])
        self.pulse[j] = round(target * TICKS_PER_US) / TICKS_PER_US
        speed = float(self.params.velocity_limit[j] * abs(self.servo.slope[j])) * 0.25  # a quarter of the limit
        self._send(max(0.05, step / speed))
        return self.pulse[j]

    def command(self, line: str) -> bool:
        """Run one command line; ``False`` when the session is over.

        Raises:
            CalibrationError: A command that is not understood (the session goes on).
        """
        parts = line.split("#", 1)[0].split()
        if not parts:
            return True
        cmd, rest = parts[0].lower(), parts[1:]
        j = self.joint
        steps = {"+": FINE_US, "-": -FINE_US, ">": COARSE_US, "<": -COARSE_US}
        if cmd in steps:
            self.set_pulse(self.pulse[j] + steps[cmd] * max(1, int(rest[0]) if rest else 1))
            self.say(f"{self._name()}: {self.pulse[j]:.1f} us")
        elif cmd == "goto" and len(rest) == 1:
            self.set_pulse(float(rest[0]))
            self.say(f"{self._name()}: {self.pulse[j]:.1f} us")
        elif cmd == "record" and len(rest) == 1:
            deg = float(rest[0])
            self.points[j].append((deg, float(self.pulse[j])))
            self.say(f"{self._name()}: recorded {deg:g} deg at {self.pulse[j]:.1f} us")
        elif cmd == "fit":
            self.fit()
        elif cmd == "verify" and rest:
            self.verify([float(x) for x in rest])
        elif cmd == "next":
            if self.k + 1 >= len(self.joints):
                self.say("that was the last joint")
            else:
                self.k += 1
                self.say(f"calibrating {self._name()}: pulse {self.pulse[self.joint]:.1f} us")
        elif cmd in ("write", "quit"):
            return cmd != "quit"
        else:
            raise CalibrationError("command", f"not understood: {line.strip()!r}")
        return True

    def fit(self) -> ServoFit:
        """Fit the current joint's points (refusals raise :class:`CalibrationError`)."""
        j = self.joint
        pts = self.points[j]
        spec = self.params.joints[j]
        f = fit_servo(spec.name, [a for a, _ in pts], [p for _, p in pts], (spec.limits.lower, spec.limits.upper))
        self.fits[j] = f
        self.say(f.describe())
        return f

    def verify(self, angles_deg: list[float]) -> list[tuple[float, float, float]]:
        """Move to test angles with the current joint's fit; ``(deg, wanted us, board us)`` each."""
        j = self.joint
        f = self.fits.get(j) or self.fit()
        out = []
        for deg in angles_deg:
            want = float(f.piecewise_pulse_at(math.radians(deg)))
            self.set_pulse(want)
            q = self.driver.joint_state().q_command
            board = float(self.servo.pulse_us(q)[j]) if q is not None and np.isfinite(q).all() else math.nan
            self.say(f"{self._name()}: {deg:g} deg -> {want:.1f} us (board {board:.1f}); is the joint at {deg:g} deg?")
            out.append((deg, want, board))
        return out

    def stop(self) -> None:
        """Switch the outputs off (the servos go limp)."""
        if self.enabled:
            self.driver.disable()
            self.enabled = False


def run_calibration_cli(args: argparse.Namespace) -> int:
    """``arm5 calibrate``: the session on ``--port`` with commands from ``--keys`` or stdin."""
    from ..hardware.ports import open_bridge

    src = args.write or args.params
    params = ArmParams.load(src) if src else ArmParams.default()
    names = params.joint_names
    joints: list[int] = []
    for j in args.joint or names:
        if j in names:
            joints.append(names.index(j))
        elif j.isdigit() and 1 <= int(j) <= len(names):
            joints.append(int(j) - 1)
        else:
            raise CalibrationError("joint", f"{j!r} is not a joint (names {', '.join(names)} or 1..{len(names)})")
    if args.keys:
        lines: Iterable[str] = Path(args.keys).read_text(encoding="utf-8").splitlines()
    else:
        lines = sys.stdin

    def say(msg: str) -> None:
        print(msg, flush=True)

    bridge = open_bridge(args.port, params)
    session = CalibrationSession(bridge, params, joints, say)
    wrote = False
    try:
        session.start()
        for line in lines:
            try:
                going = session.command(line)
            except CalibrationError as exc:
                say(f"refused: {exc}")
                continue
            if line.strip().lower().startswith("write"):
                if not session.fits:
                    say("nothing to write: no accepted fit")
                    continue
                if not src:
                    raise CalibrationError("write", "give the description file to update (--write FILE or --params)")
                header = args.header or str(Path(src).with_name("arm5_config.h"))
                p, h = write_servo_calibration(src, session.fits.values(), header)
                say(f"wrote {p} ({', '.join(f.joint for f in session.fits.values())}) and {h}")
                wrote = True
            if not going:
                break
    finally:
        session.stop()
        bridge.close()
    if not wrote:
        say("nothing written")
    return 0
