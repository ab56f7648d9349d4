"""The arm's description: DH rows, joint limits, servo calibration and controller settings.

One TOML file describes the arm (``data/arm5.toml`` is the paper's arm, the default). It is
the single source of truth: the URDF and the firmware's configuration header are generated
from it. Units are part of the key names in the file (``a_m``, ``alpha_deg``, ...); the objects
here hold SI values only (m, rad, s).

Example:
    >>> p = ArmParams.default()
    >>> p.n_joints, p.joint_names[0]
    (5, 'joint1')
    >>> round(float(p.dh_table[0, 2]), 3)   # d1 in metres
    0.105
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ParamsError

#: Mega2560 pins driven by a 16-bit timer's output-compare unit: pin -> (timer, channel).
SERVO_PINS: dict[int, tuple[int, str]] = {
    5: (3, "A"),
    2: (3, "B"),
    3: (3, "C"),
    6: (4, "A"),
    7: (4, "B"),
    8: (4, "C"),
}

#: Pulse widths a hobby servo accepts at all (us); calibrations must stay inside.
PULSE_RANGE_US = (400.0, 2600.0)

WATCHDOG_ACTIONS = ("hold", "release")


@dataclass(frozen=True)
class DHRow:
    """One row of a standard DH table, A = Rz(theta) Tz(d) Tx(a) Rx(alpha), in SI units.

    Attributes:
        a: Link length along x_i (m).
        alpha: Link twist about x_i (rad).
        d: Link offset along z_{i-1} (m).
        theta_offset: Constant added to the joint variable, theta = q + theta_offset (rad).
    """

    a: float
    alpha: float
    d: float
    theta_offset: float = 0.0


@dataclass(frozen=True)
class JointLimits:
    """Limits of one revolute joint.

    Attributes:
        lower: Lowest joint angle (rad).
        upper: Highest joint angle (rad).
        velocity: Largest joint speed (rad/s).
        acceleration: Largest joint acceleration (rad/s^2).
        effort: Largest torque (N m), used for the URDF only.
    """

    lower: float
    upper: float
    velocity: float
    acceleration: float
    effort: float


@dataclass(frozen=True)
class ServoCalibration:
    """Linear map between a joint angle and its servo's pulse width.

    Two calibration points: joint angle ``angle[k]`` (rad) gives pulse width ``pulse_us[k]``
    (us). A reversed servo has ``pulse_us[1] < pulse_us[0]``.

    Attributes:
        pin: Arduino Mega2560 pin number (one of :data:`SERVO_PINS`).
        angle: The two calibration angles (rad).
        pulse_us: The pulse widths at those angles (us).
    """

    pin: int
    angle: tuple[float, float]
    pulse_us: tuple[float, float]

    @property
    def us_per_rad(self) -> float:
        """Slope of the map (us/rad); negative for a reversed servo."""
        return (self.pulse_us[1] - self.pulse_us[0]) / (self.angle[1] - self.angle[0])

    def pulse_at(self, q: float) -> float:
        """Pulse width (us) for joint angle ``q`` (rad), without any range check."""
        return self.pulse_us[0] + (q - self.angle[0]) * self.us_per_rad

    def angle_at(self, pulse_us: float) -> float:
        """Joint angle (rad) for a pulse width (us), without any range check."""
        return self.angle[0] + (pulse_us - self.pulse_us[0]) / self.us_per_rad


@dataclass(frozen=True)
class JointSpec:
    """Everything known about one joint: its DH row, limits and servo."""

    name: str
    dh: DHRow
    limits: JointLimits
    servo: ServoCalibration


@dataclass(frozen=True)
class ControllerSpec:
    """Settings of the servo controller (the firmware).

    Attributes:
        baud: Serial baud rate (bit/s).
        watchdog: A setpoint stream that pauses longer than this trips the watchdog (s).
        watchdog_action: ``"hold"`` keeps the last pose, ``"release"`` stops the pulses.
    """

    baud: int = 115200
    watchdog: float = 0.25
    watchdog_action: str = "hold"


@dataclass(frozen=True)
class ArmParams:
    """A serial chain of revolute DH joints with limits and servo calibration (SI units)."""

    name: str
    joints: tuple[JointSpec, ...]
    controller: ControllerSpec = ControllerSpec()
    source: str | None = None

    # -- construction ------------------------------------------------------------------
    @classmethod
    def default(cls) -> ArmParams:
        """The paper's arm (Table 1) with hobby-servo limits, from the packaged TOML file."""
        text = resources.files("arm5_pin").joinpath("data/arm5.toml").read_text("utf-8")
        return cls.from_toml(text, source="arm5_pin/data/arm5.toml")

    @classmethod
    def load(cls, path: str | Path) -> ArmParams:
        """Read a description file.

        Raises:
            ParamsError: The file is missing, is not TOML, or a field is invalid (the error
                names the field).
        """
        path = Path(path)
        try:
            text = path.read_text("utf-8")
        except OSError as exc:
            raise ParamsError("<file>", f"cannot read: {exc.strerror}", str(path)) from exc
        return cls.from_toml(text, source=str(path))

    @classmethod
    def from_toml(cls, text: str, source: str | None = None) -> ArmParams:
        """Parse a description from TOML text."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ParamsError("<file>", f"not valid TOML: {exc}", source) from exc
        return cls.from_dict(data, source=source)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str | None = None) -> ArmParams:
        """Build from the parsed TOML structure (same keys and units as the file)."""
        return _parse(data, source)

    def with_dh(self, change: Callable[[int, DHRow], DHRow]) -> ArmParams:
        """A copy whose DH row i is ``change(i, row)`` (limits, servos and the rest unchanged).

        Example:
            >>> p = ArmParams.default().with_dh(lambda i, r: replace(r, d=0.2) if i == 0 else r)
            >>> p.joints[0].dh.d, p.joints[1].dh.a
            (0.2, 0.105)
        """
        joints = tuple(replace(j, dh=change(i, j.dh)) for i, j in enumerate(self.joints))
        return replace(self, joints=joints)

    # -- views -------------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        """Number of joints (= number of DH rows)."""
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        """Joint names in chain order."""
        return [j.name for j in self.joints]

    @property
    def dh_table(self) -> np.ndarray:
        """DH table as an ``(n, 4)`` array of rows ``(a [m], alpha [rad], d [m], theta_offset [rad])``."""
        return np.array([[j.dh.a, j.dh.alpha, j.dh.d, j.dh.theta_offset] for j in self.joints])

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits (rad)."""
        return np.array([j.limits.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits (rad)."""
        return np.array([j.limits.upper for j in self.joints])

    @property
    def velocity_limit(self) -> np.ndarray:
        """Joint speed limits (rad/s)."""
        return np.array([j.limits.velocity for j in self.joints])

    @property
    def acceleration_limit(self) -> np.ndarray:
        """Joint acceleration limits (rad/s^2)."""
        return np.array([j.limits.acceleration for j in self.joints])

    @property
    def reach(self) -> float:
        """Upper bound of the distance from the base origin to the tool (m)."""
        return float(sum(math.hypot(j.dh.a, j.dh.d) for j in self.joints))


# ------------------------------------------------------------------------------------------
# Parsing and validation
# ------------------------------------------------------------------------------------------

_TOP_KEYS = {"arm", "controller", "joints"}
_ARM_KEYS = {"name"}
_CONTROLLER_KEYS = {"baud", "watchdog_ms", "watchdog_action"}
_JOINT_REQUIRED = {
    "name",
    "a_m",
    "alpha_deg",
    "d_m",
    "lower_deg",
    "upper_deg",
    "velocity_rad_s",
    "servo",
}
_JOINT_OPTIONAL = {"theta_offset_deg": 0.0, "acceleration_rad_s2": 20.0, "effort_nm": 1.0}
_SERVO_KEYS = {"pin", "angle_deg", "pulse_us"}


def _check_keys(table: Any, field: str, required: set[str], optional: set[str], source: str | None) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ParamsError(field, f"expected a table, got {type(table).__name__}", source)
    unknown = sorted(set(table) - required - optional)
    if unknown:
        allowed = ", ".join(sorted(required | optional))
        raise ParamsError(f"{field}.{unknown[0]}" if field else unknown[0], f"unknown key (allowed: {allowed})", source)
    missing = sorted(required - set(table))
    if missing:
        raise ParamsError(f"{field}.{missing[0]}" if field else missing[0], "missing", source)
    return table


def _number(value: Any, field: str, source: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamsError(field, f"expected a number, got {value!r}", source)
    if not math.isfinite(value):
        raise ParamsError(field, f"must be finite, got {value!r}", source)
    return float(value)


def _positive(value: Any, field: str, source: str | None) -> float:
    x = _number(value, field, source)
    if x <= 0.0:
        raise ParamsError(field, f"must be > 0, got {value!r}", source)
    return x


def _pair(value: Any, field: str, source: str | None) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ParamsError(field, f"expected a list of two numbers, got {value!r}", source)
    return (_number(value[0], f"{field}[0]", source), _number(value[1], f"{field}[1]", source))


def _string(value: Any, field: str, source: str | None) -> str:
    if not isinstance(value, str) or not value:
        raise ParamsError(field, f"expected a non-empty string, got {value!r}", source)
    return value


def _parse_servo(table: Any, field: str, limits: JointLimits, source: str | None) -> ServoCalibration:
    _check_keys(table, field, _SERVO_KEYS, set(), source)
    pin = table["pin"]
    if isinstance(pin, bool) or not isinstance(pin, int) or pin not in SERVO_PINS:
        raise ParamsError(
            f"{field}.pin", f"must be one of the timer PWM pins {sorted(SERVO_PINS)}, got {pin!r}", source
        )
    angle_deg = _pair(table["angle_deg"], f"{field}.angle_deg", source)
    pulse = _pair(table["pulse_us"], f"{field}.pulse_us", source)
    if angle_deg[0] == angle_deg[1]:
        raise ParamsError(f"{field}.angle_deg", "the two calibration angles must differ", source)
    for k, p in enumerate(pulse):
        if not PULSE_RANGE_US[0] <= p <= PULSE_RANGE_US[1]:
            raise ParamsError(
                f"{field}.pulse_us[{k}]",
                f"{p} us is outside the servo range {PULSE_RANGE_US[0]:g}..{PULSE_RANGE_US[1]:g} us",
                source,
            )
    if pulse[0] == pulse[1]:
        raise ParamsError(f"{field}.pulse_us", "the two calibration pulses must differ", source)
    servo = ServoCalibration(pin=pin, angle=(math.radians(angle_deg[0]), math.radians(angle_deg[1])), pulse_us=pulse)
    for name, q in (("lower_deg", limits.lower), ("upper_deg", limits.upper)):
        p = servo.pulse_at(q)
        if not PULSE_RANGE_US[0] - 1e-9 <= p <= PULSE_RANGE_US[1] + 1e-9:
            raise ParamsError(
                f"{field}.pulse_us",
                f"the joint limit {name} = {math.degrees(q):g} deg "
                f"maps to {p:.1f} us, outside the servo range "
                f"{PULSE_RANGE_US[0]:g}..{PULSE_RANGE_US[1]:g} us",
                source,
            )
    return servo


def _parse_joint(table: Any, field: str, source: str | None) -> JointSpec:
    _check_keys(table, field, _JOINT_REQUIRED, set(_JOINT_OPTIONAL), source)
    get = {k: table.get(k, default) for k, default in _JOINT_OPTIONAL.items()}
    name = _string(table["name"], f"{field}.name", source)
    dh = DHRow(
        a=_number(table["a_m"], f"{field}.a_m", source),
        alpha=math.radians(_number(table["alpha_deg"], f"{field}.alpha_deg", source)),
        d=_number(table["d_m"], f"{field}.d_m", source),
        theta_offset=math.radians(_number(get["theta_offset_deg"], f"{field}.theta_offset_deg", source)),
    )
    lower = _number(table["lower_deg"], f"{field}.lower_deg", source)
    upper = _number(table["upper_deg"], f"{field}.upper_deg", source)
    if lower > upper:
        raise ParamsError(
            f"{field}.lower_deg", f"lower limit {lower:g} deg is above the upper limit {upper:g} deg", source
        )
    limits = JointLimits(
        lower=math.radians(lower),
        upper=math.radians(upper),
        velocity=_positive(table["velocity_rad_s"], f"{field}.velocity_rad_s", source),
        acceleration=_positive(get["acceleration_rad_s2"], f"{field}.acceleration_rad_s2", source),
        effort=_positive(get["effort_nm"], f"{field}.effort_nm", source),
    )
    servo = _parse_servo(table["servo"], f"{field}.servo", limits, source)
    return JointSpec(name=name, dh=dh, limits=limits, servo=servo)


def _parse(data: dict[str, Any], source: str | None) -> ArmParams:
    _check_keys(data, "", {"arm", "joints"}, _TOP_KEYS - {"arm", "joints"}, source)
    arm = _check_keys(data["arm"], "arm", _ARM_KEYS, set(), source)
    name = _string(arm["name"], "arm.name", source)

    ctl = _check_keys(data.get("controller", {}), "controller", set(), _CONTROLLER_KEYS, source)
    baud = ctl.get("baud", ControllerSpec.baud)
    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        raise ParamsError("controller.baud", f"expected a positive integer, got {baud!r}", source)
    watchdog = _positive(ctl.get("watchdog_ms", ControllerSpec.watchdog * 1e3), "controller.watchdog_ms", source) / 1e3
    action = ctl.get("watchdog_action", ControllerSpec.watchdog_action)
    if action not in WATCHDOG_ACTIONS:
        raise ParamsError(
            "controller.watchdog_action", f"must be one of {', '.join(WATCHDOG_ACTIONS)}, got {action!r}", source
        )
    controller = ControllerSpec(baud=baud, watchdog=watchdog, watchdog_action=action)

    rows = data["joints"]
    if not isinstance(rows, list) or not rows:
        raise ParamsError("joints", "expected at least one [[joints]] table", source)
    joints = tuple(_parse_joint(row, f"joints[{i}]", source) for i, row in enumerate(rows))

    seen: dict[str, int] = {}
    pins: dict[int, int] = {}
    for i, j in enumerate(joints):
        if j.name in seen:
            raise ParamsError(f"joints[{i}].name", f"{j.name!r} is also the name of joints[{seen[j.name]}]", source)
        seen[j.name] = i
        if j.servo.pin in pins:
            raise ParamsError(
                f"joints[{i}].servo.pin", f"pin {j.servo.pin} is also used by joints[{pins[j.servo.pin]}]", source
            )
        pins[j.servo.pin] = i
    return ArmParams(name=name, joints=joints, controller=controller, source=source)
