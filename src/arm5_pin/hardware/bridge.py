"""ServoBridge: drive the arm's servo firmware over a serial port (pyserial).

The bridge speaks the protocol of :mod:`arm5_pin.hardware.protocol` with the firmware in
``firmware/arm5_servo``: it connects with a handshake that checks the protocol version and
that the board's joint count and pulse limits match the arm description, converts joint
angles (rad) to pulse widths with :class:`~arm5_pin.hardware.servo.ServoMap` (which refuses anything
outside the joint limits, NaN included), retries a frame that got no answer or a damaged one
(the firmware answers a retried frame from its cache and never applies it twice), and turns
every refusal into a typed exception.

The port is a device path (``/dev/ttyACM0``) or ``"sim"``, which starts the emulated board
(:class:`~arm5_pin.hardware.emulator.EmulatedBoard`), with firmware built for the bridge's arm
description, and stops it on :meth:`ServoBridge.close`.

The bridge is the Mega2560 firmware's :class:`~arm5_pin.hardware.driver.ServoDriver`: callers
that move the arm use that interface (joint angles in, :class:`~arm5_pin.hardware.driver.JointState`
out); :meth:`ServoBridge.status`, :meth:`ServoBridge.pose` and :meth:`ServoBridge.request` are
the board's own raw replies, for tools and tests of this firmware.

Example::

    with ServoBridge("sim") as arm:
        arm.enable()
        arm.move_to([1.57, 1.57, 0.0, 0.0, 1.57], duration=1.0)
        print(arm.wait_settled().q_command)
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import serial
from numpy.typing import ArrayLike

from .._query import CollisionQuery, as_query
from .._validate import integer, nonnegative, positive
from ..description.params import ArmParams
from ..trajectory import Resampleable
from .board_status import board_seconds, board_status, driver_state, status_detail
from .bridge_errors import (
    BridgeError,
    BridgeInputError,
    NakError,
    NoAnswerError,
    PortClosedError,
    PortNotFoundError,
    StreamError,
    SupplyLimitError,
    VersionMismatchError,
)
from .driver import (
    DriverCapabilities,
    DriverLimits,
    JointState,
    StreamReport,
)
from .emulator import EmulatedBoard
from .firmware_config import check_joint_count
from .link import ESTOP_LINE_BEHIND, EStopLine, FrameLink
from .protocol import (
    PROTOCOL_VERSION,
    REPLY,
    Command,
    Flag,
    Frame,
    HelloInfo,
    PoseInfo,
    ProtocolError,
    State,
    Status,
    encode_frame,
    hello_data,
    move_data,
    parse_hello,
    parse_pose,
    parse_status,
    stream_data,
)
from .servo import ServoMap
from .setpoints import RATE_RANGE_HZ, SPEED_MARGIN, check_motion, check_rate, check_supply_current, samples

if TYPE_CHECKING:
    from ..kinematics.model import Arm

__all__ = [
    "ESTOP_LINE_BEHIND",
    "RATE_RANGE_HZ",
    "EStopLine",
    "SPEED_MARGIN",
    "BridgeError",
    "BridgeInputError",
    "NakError",
    "NoAnswerError",
    "PortClosedError",
    "PortNotFoundError",
    "ServoBridge",
    "StreamError",
    "StreamReport",
    "SupplyLimitError",
    "VersionMismatchError",
    "board_status",
    "status_detail",
]

log = logging.getLogger(__name__)

#: Longest MOVE the protocol can express (s).
MAX_DURATION = 65.535


class ServoBridge:
    """The servo controller on a serial port: the Mega2560 firmware's
    :class:`~arm5_pin.hardware.driver.ServoDriver`.

    Args:
        port: Device path, or ``"sim"`` for the emulated board.
        arm: The arm (:class:`~arm5_pin.kinematics.model.Arm`) or its description
            (:class:`~arm5_pin.description.params.ArmParams`; default: the paper's arm); the
            board's limits must match.
        timeout: How long to wait for each answer (s).
        retries: How often a frame is sent again after no (or a damaged) answer.
        baud: Baud rate (default: the description's ``controller.baud``).
        connect: Open the port and handshake now (otherwise call :meth:`connect`).
        connect_timeout: How long the handshake keeps trying (s). Opening the port of a real
            Mega2560 resets it, and its bootloader runs for about a second first.

    Raises:
        BridgeInputError: A bad ``timeout``, ``retries``, ``baud`` or ``connect_timeout``.
        ParamsError: The description has more joints than the firmware can drive
            (:data:`~arm5_pin.hardware.firmware_config.MAX_JOINTS`).
        PortNotFoundError, NoAnswerError, VersionMismatchError: From :meth:`connect`.
    """

    def __init__(
        self,
        port: str,
        arm: Arm | ArmParams | None = None,
        *,
        timeout: float = 0.5,
        retries: int = 3,
        baud: int | None = None,
        connect: bool = True,
        connect_timeout: float = 3.0,
    ) -> None:
        if arm is None:
            arm = ArmParams.default()
        if isinstance(arm, ArmParams):
            self.params = arm
            self._dynamics_arm: Arm | None = None  # the arm's model for the supply check, made when first needed
        else:
            from ..kinematics.model import Arm

            if not isinstance(arm, Arm):
                raise BridgeInputError("arm", f"expected an Arm or ArmParams, got {type(arm).__name__}")
            self.params = arm.params
            self._dynamics_arm = arm
        check_joint_count(self.params)
        self.servo = ServoMap(self.params)
        self._limits = self.servo.limits()
        self.port_name = port
        self._link = FrameLink(
            port,
            positive(timeout, "timeout", error=BridgeInputError, unit="s"),
            integer(retries, "retries", error=BridgeInputError, minimum=0, maximum=100),
        )
        baud = self.params.controller.baud if baud is None else baud
        self.baud = integer(baud, "baud", error=BridgeInputError, minimum=1)
        self.board: EmulatedBoard | None = None
        self.info: HelloInfo | None = None
        self.connect_timeout = positive(connect_timeout, "connect_timeout", error=BridgeInputError, unit="s")
        self._stream_index = 0
        self._partial_mask = False  # ENABLE_JOINTS left some joints' outputs off
        self._clock_anchor: tuple[float, float] | None = None  # (board s, host monotonic s) at the last STATUS
        if connect:
            self.connect()

    # -- the link ------------------------------------------------------------------------
    @property
    def timeout(self) -> float:
        """How long to wait for each answer (s)."""
        return self._link.timeout

    @timeout.setter
    def timeout(self, value: float) -> None:
        self._link.timeout = value

    @property
    def retries(self) -> int:
        """How often a frame is sent again after no (or a damaged) answer."""
        return self._link.retries

    @retries.setter
    def retries(self, value: int) -> None:
        self._link.retries = value

    @property
    def retry_count(self) -> int:
        """Frames sent again so far."""
        return self._link.retry_count

    @property
    def _seq(self) -> int:
        return self._link.seq

    @property
    def _serial(self) -> serial.Serial | None:
        return self._link.serial

    # -- the driver's description --------------------------------------------------------
    @property
    def capabilities(self) -> DriverCapabilities:
        """Hobby servos on PWM: no feedback; the board remembers its last pose (EEPROM), enables
        single joints and has its own clock; the setpoint rate the line carries at its baud rate."""
        n = self.servo.n_joints
        wire = len(encode_frame(0, Command.STREAM, stream_data(0, 0, [0] * n))) + len(
            encode_frame(0, Command.STREAM | REPLY, b"\x00")
        )
        return DriverCapabilities(
            remembers_pose=True,
            per_joint_enable=True,
            board_clock=True,
            max_rate_hz=min(RATE_RANGE_HZ[1], self.baud / (10.0 * wire)),
        )

    @property
    def limits(self) -> DriverLimits:
        """The joint ranges of the servo map, the description's speed limits and the angle of
        one pulse tick per joint (:attr:`ServoMap.resolution`)."""
        return self._limits

    @property
    def arm(self) -> Arm:
        """The arm's model (:class:`~arm5_pin.kinematics.model.Arm`): the one given, or built
        from the description when first asked for."""
        if self._dynamics_arm is None:
            from ..kinematics.model import Arm

            self._dynamics_arm = Arm(self.params)
        return self._dynamics_arm

    # -- connection ----------------------------------------------------------------------
    def open(self) -> HelloInfo:
        """Connect (:meth:`connect`) unless connected; the board's HELLO answer."""
        if self._serial is not None and self.info is not None:
            return self.info
        return self.connect()

    def connect(self) -> HelloInfo:
        """Open the port and run the handshake.

        Raises:
            PortNotFoundError: The port does not exist or cannot be opened.
            NoAnswerError: Nothing answered the handshake.
            VersionMismatchError: Another protocol version, or other limits than the description.
        """
        port = self.port_name
        if port == "sim":
            self.board = EmulatedBoard(self.params)
            port = self.board.start()
        try:
            self._link.open(port, self.baud)  # and ends whatever partial frame the board holds
        except PortNotFoundError:
            self._stop_board()
            raise
        retries = self.retries
        self.retries = max(retries, math.ceil(self.connect_timeout / self.timeout) - 1)
        try:
            frame = self._transact(Command.HELLO, hello_data())
            info = parse_hello(frame.data)
            self._check_info(info)
        except BridgeError:
            self.close()
            raise
        finally:
            self.retries = retries
        self.info = info
        log.info(
            "connected to %s: protocol %d, firmware %d.%d, %d joints",
            port,
            info.protocol_version,
            *info.firmware_version,
            info.n_joints,
        )
        return info

    def _check_info(self, info: HelloInfo) -> None:
        if info.protocol_version != PROTOCOL_VERSION:
            older = "an older" if info.protocol_version < PROTOCOL_VERSION else "a newer"
            raise VersionMismatchError(
                f"the board runs {older} firmware (protocol version {info.protocol_version}; this "
                f"library speaks {PROTOCOL_VERSION}), and nothing that moves the arm was sent: build and "
                "upload the firmware that comes with this version (`make -C firmware upload`, "
                "docs/hardware.md step 2)"
            )
        if info.n_joints != self.servo.n_joints:
            raise VersionMismatchError(
                f"the board drives {info.n_joints} joints, the arm description has {self.servo.n_joints}"
            )
        for i, j in enumerate(info.joints):
            lo, hi = self.servo.min_us[i], self.servo.max_us[i]
            if abs(j.min_us - lo) > 1e-9 or abs(j.max_us - hi) > 1e-9:
                raise VersionMismatchError(
                    f"{self.servo.names[i]}: the board allows {j.min_us:g}..{j.max_us:g} us, the arm "
                    f"description {lo:g}..{hi:g} us; regenerate arm5_config.h and upload the firmware"
                )

    def _stop_board(self) -> None:
        if self.board is not None:
            self.board.close()
            self.board = None

    def close(self) -> None:
        """Close the port (the board keeps holding its pose) and stop an emulated board."""
        try:
            self._link.close()
        finally:
            self._stop_board()

    def __enter__(self) -> ServoBridge:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- commands -----------------------------------------------------------------------
    def enable(self, joints: int | list[int] | tuple[int, ...] | None = None) -> None:
        """Arm the outputs; the pulses start with the first pose sent (:meth:`move_to`).

        Also the way out of an emergency stop. With ``joints`` (0-based indices), only those
        joints' outputs run (:meth:`enable_joints`); without, every joint's.

        Raises:
            BridgeInputError: ``joints`` names no joint or one outside the arm (nothing is sent).
        """
        if joints is not None:
            mask = self._joint_mask(joints)
            self._transact(Command.ENABLE)
            self._transact(Command.ENABLE_JOINTS, bytes([mask]))
            self._partial_mask = mask != (1 << self.servo.n_joints) - 1
            return
        reply = self._transact(Command.ENABLE)
        if self._partial_mask and reply.data[:1] in (bytes([State.ARMED]), bytes([State.ACTIVE])):
            # ENABLE while enabled keeps the joints' selection: select every joint again
            self._transact(Command.ENABLE_JOINTS, bytes([(1 << self.servo.n_joints) - 1]))
        self._partial_mask = False

    def disable(self) -> None:
        """Stop the pulses (the servos go limp) and forget the pose."""
        self._transact(Command.DISABLE)

    def estop(self) -> None:
        """Emergency stop: the pulses stop within one PWM period; :meth:`enable` re-arms."""
        self._transact(Command.ESTOP)

    def estop_now(self) -> None:
        """Write an ESTOP frame at once without waiting for its answer; safe from any thread.

        The frame takes the next ``seq`` of this bridge, so the frames sent after it are not
        stale; a frame of another thread that waits for its answer keeps waiting (the ESTOP's
        reply is dropped as a reply to another seq), and a frame with an older seq that reaches
        the board after it (written late, or retried) is refused as STALE, as it should be after
        an emergency stop. Follow it with :meth:`estop` to confirm the state.
        """
        self._link.send_now(Command.ESTOP)

    def estop_line(self) -> EStopLine:
        """The port and the ESTOP frames for a process of its own that writes an emergency stop
        by itself (see :class:`EStopLine`); the bridge keeps the shared seq up to date from now on.

        Such a frame is always obeyed and, its seq being stale, changes nothing of the board's
        sequence window: the bridge's frames before and after it are taken as usual. Follow it
        with :meth:`estop_now` or :meth:`estop` in this process, whose ESTOP takes the bridge's
        next seq (a frame with an older seq that reaches the board later is then refused as STALE).
        The line holds until :meth:`close` (a new :meth:`connect` opens the port again: ask again).

        Raises:
            PortClosedError: The bridge is closed.
        """
        return self._link.estop_line()

    def enable_joints(self, joints: int | list[int] | tuple[int, ...]) -> None:
        """Run the outputs of these joints only (0-based indices); the others stop between two
        pulses and keep their pose. :meth:`enable` selects every joint again.

        Raises:
            BridgeInputError: No joint, or an index outside the arm (nothing is sent).
            NakError: The board is not enabled.
        """
        mask = self._joint_mask(joints)
        self._transact(Command.ENABLE_JOINTS, bytes([mask]))
        self._partial_mask = mask != (1 << self.servo.n_joints) - 1

    def _joint_mask(self, joints: int | list[int] | tuple[int, ...]) -> int:
        idx = [joints] if isinstance(joints, int | np.integer) else list(joints)
        n = self.servo.n_joints
        if not idx:
            raise BridgeInputError("joints", "name at least one joint")
        mask = 0
        for j in idx:
            j = integer(j, "joints", error=BridgeInputError, minimum=0, maximum=n - 1)
            mask |= 1 << j
        return mask

    def pose(self) -> PoseInfo:
        """What the board knows of the arm's pose: the pose it outputs, the one it remembers
        from before (its EEPROM: saved on DISABLE and while a pose is held), or nothing."""
        return parse_pose(self._transact(Command.POSE).data, self.servo.n_joints)

    def last_pose(self) -> np.ndarray | None:
        """The pose (rad) the board outputs or remembers from before (:meth:`pose`), or ``None``
        when it knows none: the first move after :meth:`enable` ramps from it."""
        info = self.pose()
        return self.servo.angle_unchecked(np.array(info.pulse_us)) if info.known else None

    def joint_state(self) -> JointState:
        """The board's state (STATUS) in joint angles: ``q_command`` from the pulse widths
        (``None`` while no pulses run; NaN for a joint whose output is off), ``state`` from the
        controller's state and flags (ARMED and ACTIVE are ``HOLDING`` unless a ramp or stream
        runs), ``time`` by the board's uptime (s), ``detail`` the raw STATUS
        (:func:`status_detail`) and ``retries``, the frames sent again so far. Hobby servos
        measure nothing else."""
        return self.state_of(self.status())

    def state_of(self, st: Status) -> JointState:
        """A board's STATUS as a :class:`~arm5_pin.hardware.driver.JointState` (see
        :meth:`joint_state`)."""
        state = driver_state(st)
        q = None
        if st.flags & Flag.OUTPUTS_ON:
            pulses = np.array(st.pulse_us, dtype=float)
            on = pulses > 0
            if on.any():
                q = self.servo.angle_unchecked(pulses)
                q[~on] = np.nan
        detail = status_detail(st)
        detail["retries"] = self.retry_count  # the host's: frames sent again so far
        return JointState(state=state, time=board_seconds(st), q_command=q, detail=detail)

    def clock(self) -> float:
        """The board's clock (s since its reset): an emulated board's own (without serial
        traffic); a real board's uptime from its last STATUS, advanced by the host's clock since
        (a STATUS is asked for when none was read yet)."""
        board_time = getattr(self.board, "board_time", None)
        if board_time is not None:
            return board_time()
        if self._clock_anchor is None:
            self.status()
        board, host = self._clock_anchor  # type: ignore[misc]
        return board + (time.monotonic() - host)

    def wait_time(self, seconds: float, *, timeout: float | None = None) -> JointState:
        """Wait until the board's own clock has advanced by ``seconds`` (s); the state then
        (:meth:`wait_board_time` gives the raw STATUS)."""
        return self.state_of(self.wait_board_time(seconds, timeout=timeout))

    def wait_board_time(self, seconds: float, *, timeout: float | None = None) -> Status:
        """Wait until the board's own clock has advanced by ``seconds`` (s); the last STATUS.

        Timed by the board's uptime (STATUS), not the host's clock: an emulated board that runs
        slower than real time gets its time.

        Raises:
            BridgeInputError: A bad ``seconds`` or ``timeout``.
            NoAnswerError: The board's clock did not get there within ``timeout`` s of wall-clock
                time (default: 60 s + 20 x ``seconds``).
        """
        seconds = nonnegative(seconds, "seconds", error=BridgeInputError, unit="s", maximum=3600.0)
        limit = 60.0 + 20.0 * seconds if timeout is None else positive(timeout, "timeout", error=BridgeInputError)
        st = self.status()
        t0 = st.uptime_us
        end = time.monotonic() + limit
        board_time = getattr(self.board, "board_time", None)
        if board_time is not None:  # an emulated board: its clock without serial traffic
            b0 = board_time()
            while board_time() - b0 < seconds:
                if time.monotonic() > end:
                    raise NoAnswerError(f"the board's clock did not advance by {seconds:g} s within {limit:g} s")
                time.sleep(min(0.005, seconds / 4))
            st = self.status()
        while ((st.uptime_us - t0) & 0xFFFFFFFF) < seconds * 1e6:
            if time.monotonic() > end:
                raise NoAnswerError(f"the board's clock did not advance by {seconds:g} s within {limit:g} s")
            time.sleep(min(0.01, seconds / 4))
            st = self.status()
        return st

    def wait_settled(self, *, timeout: float = 120.0) -> JointState:
        """Wait until the board's ramp has ended and no pose is being saved; the state then
        (:meth:`wait_settled_status` gives the raw STATUS).

        Raises:
            NoAnswerError: Still moving after ``timeout`` s of wall-clock time.
        """
        return self.state_of(self.wait_settled_status(timeout=timeout))

    def wait_settled_status(self, *, timeout: float = 120.0) -> Status:
        """Wait until the board's ramp has ended (flag ``MOVING`` clear) and no pose is being
        saved (flag ``SAVING`` clear); the last STATUS.

        Raises:
            NoAnswerError: Still moving after ``timeout`` s of wall-clock time.
        """
        timeout = positive(timeout, "timeout", error=BridgeInputError, unit="s")
        end = time.monotonic() + timeout
        st = self.status()
        while st.flags & (Flag.MOVING | Flag.SAVING):
            if time.monotonic() > end:
                raise NoAnswerError(f"the board was still moving after {timeout:g} s")
            time.sleep(0.01)
            st = self.status()
        return st

    def stop(self, halt: bool = True) -> None:
        """End a stream or a move and hold the pose.

        Args:
            halt: Stop where the ramp is now (default); ``False`` finishes the ramp to the
                last target first. Either way the stream (and its watchdog) ends.
        """
        self._transact(Command.STOP, bytes([1 if halt else 0]))

    def move_to(self, q: ArrayLike, duration: float = 1.0, *, checker: CollisionQuery | None = None) -> None:
        """Ramp to the joint angles ``q`` (rad) in ``duration`` seconds.

        The firmware ramps every joint linearly and slows down a joint that would exceed
        its speed limit. The first pose after :meth:`enable` ramps from the pose the board
        remembers (:meth:`pose`); when it remembers none, the pose is applied at once (the
        servos report no position to ramp from).

        With ``checker`` (a :class:`~arm5_pin.collision.CollisionQuery`), the move is checked
        before anything is sent: the straight joint-space line from the pose the board reports
        (its pulse widths; the target alone when the outputs are off) to ``q``, continuously.
        That line is the firmware's ramp unless a joint is slowed by its speed limit.

        Raises:
            ServoRangeError: ``q`` is outside the joint limits or not finite (nothing is sent).
            BridgeInputError: ``duration`` is negative, not finite or above 65.535 s.
            CollisionError: With ``checker``, the move collides (nothing is sent).
            NakError: The board refused (e.g. ``NOT_ENABLED``).
        """
        ticks = self.servo.ticks(q)
        if ticks.shape != (self.servo.n_joints,):
            raise BridgeInputError("q", f"expected {self.servo.n_joints} joint angles, got shape {ticks.shape}")
        duration = nonnegative(duration, "duration", error=BridgeInputError, unit="s", maximum=MAX_DURATION)
        if checker is not None:
            target = np.asarray(q, dtype=float)
            pulses = np.asarray(self.status().pulse_us, dtype=float)
            path = np.stack([self.servo.angle(pulses), target]) if (pulses > 0).all() else target[None]
            as_query(checker, "checker", BridgeInputError).require_free(path, "move_to")
        self._transact(Command.MOVE, move_data([int(t) for t in ticks], round(duration * 1000)))

    def status(self) -> Status:
        """The board's raw STATUS: its state, flags, pulse widths, error counters and uptime."""
        st = parse_status(self._transact(Command.STATUS).data)
        self._clock_anchor = (board_seconds(st), time.monotonic())
        return st

    def send_setpoint(self, q: ArrayLike, dt: float) -> None:
        """Send one STREAM setpoint ``q`` (rad) to be reached in ``dt`` (s), for live streams
        (jog, the panel); the setpoint index grows by one per setpoint. The board interpolates
        to it and, when no setpoint follows within its watchdog time, holds (or releases, as
        configured). End such a stream with :meth:`stop`.

        Raises:
            ServoRangeError: ``q`` is outside the joint limits or not finite (nothing is sent).
            BridgeInputError: ``q`` has the wrong shape, or ``dt`` is not positive or longer
                than the board's watchdog time (nothing is sent).
            NakError: The board refused (e.g. ``NOT_ENABLED``).
        """
        ticks = self.servo.ticks(q)
        if ticks.shape != (self.servo.n_joints,):
            raise BridgeInputError("q", f"expected {self.servo.n_joints} joint angles, got shape {ticks.shape}")
        if type(dt) is not float or not 0.0 < dt < math.inf:  # (a quick pass for a plain float)
            dt = positive(dt, "dt", error=BridgeInputError, unit="s")
        dt_ms = max(1, round(dt * 1000))
        watchdog_ms = round((self.info.watchdog if self.info else self.params.controller.watchdog) * 1000)
        if dt_ms > watchdog_ms:
            raise BridgeInputError("dt", f"{dt:g} s is longer than the board's watchdog ({watchdog_ms} ms)")
        self._stream_index = (self._stream_index + 1) & 0xFFFF
        self._transact(Command.STREAM, stream_data(self._stream_index, dt_ms, ticks.tolist()))

    def _check_supply(self, times: np.ndarray, q: np.ndarray) -> None:
        """Refuse setpoints whose predicted peak supply current exceeds ``[power] current_a``."""
        check_supply_current(self.arm, times, q)

    def stream(
        self,
        trajectory: Resampleable | tuple[ArrayLike, ArrayLike],
        rate_hz: float = 50.0,
        *,
        progress: Callable[[int, int], None] | None = None,
        check_speed: bool = True,
        checker: CollisionQuery | None = None,
        force: bool = False,
    ) -> StreamReport:
        """Stream a trajectory as setpoints at ``rate_hz``, paced by the wall clock (an emulated
        board: by its own clock, which may run slower than real time).

        ``trajectory`` is a :class:`~arm5_pin.trajectory.Trajectory` (resampled at ``rate_hz``)
        or a ``(times [s] (N,), q [rad] (N, n))`` pair sampled at ``rate_hz``. Every setpoint is checked before the
        first one is sent: the joint limits, and (``check_speed``) the joint speeds
        ``|q[k+1] - q[k]| / (t[k+1] - t[k])`` against the description's ``velocity_rad_s``
        (2 % margin), since the firmware would otherwise slow the joint down and lag behind.
        Each setpoint is acknowledged by the board, which interpolates between them and trips
        its watchdog if the stream stalls. The stream ends with a STOP that lets the last
        setpoint finish, then holds. The setpoint indices grow by one (the board refuses an
        index that does not grow during a stream, ``STALE_INDEX``).

        With ``checker`` (a :class:`~arm5_pin.collision.CollisionQuery`), the motion is
        checked continuously in the checker's scene before the first setpoint is sent: a
        trajectory as itself, a ``(times, q)`` pair as the straight joint-space lines between
        its setpoints (the board interpolates linearly).

        When the description has servo models and a supply rating (``[power] current_a``), the
        setpoints' peak supply current is predicted from the arm's dynamics (gravity, payload,
        accelerations) and the servos' current models; a stream above the rating is refused
        unless ``force`` (a brown-out resets the board and drops the arm).

        Raises:
            ServoRangeError: A setpoint is outside the joint limits or not finite (nothing sent).
            CollisionError: With ``checker``, the motion collides (nothing sent; the error
                names the time and the pair).
            SupplyLimitError: The predicted peak supply current exceeds the rating (nothing sent).
            StreamError: Bad shapes or times, too fast for a joint, or a rate outside
                1..1000 Hz or slower than the board's watchdog allows (nothing sent).
            NakError: The board refused a setpoint.
        """
        rate_hz = check_rate(rate_hz, StreamError)
        dt_ms = max(1, round(1000.0 / rate_hz))
        watchdog_ms = round((self.info.watchdog if self.info else self.params.controller.watchdog) * 1000)
        if dt_ms > watchdog_ms:
            raise StreamError(
                "rate_hz",
                f"{rate_hz:g} Hz sends a setpoint every {dt_ms} ms, longer than the board's watchdog "
                f"({watchdog_ms} ms): stream at >= {1000 / watchdog_ms:g} Hz",
            )
        times, q = samples(trajectory, rate_hz, self.servo.n_joints, StreamError)
        ticks = self.servo.ticks(q)
        check_motion(
            trajectory,
            times,
            q,
            params=self.params,
            names=self.servo.names,
            velocity=self.params.velocity_limit,
            check_speed=check_speed,
            checker=checker,
            force=force,
            arm=lambda: self.arm,
            speed_error=StreamError,
            input_error=BridgeInputError,
        )
        period = 1.0 / rate_hz
        retries0 = self.retry_count
        max_rtt = 0.0
        clock, clock_name = self._clock()
        t0 = clock()
        first_sent = last_sent = t0
        for k, row in enumerate(ticks):
            wait = t0 + k * period - clock()
            while wait > 0:  # a board clock never runs ahead of the host's: sleep, then look again
                time.sleep(wait)
                wait = t0 + k * period - clock()
            self._stream_index = (self._stream_index + 1) & 0xFFFF
            last_sent = clock()  # the rate is the one of the setpoints' frames, without the last round trip
            if k == 0:
                first_sent = last_sent
            t = time.monotonic()
            self._transact(Command.STREAM, stream_data(self._stream_index, dt_ms, [int(x) for x in row]))
            max_rtt = max(max_rtt, time.monotonic() - t)
            if progress is not None:
                progress(k + 1, len(ticks))
        duration = last_sent - first_sent
        self.stop(halt=False)
        n = len(ticks)
        return StreamReport(
            setpoints=n,
            retries=self.retry_count - retries0,
            duration=duration,
            rate_hz=(n - 1) / duration if n > 1 and duration > 0 else 0.0,
            max_rtt=max_rtt,
            clock=clock_name,
        )

    def _clock(self) -> tuple[Callable[[], float], str]:
        """The clock to pace by: an emulated board's own (``board.board_time``), else the host's."""
        board_time = getattr(self.board, "board_time", None)
        return (board_time, "board") if board_time is not None else (time.monotonic, "host")

    # -- frames -------------------------------------------------------------------------
    def send_raw(self, data: bytes) -> None:
        """Write raw bytes to the port (for tests of the firmware's error handling)."""
        self._link.send_raw(data)

    def read_frames(self, wait: float) -> list[Frame | ProtocolError]:
        """Every frame (or undecodable block) that arrives within ``wait`` seconds."""
        return self._link.read_frames(wait)

    def request(self, cmd: int, data: bytes = b"") -> Frame:
        """Send one command and return the board's reply frame (NAKs raise :class:`NakError`)."""
        return self._link.transact(cmd, data)

    def _port(self) -> serial.Serial:
        return self._link.port()

    def _transact(self, cmd: int, data: bytes = b"") -> Frame:
        return self._link.transact(cmd, data)
