"""Serial bus servos in an arm description: ``[bus]`` and ``[servos.<joint>]`` with ``bus = "feetech"``.

A bus servo is addressed by its ID on a shared serial bus and reports its position in 12-bit
ticks (4096 per turn). Its description table::

    [servos.shoulder_pan]
    bus = "feetech"
    id = 1
    model = "STS3215"          # the catalogue's 7.4 V STS3215 (C001); "STS3215-12V" for the C018
    direction = 1              # +1: the tick grows with the joint angle; -1: reversed
    zero_tick = 2048           # the tick at the joint's zero (the URDF's zero pose)
    min_tick = 1024            # the calibrated range (ticks); both or neither
    max_tick = 3072
    homing_offset = 0          # what the servo's homing-offset register holds (ticks)

    [bus]
    port = "/dev/ttyACM0"      # optional: the default of --port
    baud = 1000000
    timeout_ms = 50

The joint angle is ``q = direction * (tick - zero_tick) * 2 pi / 4096`` (rad). ``min_tick`` and
``max_tick`` are the range measured at calibration (``arm5 bus calibrate``) in the ticks the
servo reports; they may run past 0..4095 when the range wraps through the servo's zero and the
offset is kept on the host (then ``max_tick - min_tick`` is still at most 4095). Without them
the servo is not calibrated: it can be scanned and calibrated, not moved. The joint's limits
must map inside the calibrated range.

Example:
    >>> s = BusServo(bus="feetech", id=1, model="STS3215", zero_tick=2048, min_tick=1024, max_tick=3072)
    >>> round(s.angle(3072), 4), s.tick(0.0)
    (1.5708, 2048.0)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..exceptions import ParamsError
from .servos import catalogue

#: The kinds of bus the descriptions know.
BUS_KINDS = ("feetech",)
#: Position ticks per turn of a bus servo.
TICKS_PER_TURN = 4096
#: Highest ID on a Feetech bus (254 is the broadcast ID).
MAX_BUS_ID = 253
#: Range of the homing-offset register (sign-magnitude, 11 bits of magnitude).
HOMING_OFFSET_RANGE = (-2047, 2047)

BUS_SERVO_KEYS = {"bus", "id", "model", "voltage_v", "direction", "zero_tick", "min_tick", "max_tick", "homing_offset"}
_BUS_KEYS = {"port", "baud", "timeout_ms"}


@dataclass(frozen=True)
class BusSpec:
    """The ``[bus]`` section: where the servos' bus is and how fast it runs.

    Attributes:
        port: The serial port (``None``: give ``--port``).
        baud: Bit rate (bit/s).
        timeout: How long to wait for a servo's answer (s).
    """

    port: str | None = None
    baud: int = 1_000_000
    timeout: float = 0.05


@dataclass(frozen=True, kw_only=True)
class BusServo:
    """One joint's bus servo (``[servos.<joint>]`` with ``bus = ...``).

    Attributes:
        bus: The bus kind (``"feetech"``).
        id: The servo's ID on the bus (0..253).
        model: The catalogue name (``"STS3215"``, ``"STS3215-12V"``).
        direction: +1 when the tick grows with the joint angle, -1 reversed.
        zero_tick: The tick at the joint's zero angle.
        min_tick, max_tick: The calibrated range (ticks); ``None`` when not calibrated.
        homing_offset: The servo's homing-offset register as calibration left it (ticks).
    """

    bus: str
    id: int
    model: str
    direction: int = 1
    zero_tick: float = TICKS_PER_TURN / 2
    min_tick: int | None = None
    max_tick: int | None = None
    homing_offset: int = 0

    @property
    def calibrated(self) -> bool:
        """Whether the range was measured (:attr:`min_tick` and :attr:`max_tick` are set)."""
        return self.min_tick is not None and self.max_tick is not None

    @property
    def rad_per_tick(self) -> float:
        """One tick in rad."""
        return 2.0 * math.pi / TICKS_PER_TURN

    def angle(self, tick: float) -> float:
        """The joint angle (rad) at an unwrapped tick."""
        return self.direction * (tick - self.zero_tick) * self.rad_per_tick

    def tick(self, angle: float) -> float:
        """The unwrapped tick (not rounded) at a joint angle (rad)."""
        return self.zero_tick + self.direction * angle / self.rad_per_tick


def _int(value: Any, field: str, source: str | None, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ParamsError(field, f"expected an integer {lo}..{hi}, got {value!r}", source)
    return value


def parse_bus_servo(table: dict[str, Any], field: str, source: str | None) -> BusServo:
    """A ``[servos.<joint>]`` table with ``bus = ...`` (the model is parsed with the servo models)."""
    unknown = sorted(set(table) - BUS_SERVO_KEYS)
    if unknown:
        allowed = ", ".join(sorted(BUS_SERVO_KEYS))
        raise ParamsError(f"{field}.{unknown[0]}", f"unknown key for a bus servo (allowed: {allowed})", source)
    bus = table["bus"]
    if bus not in BUS_KINDS:
        raise ParamsError(f"{field}.bus", f"must be one of {', '.join(BUS_KINDS)}, got {bus!r}", source)
    for key in ("id", "model"):
        if key not in table:
            raise ParamsError(f"{field}.{key}", "missing: a bus servo needs its id and model", source)
    servo_id = _int(table["id"], f"{field}.id", source, 0, MAX_BUS_ID)
    model = table["model"]
    entry = catalogue().get(model) if isinstance(model, str) else None
    if entry is None or entry.kind != "bus":
        names = ", ".join(n for n, e in catalogue().items() if e.kind == "bus")
        raise ParamsError(f"{field}.model", f"expected a bus servo of the catalogue ({names}), got {model!r}", source)
    direction = table.get("direction", 1)
    if direction not in (1, -1) or isinstance(direction, bool):
        raise ParamsError(f"{field}.direction", f"must be 1 or -1, got {direction!r}", source)
    zero = table.get("zero_tick", TICKS_PER_TURN / 2)
    if isinstance(zero, bool) or not isinstance(zero, int | float) or not math.isfinite(zero):
        raise ParamsError(f"{field}.zero_tick", f"expected a number of ticks, got {zero!r}", source)
    if not -TICKS_PER_TURN < zero < 2 * TICKS_PER_TURN:
        raise ParamsError(f"{field}.zero_tick", f"{zero!r} is outside {-TICKS_PER_TURN}..{2 * TICKS_PER_TURN}", source)
    if ("min_tick" in table) != ("max_tick" in table):
        given = "min_tick" if "min_tick" in table else "max_tick"
        other = "max_tick" if given == "min_tick" else "min_tick"
        raise ParamsError(f"{field}.{other}", f"missing: {given} is given, give both or neither", source)
    lo = hi = None
    if "min_tick" in table:
        lo = _int(table["min_tick"], f"{field}.min_tick", source, -TICKS_PER_TURN + 1, 2 * TICKS_PER_TURN - 1)
        hi = _int(table["max_tick"], f"{field}.max_tick", source, -TICKS_PER_TURN + 1, 2 * TICKS_PER_TURN - 1)
        if not lo < hi:
            raise ParamsError(f"{field}.min_tick", f"min_tick {lo} must be below max_tick {hi}", source)
        if hi - lo > TICKS_PER_TURN - 1:
            raise ParamsError(
                f"{field}.max_tick", f"the range {lo}..{hi} is more than one turn ({TICKS_PER_TURN} ticks)", source
            )
    offset = _int(table.get("homing_offset", 0), f"{field}.homing_offset", source, *HOMING_OFFSET_RANGE)
    return BusServo(
        bus=bus,
        id=servo_id,
        model=model,
        direction=int(direction),
        zero_tick=float(zero),
        min_tick=lo,
        max_tick=hi,
        homing_offset=offset,
    )


def check_limits_in_range(servo: BusServo, lower: float, upper: float, field: str, source: str | None) -> None:
    """The joint limits (rad) must map inside the calibrated tick range (half a tick of rounding)."""
    if not servo.calibrated:
        return
    assert servo.min_tick is not None and servo.max_tick is not None
    for name, q in (("lower", lower), ("upper", upper)):
        t = servo.tick(q)
        if not servo.min_tick - 0.5 <= t <= servo.max_tick + 0.5:
            raise ParamsError(
                field,
                f"the joint's {name} limit {math.degrees(q):g} deg maps to tick {t:.1f}, outside the calibrated "
                f"range {servo.min_tick}..{servo.max_tick} (recalibrate, or narrow [limits.<joint>])",
                source,
            )


def parse_bus(table: Any, source: str | None) -> BusSpec | None:
    """``[bus]``: ``port``, ``baud``, ``timeout_ms`` (all optional)."""
    if table is None:
        return None
    if not isinstance(table, dict):
        raise ParamsError("bus", f"expected a table, got {type(table).__name__}", source)
    unknown = sorted(set(table) - _BUS_KEYS)
    if unknown:
        raise ParamsError(f"bus.{unknown[0]}", f"unknown key (allowed: {', '.join(sorted(_BUS_KEYS))})", source)
    port = table.get("port")
    if port is not None and (not isinstance(port, str) or not port.strip()):
        raise ParamsError("bus.port", f"expected a device path, got {port!r}", source)
    baud = _int(table.get("baud", BusSpec.baud), "bus.baud", source, 1, 10_000_000)
    timeout = table.get("timeout_ms", BusSpec.timeout * 1e3)
    if isinstance(timeout, bool) or not isinstance(timeout, int | float) or not 0 < timeout <= 10_000:
        raise ParamsError("bus.timeout_ms", f"expected a time in ms, 0 < t <= 10000, got {timeout!r}", source)
    return BusSpec(port=port, baud=baud, timeout=float(timeout) / 1e3)


def with_bus_servos(
    params: Any,
    *,
    ids: Sequence[int] | None = None,
    model: str = "STS3215",
    bus: BusSpec | None = None,
) -> Any:
    """A copy of an arm description whose joints are on Feetech bus servos, each calibrated so that
    its joint range lies in the middle of the servo's turn (``zero_tick`` = 2048 minus the range's
    middle, ``min_tick``/``max_tick`` the range's ends, homing offset 0): the calibration an
    emulated bus is built with, or a first guess before ``arm5 bus calibrate``.

    Args:
        params: An :class:`~arm5_pin.description.params.ArmParams`.
        ids: The servos' IDs in joint order (default 1, 2, ...).
        model: The catalogue model of every servo.
        bus: The ``[bus]`` section (default: 1 Mbaud, no port).

    Raises:
        ParamsError: A joint's range is more than one turn, or a bad ID or model.

    Example:
        >>> from arm5_pin.description import ArmParams
        >>> p = with_bus_servos(ArmParams.default())
        >>> p.bus_kind, p.joints[0].bus_servo.id, p.joints[0].bus_servo.min_tick
        ('feetech', 1, 1024)
    """
    from dataclasses import replace

    from .params import missing_servo
    from .servos import servo_model

    n = len(params.joints)
    ids = list(range(1, n + 1)) if ids is None else list(ids)
    if len(ids) != n:
        raise ParamsError("ids", f"expected {n} IDs (one per joint), got {len(ids)}")
    joints = []
    for j, sid in zip(params.joints, ids, strict=True):
        field = f"servos.{j.name}"
        lo, hi = j.limits.lower / (2 * math.pi) * TICKS_PER_TURN, j.limits.upper / (2 * math.pi) * TICKS_PER_TURN
        if hi - lo > TICKS_PER_TURN - 2:
            raise ParamsError(field, f"the joint's range is more than one turn of a bus servo ({hi - lo:.0f} ticks)")
        zero = TICKS_PER_TURN / 2 - (lo + hi) / 2
        table = {"bus": "feetech", "id": sid, "model": model, "zero_tick": zero}
        table["min_tick"], table["max_tick"] = math.floor(zero + lo), math.ceil(zero + hi)
        servo = parse_bus_servo(table, field, params.source)
        joints.append(replace(j, servo=missing_servo(j.name), bus_servo=servo, servo_model=servo_model(model)))
    return replace(params, joints=tuple(joints), bus=bus or BusSpec())


__all__ = [
    "BUS_KINDS",
    "BUS_SERVO_KEYS",
    "HOMING_OFFSET_RANGE",
    "MAX_BUS_ID",
    "TICKS_PER_TURN",
    "BusServo",
    "BusSpec",
    "check_limits_in_range",
    "parse_bus",
    "parse_bus_servo",
    "with_bus_servos",
]
