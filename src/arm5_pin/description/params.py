"""The arm's description: DH rows or a URDF, joint limits, the tool, servo calibration, controller.

One TOML file describes the arm (``data/arm5.toml`` is the paper's arm, the default). It is
the single source of truth: the URDF and the firmware's configuration header are generated
from it. The objects here hold SI values only (m, rad, s); the file, whose key names carry the
units (``a_m``, ``alpha_deg``, ...), is read and checked by :mod:`.toml_read`
(:meth:`ArmParams.load`, :meth:`ArmParams.from_toml`). Servo calibrations are needed only by
the bridge and the firmware: pure kinematics works without them, and reading a missing
:attr:`JointSpec.servo` (a :class:`Missing`) raises a :class:`~arm5_pin.exceptions.ParamsError`
that says what is missing and who needs it.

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
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ParamsError
from .bus import BusServo, BusSpec
from .inertial import Inertial, check_mass
from .piecewise import piecewise_inverse, piecewise_linear
from .servos import PowerSpec, ServoModel
from .srdf import Srdf, srdf_for
from .urdf_source import UrdfChain, load_urdf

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
        from .toml_read import _parse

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
        from .toml_read import _from_chain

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
        from .toml_read import _vector3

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


#: Names of :mod:`.toml_read` that were importable from this module before the reader moved there.
_READER_NAMES = frozenset(
    (
        "_ARM_KEYS _CONTROLLER_KEYS _JOINT_OPTIONAL _JOINT_REQUIRED _LIMIT_KEYS_PRISMATIC "
        "_LIMIT_KEYS_REVOLUTE _SERVO_KEYS _TOOL_KEYS _TOP_KEYS _URDF_KEYS _apply_limits _apply_servos "
        "_check_bus_servos _check_keys _from_chain _number _parse _parse_joint _parse_servo _parse_tool "
        "_parse_urdf_section _per_joint _points _positive _servo_parts _string _vector3 "
    ).split()
)
#: Names this module imported for the reader (importable from here as they were).
_READER_IMPORTS = frozenset(
    (
        "ACCELERATION_PER_VELOCITY Iterator MODEL_KEYS check_limits_in_range parse_bus parse_bus_servo "
        "parse_inertial parse_power parse_servo_model "
    ).split()
)


def __getattr__(name: str) -> Any:
    """The reader's names (:mod:`.toml_read`), still importable from here."""
    if name in _READER_NAMES or name in _READER_IMPORTS:
        from . import toml_read

        return getattr(toml_read, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
