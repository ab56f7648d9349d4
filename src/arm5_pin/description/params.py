"""The arm's description: DH rows or a URDF, joint limits, the tool, servo calibration, controller.

One TOML file describes the arm (``data/arm5.toml`` is the paper's arm, the default). It is
the single source of truth: the URDF and the firmware's configuration header are generated
from it. Units are part of the key names in the file (``a_m``, ``alpha_deg``, ...); the objects
here hold SI values only (m, rad, s).

The geometry comes from one of two places:

* ``[[joints]]`` rows with a DH row each (``a_m``, ``alpha_deg``, ``d_m``,
  ``theta_offset_deg``), limits and, optionally, a ``[joints.servo]`` calibration;
* a ``[urdf]`` section: ``file = "my_arm.urdf"`` (relative to the TOML file), ``tip``,
  ``base``, ``locked`` (a table joint -> value in rad or m, or a list of joint names locked at
  their neutral value), ``package_dirs`` and ``meshes`` (``"check"``, the default, or
  ``"ignore"`` to read the kinematics of a URDF whose meshes are not at hand), ``srdf`` (an SRDF
  file whose ``disable_collisions`` pairs the self-collision check leaves out, relative to the
  TOML file, or ``false``; default: the one beside the URDF, if any); names and
  limits then come from the URDF (see :mod:`arm5_pin.description.urdf_source`), servos from ``[servos.<joint>]`` tables.

Optional sections for either: ``[limits.<joint>]`` overrides (``lower_deg``/``upper_deg``, or
``_m`` for prismatic joints, ``velocity_rad_s``/``velocity_m_s``, ``acceleration_rad_s2``/
``acceleration_m_s2``, ``effort_nm``), ``[tool]`` (the tool centre point: ``name``,
``xyz_m``, ``rpy_deg`` relative to the tip frame, ``approach_axis``, the tool frame's axis
that ``position+axis`` IK points, default z, and the payload ``payload_kg``, ``payload_com_m`` in
the tool frame), ``[power]`` (the servo supply: ``voltage_v``, ``current_a``, see
:mod:`.servos`) and ``[controller]``. DH rows may carry ``[joints.inertial]`` (mass, centre of mass
and inertia of the link, see :mod:`.inertial`; else the generated URDF's estimate), and servo
tables (``[joints.servo]``, ``[servos.<joint>]``) a servo model: ``model = "MG996R"`` from the
catalogue with ``voltage_v``, or a ``[.model]`` table of its values (:mod:`.servos`); a
``[servos.<joint>]`` table may hold the model alone, or describe a serial bus servo (``bus =
"feetech"``, ``id``, ``model``, ``direction``, ``zero_tick``, ``min_tick``/``max_tick``, with the
bus in ``[bus]``: see :mod:`.bus`). Servo calibrations are needed
only by the bridge and the firmware: pure kinematics works without them, and reading a
missing :attr:`JointSpec.servo` (a :class:`Missing`) raises a
:class:`~arm5_pin.exceptions.ParamsError` that says what is missing and who needs it.

Example:
    >>> p = ArmParams.default()
    >>> p.n_joints, p.joint_names[0]
    (5, 'joint1')
    >>> round(float(p.dh_table[0, 2]), 3)   # d1 in metres
    0.105
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ParamsError
from .bus import BusServo, BusSpec, check_limits_in_range, parse_bus, parse_bus_servo
from .inertial import Inertial, check_mass, parse_inertial
from .piecewise import piecewise_inverse, piecewise_linear
from .servos import MODEL_KEYS, PowerSpec, ServoModel, parse_power, parse_servo_model
from .srdf import Srdf, srdf_for
from .urdf_source import ACCELERATION_PER_VELOCITY, UrdfChain, load_urdf

#: Base and tip frame names of the URDF generated from DH rows (:mod:`.urdf`).
GENERATED_BASE = "base_link"
GENERATED_TIP = "tool0"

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

_NO_POWER = PowerSpec()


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
    """Piecewise-linear map between a joint angle and its servo's pulse width.

    Two or more calibration points: joint angle ``angle[k]`` (rad) gives pulse width
    ``pulse_us[k]`` (us). The angles are sorted ascending and the pulses run strictly one way
    with them (up, or down for a reversed servo), so the map is monotonic and has an exact
    inverse. Between two points the map is the straight line through them; outside the
    outermost points it extends the first or last segment. With two points it is the line
    through them.

    Attributes:
        pin: Arduino Mega2560 pin number (one of :data:`SERVO_PINS`).
        angle: The calibration angles (rad), ascending.
        pulse_us: The pulse widths at those angles (us).

    Example:
        >>> import math
        >>> c = ServoCalibration(2, (0.0, math.pi / 2, math.pi), (500.0, 1400.0, 2500.0))
        >>> c.pulse_at(math.pi / 4), c.angle_at(1400.0) == math.pi / 2
        (950.0, True)
    """

    pin: int
    angle: tuple[float, ...]
    pulse_us: tuple[float, ...]

    @property
    def us_per_rad(self) -> float:
        """Slope of the line through the outermost points (us/rad); negative for a reversed servo."""
        return (self.pulse_us[-1] - self.pulse_us[0]) / (self.angle[-1] - self.angle[0])

    @property
    def segment_slopes(self) -> tuple[float, ...]:
        """Slope of each segment between neighbouring points (us/rad)."""
        a, p = self.angle, self.pulse_us
        return tuple((p[k + 1] - p[k]) / (a[k + 1] - a[k]) for k in range(len(a) - 1))

    @property
    def max_us_per_rad(self) -> float:
        """The steepest segment's |slope| (us/rad)."""
        return max(abs(s) for s in self.segment_slopes)

    def pulse_at(self, q: float) -> float:
        """Pulse width (us) for joint angle ``q`` (rad), without any range check
        (:func:`~arm5_pin.description.piecewise.piecewise_linear`)."""
        return float(piecewise_linear(q, np.array(self.angle), np.array(self.pulse_us)))

    def angle_at(self, pulse_us: float) -> float:
        """Joint angle (rad) for a pulse width (us), without any range check (the exact inverse)."""
        return float(piecewise_inverse(pulse_us, np.array(self.angle), np.array(self.pulse_us)))


class Missing:
    """Stands for a part of a joint's description that is not given (a DH row, a servo).

    It is falsy, and reading any attribute raises a :class:`ParamsError` that says what is
    missing and who needs it, so that code written for complete descriptions fails with a
    clear message instead of an ``AttributeError`` on ``None``.
    """

    __slots__ = ("field", "message")

    def __init__(self, field: str, message: str) -> None:
        object.__setattr__(self, "field", field)
        object.__setattr__(self, "message", message)

    def __getattr__(self, name: str) -> Any:
        raise ParamsError(self.field, self.message)

    def __bool__(self) -> bool:
        return False

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Missing) and other.field == self.field

    def __hash__(self) -> int:
        return hash(self.field)

    def __repr__(self) -> str:
        return f"Missing({self.field!r})"


def missing_dh(joint: str) -> Missing:
    """The DH row of a joint of an arm described by a URDF."""
    return Missing(
        f"{joint}.dh", "the arm is described by a URDF, not by DH rows (`arm5 dh FILE.urdf` extracts a table)"
    )


def missing_servo(joint: str) -> Missing:
    """The servo calibration of a joint whose description has none."""
    return Missing(
        f"{joint}.servo",
        "missing: the bridge and the firmware need a servo calibration (pin, angle_deg, pulse_us) for every "
        "joint ([joints.servo] or [servos.<joint>] in the description)",
    )


@dataclass(frozen=True)
class JointSpec:
    """Everything known about one joint: its DH row, limits and servo.

    Attributes:
        name: Joint name.
        dh: The DH row, or a :class:`Missing` (falsy; reading it raises) for a URDF arm.
        limits: Position (rad or m), velocity, acceleration and effort limits.
        servo: The servo calibration, or a :class:`Missing` when the description has none
            (pure kinematics needs none; the bridge and firmware do).
        type: ``"revolute"`` or ``"prismatic"``.
        origin: Where each limit came from: pairs (``"lower"``, ``"upper"``, ``"velocity"``,
            ``"acceleration"``, ``"effort"``) -> ``"URDF"``, ``"description"`` (the TOML file,
            ``[[joints]]`` or ``[limits.<joint>]``) or ``"default"`` (see :attr:`limit_origin`).
        inertial: The link's mass, centre of mass and inertia from ``[joints.inertial]``; ``None``:
            the generated URDF's estimate (DH rows) or the URDF's own ``<inertial>``.
        servo_model: The servo's torque-speed and current model (:class:`~.servos.ServoModel`), or
            ``None`` when the description names none (then no torque check for this joint).
        bus_servo: The joint's bus servo (``[servos.<joint>]`` with ``bus = ...``, see
            :mod:`.bus`), or ``None``.
    """

    name: str
    dh: DHRow | Missing
    limits: JointLimits
    servo: ServoCalibration | Missing
    type: str = "revolute"
    origin: tuple[tuple[str, str], ...] = dataclasses.field(default=(), compare=False, repr=False)
    inertial: Inertial | None = None
    servo_model: ServoModel | None = None
    bus_servo: BusServo | None = None

    def limit_origin(self, limit: str) -> str:
        """Where limit ``limit`` (``"lower"``, ..., ``"effort"``) came from; ``"description"`` when unrecorded."""
        return dict(self.origin).get(limit, "description")


@dataclass(frozen=True)
class ToolSpec:
    """The tool centre point (TCP) relative to the arm's tip frame, and its approach axis.

    Attributes:
        name: Name of the tool frame added at the tip (only when :attr:`offset` is set).
        xyz: Translation of the tool frame in the tip frame (m).
        rpy: Roll, pitch, yaw of the tool frame in the tip frame (rad, URDF convention).
        approach_axis: Unit vector, in the tool frame, that ``position+axis`` IK points
            along the wanted approach direction (default z).
        offset: Whether an offset was given (then :attr:`name` is the arm's tool frame).
        payload_mass: Mass carried at the tool (kg), ``payload_kg`` in the file.
        payload_com: The payload's centre of mass in the tool frame (m), ``payload_com_m``.
    """

    name: str = "tcp"
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    approach_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    offset: bool = False
    payload_mass: float = 0.0
    payload_com: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def transform(self) -> np.ndarray:
        """4x4 pose of the tool frame in the tip frame (m)."""
        r, p, y = self.rpy
        cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
        T = np.eye(4)
        T[:3, :3] = np.array(
            [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ]
        )
        T[:3, 3] = self.xyz
        return T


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
    """A serial arm: DH rows or a URDF chain, limits, tool, servo calibration (SI units).

    Attributes:
        name: The arm's name.
        joints: One :class:`JointSpec` per joint, base to tip.
        controller: Settings of the servo firmware.
        source: The file the description came from.
        urdf: The URDF chain when the geometry comes from a URDF (else ``None``).
        tool: The tool centre point and approach axis.
        srdf: The self-collision pairs an SRDF disables (a URDF arm's; ``None``: no SRDF).
        power: The servo supply (``[power]``: voltage and rated current).
        bus: The servos' serial bus (``[bus]``: port, baud, timeout); ``None`` without a section.
    """

    name: str
    joints: tuple[JointSpec, ...]
    controller: ControllerSpec = ControllerSpec()
    source: str | None = None
    urdf: UrdfChain | None = None
    tool: ToolSpec = ToolSpec()
    srdf: Srdf | None = None
    power: PowerSpec = _NO_POWER
    bus: BusSpec | None = None

    # -- construction ------------------------------------------------------------------
    @classmethod
    def default(cls) -> ArmParams:
        """The paper's arm (Table 1) with hobby-servo limits, from the packaged TOML file."""
        text = resources.files("arm5_pin").joinpath("data/arm5.toml").read_text("utf-8")
        return cls.from_toml(text, source="arm5_pin/data/arm5.toml")

    @classmethod
    def load(cls, path: str | Path) -> ArmParams:
        """Read a description file: TOML (DH rows or ``[urdf]``), or a ``.urdf`` itself.

        A URDF file is read as ``[urdf] file = path`` with every default (tip: its only leaf).

        Raises:
            ParamsError: The file is missing, is not TOML, or a field is invalid (the error
                names the field).
        """
        path = Path(path)
        if path.suffix.lower() in (".urdf", ".xml"):
            return cls.from_urdf(path)
        try:
            text = path.read_text("utf-8")
        except OSError as exc:
            raise ParamsError("<file>", f"cannot read: {exc.strerror}", str(path)) from exc
        return cls.from_toml(text, source=str(path))

    @classmethod
    def from_toml(cls, text: str, source: str | None = None) -> ArmParams:
        """Parse a description from TOML text (relative paths are relative to ``source``'s folder)."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ParamsError("<file>", f"not valid TOML: {exc}", source) from exc
        return cls.from_dict(data, source=source)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str | None = None) -> ArmParams:
        """Build from the parsed TOML structure (same keys and units as the file)."""
        return _parse(data, source)

    @classmethod
    def from_urdf(
        cls,
        source: str | Path,
        *,
        tip: str | None = None,
        base: str | None = None,
        locked: Mapping[str, float | None] | Iterable[str] | None = None,
        package_dirs: Sequence[str | Path] | None = None,
        tool: ToolSpec | None = None,
        name: str | None = None,
        meshes: str = "check",
        srdf: str | Path | bool | None = None,
    ) -> ArmParams:
        """A description of the chain of a URDF (a path or the text), see :func:`load_urdf`.

        Names and limits come from the URDF; the acceleration limits are
        :data:`~arm5_pin.description.urdf_source.ACCELERATION_PER_VELOCITY` times the velocity
        limits; no servo calibration. ``srdf``: an SRDF file whose ``disable_collisions`` pairs
        the self-collision check leaves out; ``None`` looks for one beside the URDF file
        (:func:`~arm5_pin.description.srdf.find_srdf`), ``False`` uses none.

        Raises:
            SrdfError: The SRDF is missing, not XML, or names a link the URDF does not have.
        """
        chain = load_urdf(source, tip=tip, base=base, locked=locked, package_dirs=package_dirs, meshes=meshes)
        params = _from_chain(chain, name or chain.name, chain.path, tool or ToolSpec(), {}, {})
        return replace(params, srdf=srdf_for(srdf, chain.path, chain.text, chain.name))

    def with_dh(self, change: Callable[[int, DHRow], DHRow]) -> ArmParams:
        """A copy whose DH row i is ``change(i, row)`` (limits, servos and the rest unchanged).

        Example:
            >>> p = ArmParams.default().with_dh(lambda i, r: replace(r, d=0.2) if i == 0 else r)
            >>> p.joints[0].dh.d, p.joints[1].dh.a
            (0.2, 0.105)
        """
        joints = tuple(replace(j, dh=change(i, j.dh)) for i, j in enumerate(self.joints))
        return replace(self, joints=joints)

    def with_payload(self, mass_kg: float, com_m: Sequence[float] = (0.0, 0.0, 0.0)) -> ArmParams:
        """A copy carrying ``mass_kg`` (kg) at the tool, its centre of mass at ``com_m`` (m, tool frame).

        Example:
            >>> ArmParams.default().with_payload(0.1).tool.payload_mass
            0.1
        """
        mass = check_mass(mass_kg, "payload_kg", None)
        com = _vector3(list(com_m), "payload_com_m", None)
        return replace(self, tool=replace(self.tool, payload_mass=mass, payload_com=com))

    # -- views -------------------------------------------------------------------------
    @property
    def servo_models(self) -> list[ServoModel | None]:
        """Each joint's servo model (``None`` where the description names none)."""
        return [j.servo_model for j in self.joints]

    @property
    def has_servo_models(self) -> bool:
        """Whether any joint has a servo model (then motions are checked for torque)."""
        return any(j.servo_model is not None for j in self.joints)

    @property
    def n_joints(self) -> int:
        """Number of joints (= number of DH rows)."""
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        """Joint names in chain order."""
        return [j.name for j in self.joints]

    @property
    def has_dh(self) -> bool:
        """Whether the geometry is a DH table (not a URDF)."""
        return self.urdf is None and all(isinstance(j.dh, DHRow) for j in self.joints)

    @property
    def has_servos(self) -> bool:
        """Whether every joint has a servo calibration (what the bridge and firmware need)."""
        return all(isinstance(j.servo, ServoCalibration) for j in self.joints)

    @property
    def has_bus_servos(self) -> bool:
        """Whether the joints are driven by bus servos (``[servos.<joint>]`` with ``bus = ...``)."""
        return bool(self.joints) and all(j.bus_servo is not None for j in self.joints)

    @property
    def bus_kind(self) -> str | None:
        """The kind of bus the servos are on (``"feetech"``), or ``None`` for PWM servos."""
        return self.joints[0].bus_servo.bus if self.has_bus_servos else None  # type: ignore[union-attr]

    def require_servos(self) -> None:
        """Raise :class:`ParamsError` naming the first joint without a servo calibration."""
        for j in self.joints:
            if isinstance(j.servo, Missing):
                raise ParamsError(j.servo.field, j.servo.message, self.source)

    @property
    def base_frame(self) -> str:
        """Name of the arm's base frame (``base_link`` for a URDF generated from DH rows)."""
        return self.urdf.base if self.urdf is not None else GENERATED_BASE

    @property
    def tip_frame(self) -> str:
        """Name of the chain's last frame (``tool0`` for DH rows, the URDF's tip otherwise)."""
        return self.urdf.tip if self.urdf is not None else GENERATED_TIP

    @property
    def tool_frame(self) -> str:
        """The frame FK and IK are about: :attr:`ToolSpec.name` with a tool offset, else the tip."""
        return self.tool.name if self.tool.offset else self.tip_frame

    @property
    def dh_table(self) -> np.ndarray:
        """DH table as an ``(n, 4)`` array of rows ``(a [m], alpha [rad], d [m], theta_offset [rad])``.

        Raises:
            ParamsError: The arm is described by a URDF.
        """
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
        tool = math.hypot(*self.tool.xyz) if self.tool.offset else 0.0
        if self.urdf is not None:
            return self.urdf.reach + tool
        return float(sum(math.hypot(j.dh.a, j.dh.d) for j in self.joints)) + tool


# ------------------------------------------------------------------------------------------
# Parsing and validation
# ------------------------------------------------------------------------------------------

_TOP_KEYS = {"arm", "controller", "joints", "urdf", "tool", "limits", "servos", "power", "bus"}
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
}
_JOINT_OPTIONAL = {
    "theta_offset_deg": 0.0,
    "acceleration_rad_s2": 20.0,
    "effort_nm": 1.0,
    "servo": None,
    "inertial": None,
}
_URDF_KEYS = {"file", "tip", "base", "locked", "package_dirs", "meshes", "srdf"}
_TOOL_KEYS = {"name", "xyz_m", "rpy_deg", "approach_axis", "payload_kg", "payload_com_m"}
_LIMIT_KEYS_REVOLUTE = {"lower_deg", "upper_deg", "velocity_rad_s", "acceleration_rad_s2", "effort_nm"}
_LIMIT_KEYS_PRISMATIC = {"lower_m", "upper_m", "velocity_m_s", "acceleration_m_s2", "effort_n"}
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


def _points(value: Any, field: str, source: str | None) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) < 2:
        raise ParamsError(field, f"expected a list of two or more numbers, got {value!r}", source)
    return tuple(_number(v, f"{field}[{k}]", source) for k, v in enumerate(value))


def _string(value: Any, field: str, source: str | None) -> str:
    if not isinstance(value, str) or not value:
        raise ParamsError(field, f"expected a non-empty string, got {value!r}", source)
    return value


def _servo_parts(
    table: Any, field: str, limits: JointLimits, power: PowerSpec, source: str | None
) -> tuple[ServoCalibration | None, ServoModel | None]:
    """A servo table: its calibration (``pin``, ``angle_deg``, ``pulse_us``; all or none when a model is
    given) and its model (``model``, ``voltage_v``)."""
    _check_keys(table, field, set(), _SERVO_KEYS | MODEL_KEYS, source)
    model = parse_servo_model(table, field, power, source)
    calibration = {k: v for k, v in table.items() if k not in MODEL_KEYS}
    if model is not None and not calibration:
        return None, model
    return _parse_servo(calibration, field, limits, source), model


def _parse_servo(table: Any, field: str, limits: JointLimits, source: str | None) -> ServoCalibration:
    _check_keys(table, field, _SERVO_KEYS, set(), source)
    pin = table["pin"]
    if isinstance(pin, bool) or not isinstance(pin, int) or pin not in SERVO_PINS:
        raise ParamsError(
            f"{field}.pin", f"must be one of the timer PWM pins {sorted(SERVO_PINS)}, got {pin!r}", source
        )
    angle_deg = _points(table["angle_deg"], f"{field}.angle_deg", source)
    pulse = _points(table["pulse_us"], f"{field}.pulse_us", source)
    if len(pulse) != len(angle_deg):
        raise ParamsError(
            f"{field}.pulse_us",
            f"{len(pulse)} pulses for {len(angle_deg)} calibration angles: give one pulse per angle",
            source,
        )
    if len(angle_deg) == 2 and angle_deg[0] == angle_deg[1]:
        raise ParamsError(f"{field}.angle_deg", "the two calibration angles must differ", source)
    da = [y - x for x, y in zip(angle_deg, angle_deg[1:], strict=False)]
    if not (all(d > 0 for d in da) or all(d < 0 for d in da)):
        raise ParamsError(
            f"{field}.angle_deg",
            f"the calibration angles must be strictly ascending (or descending), got {list(angle_deg)}",
            source,
        )
    for k, p in enumerate(pulse):
        if not PULSE_RANGE_US[0] <= p <= PULSE_RANGE_US[1]:
            raise ParamsError(
                f"{field}.pulse_us[{k}]",
                f"{p} us is outside the servo range {PULSE_RANGE_US[0]:g}..{PULSE_RANGE_US[1]:g} us",
                source,
            )
    if len(pulse) == 2 and pulse[0] == pulse[1]:
        raise ParamsError(f"{field}.pulse_us", "the two calibration pulses must differ", source)
    if da[0] < 0:
        angle_deg, pulse = angle_deg[::-1], pulse[::-1]
    dp = [y - x for x, y in zip(pulse, pulse[1:], strict=False)]
    if not (all(d > 0 for d in dp) or all(d < 0 for d in dp)):
        raise ParamsError(
            f"{field}.pulse_us",
            f"not monotonic: the pulses {list(pulse)} at {list(angle_deg)} deg must all grow (or all shrink) "
            "with the angle",
            source,
        )
    servo = ServoCalibration(pin=pin, angle=tuple(math.radians(a) for a in angle_deg), pulse_us=tuple(pulse))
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


def _parse_joint(table: Any, field: str, source: str | None, power: PowerSpec = _NO_POWER) -> JointSpec:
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
    servo, model = (
        (None, None) if get["servo"] is None else _servo_parts(get["servo"], f"{field}.servo", limits, power, source)
    )
    inertial = None if get["inertial"] is None else parse_inertial(get["inertial"], f"{field}.inertial", source)
    origin = (
        ("lower", "description"),
        ("upper", "description"),
        ("velocity", "description"),
        ("acceleration", "description" if "acceleration_rad_s2" in table else "default"),
        ("effort", "description" if "effort_nm" in table else "default"),
    )
    return JointSpec(
        name=name,
        dh=dh,
        limits=limits,
        servo=servo if servo is not None else missing_servo(name),
        origin=origin,
        inertial=inertial,
        servo_model=model,
    )


def _vector3(value: Any, field: str, source: str | None) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise ParamsError(field, f"expected a list of three numbers, got {value!r}", source)
    x, y, z = (_number(v, f"{field}[{k}]", source) for k, v in enumerate(value))
    return (x, y, z)


def _parse_tool(table: Any, source: str | None) -> ToolSpec:
    if table is None:
        return ToolSpec()
    _check_keys(table, "tool", set(), _TOOL_KEYS, source)
    name = _string(table.get("name", ToolSpec.name), "tool.name", source)
    xyz = _vector3(table.get("xyz_m", [0.0, 0.0, 0.0]), "tool.xyz_m", source)
    rpy = tuple(math.radians(v) for v in _vector3(table.get("rpy_deg", [0.0, 0.0, 0.0]), "tool.rpy_deg", source))
    axis = np.array(_vector3(table.get("approach_axis", [0.0, 0.0, 1.0]), "tool.approach_axis", source))
    norm = float(np.linalg.norm(axis))
    if norm < 1e-9:
        raise ParamsError("tool.approach_axis", f"must be a nonzero vector, got {axis.tolist()}", source)
    axis = axis / norm
    offset = "xyz_m" in table or "rpy_deg" in table or "name" in table
    payload = check_mass(table.get("payload_kg", 0.0), "tool.payload_kg", source)
    payload_com = _vector3(table.get("payload_com_m", [0.0, 0.0, 0.0]), "tool.payload_com_m", source)
    return ToolSpec(
        name=name,
        xyz=xyz,
        rpy=(rpy[0], rpy[1], rpy[2]),
        approach_axis=(float(axis[0]), float(axis[1]), float(axis[2])),
        offset=offset,
        payload_mass=payload,
        payload_com=payload_com,
    )


def _per_joint(
    joints: list[JointSpec], table: Any, section: str, source: str | None
) -> Iterator[tuple[int, str, Any, str]]:
    """The ``[<section>.<joint>]`` tables: (joint index, joint name, entry, field name) each,
    checked to be tables of named joints."""
    if not isinstance(table, dict):
        raise ParamsError(section, f"expected tables [{section}.<joint>], got {table!r}", source)
    index = {j.name: i for i, j in enumerate(joints)}
    for name, entry in table.items():
        field = f"{section}.{name}"
        if name not in index:
            raise ParamsError(field, f"no joint named {name!r} (joints: {', '.join(index)})", source)
        yield index[name], name, entry, field


def _apply_limits(joints: list[JointSpec], table: Any, source: str | None) -> list[JointSpec]:
    """``[limits.<joint>]`` overrides."""
    if table is None:
        return joints
    for i, _name, entry, field in _per_joint(joints, table, "limits", source):
        prismatic = joints[i].type == "prismatic"
        keys = _LIMIT_KEYS_PRISMATIC if prismatic else _LIMIT_KEYS_REVOLUTE
        _check_keys(entry, field, set(), keys, source)
        lim = joints[i].limits
        conv = (lambda x: x) if prismatic else math.radians
        lo_key, hi_key = ("lower_m", "upper_m") if prismatic else ("lower_deg", "upper_deg")
        lower = conv(_number(entry[lo_key], f"{field}.{lo_key}", source)) if lo_key in entry else lim.lower
        upper = conv(_number(entry[hi_key], f"{field}.{hi_key}", source)) if hi_key in entry else lim.upper
        if lower > upper:
            raise ParamsError(f"{field}.{lo_key}", f"lower limit {lower:g} is above the upper limit {upper:g}", source)
        v_key, a_key, e_key = (
            ("velocity_m_s", "acceleration_m_s2", "effort_n")
            if prismatic
            else ("velocity_rad_s", "acceleration_rad_s2", "effort_nm")
        )
        lim = JointLimits(
            lower=lower,
            upper=upper,
            velocity=_positive(entry[v_key], f"{field}.{v_key}", source) if v_key in entry else lim.velocity,
            acceleration=_positive(entry[a_key], f"{field}.{a_key}", source) if a_key in entry else lim.acceleration,
            effort=_positive(entry[e_key], f"{field}.{e_key}", source) if e_key in entry else lim.effort,
        )
        given = {
            "lower": lo_key in entry,
            "upper": hi_key in entry,
            "velocity": v_key in entry,
            "acceleration": a_key in entry,
            "effort": e_key in entry,
        }
        origin = tuple((k, "description" if given[k] else o) for k, o in joints[i].origin) or tuple(
            (k, "description") for k in given
        )
        joints[i] = replace(joints[i], limits=lim, origin=origin)
    return joints


def _apply_servos(
    joints: list[JointSpec], table: Any, source: str | None, power: PowerSpec = _NO_POWER
) -> list[JointSpec]:
    """``[servos.<joint>]`` calibrations and servo models."""
    if table is None:
        return joints
    for i, name, entry, field in _per_joint(joints, table, "servos", source):
        if isinstance(entry, dict) and "bus" in entry:
            bus_servo = parse_bus_servo(entry, field, source)
            model = parse_servo_model({k: entry[k] for k in MODEL_KEYS if k in entry}, field, power, source)
            check_limits_in_range(bus_servo, joints[i].limits.lower, joints[i].limits.upper, field, source)
            joints[i] = replace(joints[i], bus_servo=bus_servo, servo_model=model)
            continue
        calibration, model = _servo_parts(entry, field, joints[i].limits, power, source)
        if calibration is not None:
            if isinstance(joints[i].servo, ServoCalibration):
                raise ParamsError(field, f"joint {name!r} has a [joints.servo] calibration already", source)
            joints[i] = replace(joints[i], servo=calibration)
        if model is not None:
            if joints[i].servo_model is not None:
                raise ParamsError(
                    f"{field}.model", f"joint {name!r} has a servo model in [joints.servo] already", source
                )
            joints[i] = replace(joints[i], servo_model=model)
    return joints


def _from_chain(
    chain: UrdfChain,
    name: str,
    source: str | None,
    tool: ToolSpec,
    limits: Any,
    servos: Any,
    power: PowerSpec = _NO_POWER,
) -> ArmParams:
    joints = [
        JointSpec(
            name=j.name,
            dh=missing_dh(j.name),
            servo=missing_servo(j.name),
            limits=JointLimits(
                lower=j.lower,
                upper=j.upper,
                velocity=j.velocity,
                acceleration=ACCELERATION_PER_VELOCITY * j.velocity,
                effort=j.effort if j.effort > 0.0 else 1.0,
            ),
            type=j.type,
            origin=tuple(
                (k, "default" if k in j.defaulted or k == "acceleration" else "URDF")
                for k in ("lower", "upper", "velocity", "acceleration", "effort")
            ),
        )
        for j in chain.joints
    ]
    joints = _apply_servos(_apply_limits(joints, limits, source), servos, source, power)
    return ArmParams(name=name, joints=tuple(joints), source=source, urdf=chain, tool=tool, power=power)


def _parse_urdf_section(table: Any, source: str | None) -> UrdfChain:
    _check_keys(table, "urdf", {"file"}, _URDF_KEYS - {"file"}, source)
    folder = Path(source).parent if source else Path.cwd()
    file = folder / _string(table["file"], "urdf.file", source)
    tip = _string(table["tip"], "urdf.tip", source) if "tip" in table else None
    base = _string(table["base"], "urdf.base", source) if "base" in table else None
    locked_raw = table.get("locked")
    locked: dict[str, float | None] | None = None
    if isinstance(locked_raw, dict):
        locked = {k: _number(v, f"urdf.locked.{k}", source) for k, v in locked_raw.items()}
    elif isinstance(locked_raw, list):
        locked = {_string(v, f"urdf.locked[{k}]", source): None for k, v in enumerate(locked_raw)}
    elif locked_raw is not None:
        raise ParamsError("urdf.locked", f"expected a table joint = value or a list of joint names, got {locked_raw!r}")
    dirs_raw = table.get("package_dirs", [])
    if not isinstance(dirs_raw, list):
        raise ParamsError("urdf.package_dirs", f"expected a list of folders, got {dirs_raw!r}", source)
    dirs = [folder / _string(d, f"urdf.package_dirs[{k}]", source) for k, d in enumerate(dirs_raw)]
    meshes = table.get("meshes", "check")
    if meshes not in ("check", "ignore"):
        raise ParamsError("urdf.meshes", f'expected "check" or "ignore", got {meshes!r}', source)
    if not file.is_file():
        raise ParamsError("urdf.file", f"no such file: {str(file)!r}", source)
    return load_urdf(file, tip=tip, base=base, locked=locked, package_dirs=dirs, meshes=meshes)


def _parse(data: dict[str, Any], source: str | None) -> ArmParams:
    if "urdf" in data and "joints" in data:
        raise ParamsError("urdf", "give either [[joints]] DH rows or a [urdf] section, not both", source)
    if "urdf" not in data and "joints" not in data:
        raise ParamsError("joints", "missing: give [[joints]] DH rows or a [urdf] section", source)
    _check_keys(data, "", {"arm"}, _TOP_KEYS - {"arm"}, source)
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

    tool = _parse_tool(data.get("tool"), source)
    power = parse_power(data.get("power"), source)
    bus = parse_bus(data.get("bus"), source)
    if "urdf" in data:
        chain = _parse_urdf_section(data["urdf"], source)
        params = _from_chain(chain, name, source, tool, data.get("limits"), data.get("servos"), power)
        srdf = data["urdf"].get("srdf")  # a file relative to the description, or false (none)
        if srdf is not None and not isinstance(srdf, str | bool):
            raise ParamsError("urdf.srdf", f"expected a file name or false, got {srdf!r}", source)
        if isinstance(srdf, str):
            srdf = (Path(source).parent if source else Path.cwd()) / _string(srdf, "urdf.srdf", source)
        params = replace(params, srdf=srdf_for(srdf, chain.path, chain.text, chain.name))
        joints = params.joints
    else:
        rows = data["joints"]
        if not isinstance(rows, list) or not rows:
            raise ParamsError("joints", "expected at least one [[joints]] table", source)
        parsed = [_parse_joint(row, f"joints[{i}]", source, power) for i, row in enumerate(rows)]
        limited = _apply_limits(parsed, data.get("limits"), source)
        joints = tuple(_apply_servos(limited, data.get("servos"), source, power))
        params = ArmParams(name=name, joints=joints, source=source, tool=tool, power=power)

    seen: dict[str, int] = {}
    pins: dict[int, int] = {}
    for i, j in enumerate(joints):
        if j.name in seen:
            raise ParamsError(f"joints[{i}].name", f"{j.name!r} is also the name of joints[{seen[j.name]}]", source)
        seen[j.name] = i
        if not isinstance(j.servo, ServoCalibration):
            continue
        if j.servo.pin in pins:
            raise ParamsError(
                f"joints[{i}].servo.pin", f"pin {j.servo.pin} is also used by joints[{pins[j.servo.pin]}]", source
            )
        pins[j.servo.pin] = i
    _check_bus_servos(joints, bool(pins), source)
    if pins and len(pins) != len(joints):
        first = next(j.name for j in joints if isinstance(j.servo, Missing))
        raise ParamsError(f"{first}.servo", "missing: give a servo calibration for every joint or for none", source)
    return replace(params, controller=controller, bus=bus)


def _check_bus_servos(joints: Sequence[JointSpec], pwm: bool, source: str | None) -> None:
    """Bus servos on every joint or on none, not mixed with PWM servos, one ID each, one bus kind."""
    bus = [j for j in joints if j.bus_servo is not None]
    if not bus:
        return
    if pwm:
        raise ParamsError(f"servos.{bus[0].name}.bus", "bus servos and PWM servos (pin) cannot be mixed", source)
    if len(bus) != len(joints):
        first = next(j.name for j in joints if j.bus_servo is None)
        raise ParamsError(f"servos.{first}", "missing: give a bus servo for every joint or for none", source)
    kinds = {j.bus_servo.bus for j in bus}  # type: ignore[union-attr]
    if len(kinds) > 1:
        raise ParamsError(f"servos.{bus[-1].name}.bus", f"every servo must be on one bus, got {sorted(kinds)}", source)
    ids: dict[int, str] = {}
    for j in bus:
        sid = j.bus_servo.id  # type: ignore[union-attr]
        if sid in ids:
            raise ParamsError(f"servos.{j.name}.id", f"ID {sid} is also the ID of {ids[sid]}", source)
        ids[sid] = j.name
