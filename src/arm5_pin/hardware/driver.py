"""The servo driver interface: what the bridge's callers (status, send, stream, jog, teach/run, the
twin and the panel) ask of a kind of servo hardware.

A driver moves the arm's joints in joint angles (rad) and answers in joint angles; how the
angles reach the servos (pulse widths from a Mega2560's firmware, goal positions over a Feetech
bus) is the driver's business. The Mega2560 firmware's driver is
:class:`~arm5_pin.hardware.bridge.ServoBridge`.

Hardware differs in what it reports: hobby servos on PWM report nothing (the board knows only
what it commands), bus servos report their position, load, voltage and temperature. A
:class:`JointState` carries ``None`` for what the hardware does not measure, and
:class:`DriverCapabilities` says in advance what to expect, so callers never probe with
``hasattr``.

Every driver checks the angles it is given against the limits it enforces
(:attr:`ServoDriver.limits`) before anything is sent, and raises :class:`ServoRangeError` naming
the joint; the hardware checks them again where it can (the firmware's pulse limits, a bus
servo's angle-limit registers). Failures of the link or refusals by the hardware are
:class:`DriverError` exceptions.

``tests/hardware/test_driver.py`` runs every driver through the same conformance test.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from ..exceptions import Arm5Error, InputError

if TYPE_CHECKING:
    from .._query import CollisionQuery
    from ..trajectory import Resampleable


class DriverError(Arm5Error):
    """Base class of the errors of a driver's link and hardware: a port that cannot be opened or
    went away, no answer, a refused command."""


class CommandRefusedError(DriverError):
    """The hardware refused a command (not enabled, emergency-stopped, an argument it does not
    take); the link itself works."""


class ServoRangeError(InputError):
    """A joint angle (or a servo's raw position) outside the joint's range, or not a finite number;
    raised before anything is sent.

    Attributes:
        field: The argument, e.g. ``q`` or ``pulse_us``.
        joint: Name of the joint (``"all"`` for a wrong shape).
        value: The offending value (rad for angles, the hardware's unit for raw positions).
    """

    def __init__(self, field: str, joint: str, value: float, message: str) -> None:
        self.joint = joint
        self.value = value
        super().__init__(field, f"{joint}: {message}")


#: Angles this close outside a joint limit (rad) count as on the limit (rounding of inputs).
ANGLE_TOLERANCE = 1e-9


class DriverState(enum.Enum):
    """What the hardware is doing."""

    DISABLED = "disabled"  #: outputs off (torque off): the servos are limp
    HOLDING = "holding"  #: outputs on, holding a pose
    MOVING = "moving"  #: ramping to a target (:meth:`ServoDriver.move_to`)
    STREAMING = "streaming"  #: following streamed setpoints
    ESTOP = "estop"  #: emergency-stopped; :meth:`ServoDriver.enable` re-arms
    FAULT = "fault"  #: a servo reported an error (:attr:`JointState.faults` names it)


@dataclass(frozen=True, kw_only=True)
class DriverCapabilities:
    """What a kind of hardware can report and do.

    Attributes:
        position_feedback: The servos measure their position (:attr:`JointState.q_measured`).
        load_feedback: The servos report their load (:attr:`JointState.load`).
        temperature_feedback: The servos report their temperature.
        voltage_feedback: The servos report their supply voltage.
        current_feedback: The servos report their current.
        remembers_pose: The hardware knows a pose before the outputs are enabled (a board's
            stored last pose, or a bus servo's measured position): the first move ramps from it.
        per_joint_enable: Single joints can be enabled (:meth:`ServoDriver.enable` with ``joints``).
        board_clock: The hardware has its own clock (:meth:`ServoDriver.clock`); otherwise the
            host's monotonic clock stands in.
        max_rate_hz: Highest setpoint rate the link carries (Hz).
    """

    position_feedback: bool = False
    load_feedback: bool = False
    temperature_feedback: bool = False
    voltage_feedback: bool = False
    current_feedback: bool = False
    remembers_pose: bool = False
    per_joint_enable: bool = False
    board_clock: bool = False
    max_rate_hz: float = 100.0


@dataclass(frozen=True, kw_only=True)
class DriverLimits:
    """The limits a driver enforces on every command, per joint in the arm's joint order.

    Attributes:
        names: Joint names.
        lower, upper: Joint angle range (rad).
        velocity: Highest joint speed the hardware is asked for (rad/s).
        resolution: Per joint, the largest angle step between two neighbouring positions the
            hardware can be commanded to (rad), e.g. one timer tick of a pulse width at the
            flattest part of the servo's calibration; ``None`` when unknown. A commanded angle
            reads back within it.
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    resolution: np.ndarray | None = None

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.names)

    def check(self, q: object, field: str = "q") -> np.ndarray:
        """``q`` (rad, ``(..., n)``) as a float array after checking its shape, finiteness and
        range; angles within 1e-9 rad outside a limit are put on it.

        Raises:
            ServoRangeError: Names the first offending joint and its value.
        """
        a = np.asarray(q, dtype=float)
        n = self.n_joints
        if a.ndim == 0 or a.shape[-1] != n:
            raise ServoRangeError(field, "all", float("nan"), f"expected shape (..., {n}), got {a.shape}")
        bad = ~np.isfinite(a)
        if bad.any():
            idx = tuple(np.argwhere(bad)[0])
            raise ServoRangeError(field, self.names[idx[-1]], float(a[idx]), f"{a[idx]} is not a finite number")
        out = (a < self.lower - ANGLE_TOLERANCE) | (a > self.upper + ANGLE_TOLERANCE)
        if out.any():
            idx = tuple(np.argwhere(out)[0])
            j = idx[-1]
            v = float(a[idx])
            lo, hi = math.degrees(self.lower[j]), math.degrees(self.upper[j])
            raise ServoRangeError(
                field,
                self.names[j],
                v,
                f"{v:.6g} rad ({math.degrees(v):.4g} deg) is outside the joint range {lo:g}..{hi:g} deg",
            )
        return np.clip(a, self.lower, self.upper)


@dataclass(frozen=True, kw_only=True)
class JointFault:
    """A fault one servo reports.

    Attributes:
        joint: The joint's name.
        kind: What it is, e.g. ``"overload"``, ``"overheat"``, ``"voltage"``, ``"no_answer"``.
        detail: A sentence for the user.
    """

    joint: str
    kind: str
    detail: str = ""


@dataclass(frozen=True, kw_only=True)
class JointState:
    """The hardware's state, in the arm's joint order and SI units; ``None`` where the hardware
    does not measure the quantity (see :class:`DriverCapabilities`).

    Attributes:
        state: What the hardware is doing.
        time: When the state was read, by the hardware's clock when it has one (s).
        q_command: The joint angles commanded now (rad); ``None`` while the outputs are off
            and no pose is commanded; NaN for a joint whose output is off while others run
            (:meth:`ServoDriver.enable` with ``joints``).
        q_measured: The measured joint angles (rad).
        velocity: Measured joint speeds (rad/s).
        load: Load per servo as a signed fraction of its rated torque (-1..1).
        temperature: Servo temperature (deg C).
        voltage: Supply voltage at each servo (V).
        current: Current per servo (A).
        faults: Faults the servos report now.
        detail: What else the hardware reports, by name and in its own terms (the Mega2560
            firmware: its raw STATUS, pulse widths and counters included), for displays and
            diagnostics; control never depends on it.
    """

    state: DriverState
    time: float
    q_command: np.ndarray | None = None
    q_measured: np.ndarray | None = None
    velocity: np.ndarray | None = None
    load: np.ndarray | None = None
    temperature: np.ndarray | None = None
    voltage: np.ndarray | None = None
    current: np.ndarray | None = None
    faults: tuple[JointFault, ...] = field(default_factory=tuple)
    detail: Mapping[str, Any] = field(default_factory=dict)

    @property
    def q(self) -> np.ndarray | None:
        """The best known joint angles (rad): measured when the hardware measures, else commanded."""
        return self.q_measured if self.q_measured is not None else self.q_command

    @property
    def enabled(self) -> bool:
        """Whether the outputs are on (the servos hold torque)."""
        return self.state in (DriverState.HOLDING, DriverState.MOVING, DriverState.STREAMING)

    @property
    def moving(self) -> bool:
        """Whether a move or a stream is under way."""
        return self.state in (DriverState.MOVING, DriverState.STREAMING)


@dataclass(frozen=True)
class StreamReport:
    """Outcome of :meth:`ServoDriver.stream`.

    Attributes:
        setpoints: Setpoints sent (and acknowledged).
        retries: Frames sent again after no or a damaged answer.
        duration: Time from the first setpoint's frame to the last one's by the clock that
            paced the stream (s).
        rate_hz: Achieved setpoint rate by that clock (Hz): ``(setpoints - 1) / duration``.
        max_rtt: Longest round trip of one setpoint (s, host clock).
        clock: ``"board"`` (the hardware's own clock) or ``"host"`` (the wall clock).
        max_tracking_error: Where the servos measure their position
            (:attr:`DriverCapabilities.position_feedback`), the largest difference between a
            setpoint and the position measured right after it was sent, over the joints and the
            setpoints (rad); ``None`` where they measure nothing.
    """

    setpoints: int
    retries: int
    duration: float
    rate_hz: float
    max_rtt: float
    clock: str = "host"
    max_tracking_error: float | None = None


@runtime_checkable
class ServoDriver(Protocol):
    """A kind of servo hardware, driven in joint angles (rad).

    Open on construction or with :meth:`open`; :meth:`close` leaves the servos as they are
    (holding or limp, as configured); use as a context manager.
    """

    @property
    def capabilities(self) -> DriverCapabilities:
        """What this hardware reports and can do."""
        ...

    @property
    def limits(self) -> DriverLimits:
        """The joint limits every command is checked against before it is sent."""
        ...

    def open(self) -> object:
        """Connect (open the port, check the hardware matches the description); idempotent."""
        ...

    def close(self) -> None:
        """Disconnect."""
        ...

    def enable(self, joints: object = None) -> None:
        """Turn the outputs (torque) on: every joint, or only ``joints`` (indices) where
        :attr:`DriverCapabilities.per_joint_enable`. Also the way out of an emergency stop."""
        ...

    def disable(self) -> None:
        """Turn the outputs off: the servos go limp."""
        ...

    def move_to(self, q: object, duration: float = 1.0, *, checker: CollisionQuery | None = None) -> None:
        """Ramp to ``q`` (rad) in ``duration`` (s); with ``checker``, checked for collisions first."""
        ...

    def stream(
        self,
        trajectory: Resampleable | tuple[object, object],
        rate_hz: float = 50.0,
        *,
        progress: Callable[[int, int], None] | None = None,
        check_speed: bool = True,
        checker: CollisionQuery | None = None,
        force: bool = False,
    ) -> StreamReport:
        """Stream a trajectory (or ``(times s, q rad)``) as setpoints at ``rate_hz`` (Hz), every
        setpoint checked before the first is sent; ends holding the last setpoint."""
        ...

    def send_setpoint(self, q: object, dt: float) -> None:
        """Send one live setpoint ``q`` (rad) to be reached in ``dt`` (s), for jog and panel
        streams; the hardware's watchdog stops the arm when setpoints stop coming."""
        ...

    def stop(self, halt: bool = True) -> None:
        """End a move or stream and hold: where the arm is now (``halt``), or after the last target."""
        ...

    def estop(self) -> None:
        """Emergency stop: outputs off at once, confirmed; :meth:`enable` re-arms."""
        ...

    def estop_now(self) -> None:
        """Send the emergency stop without waiting for any answer; safe from any thread."""
        ...

    def joint_state(self) -> JointState:
        """The hardware's state now, in joint angles (rad) and SI units."""
        ...

    def last_pose(self) -> np.ndarray | None:
        """The pose (rad) the hardware knows before the outputs are on (a stored last pose or the
        measured one), or ``None``: the first move ramps from it."""
        ...

    def clock(self) -> float:
        """The hardware's clock (s); the host's monotonic clock when it has none. Pace by it."""
        ...

    def wait_time(self, seconds: float, *, timeout: float | None = None) -> JointState:
        """Wait until the hardware's clock has advanced by ``seconds`` (s); the state then."""
        ...

    def wait_settled(self, *, timeout: float = 120.0) -> JointState:
        """Wait until no move or stream is under way; the state then."""
        ...


#: The methods and properties of :class:`ServoDriver`.
DRIVER_MEMBERS = (
    "capabilities",
    "limits",
    "open",
    "close",
    "enable",
    "disable",
    "move_to",
    "stream",
    "send_setpoint",
    "stop",
    "estop",
    "estop_now",
    "joint_state",
    "last_pose",
    "clock",
    "wait_time",
    "wait_settled",
)
