"""FeetechDriver: an arm's joints on Feetech STS3215 bus servos, behind the ServoDriver interface.

One bus (:class:`~.bus.FeetechBus`, 1 Mbaud by default) carries every joint's servo, each by
the ID the description gives it (``[servos.<joint>]`` with ``bus = "feetech"``, see
:mod:`arm5_pin.description.bus`). The driver:

* on :meth:`~FeetechDriver.open`, pings every configured ID and reads its model number: a
  missing servo, two servos answering one ID, a wrong model, or a homing-offset register that
  is not the one calibration left are typed errors naming the joint and the ID, and nothing
  moves;
* before torque goes on (:meth:`~FeetechDriver.enable`), reads each servo's supply voltage and
  refuses a supply outside the model's range (the STS3215 comes as a 7.4 V and a 12 V version
  with the same model number), then sets each goal to the measured position, so that nothing
  jumps;
* sends the goals of every joint in one SYNC_WRITE frame, and reads position, speed, load,
  voltage, temperature, current and the error bits of every servo with one SYNC_READ, as a
  :class:`~arm5_pin.hardware.driver.JointState` in SI units;
* maps 12-bit ticks to joint angles with each servo's zero tick and direction
  (``q = direction * (tick - zero_tick) * 2 pi / 4096``), unwrapping ticks inside the calibrated
  range, and checks every angle against the joint's limits (which lie inside the calibrated
  range) before anything is sent;
* stops the motion when a servo reports an error bit (overload, overheat, voltage, ...):
  the other servos hold where they are, the state is ``FAULT`` and :class:`ServoFaultError`
  names the joint;
* turns torque off on :meth:`~FeetechDriver.estop`; on a live stream
  (:meth:`~FeetechDriver.send_setpoint`) whose setpoints stop for longer than the description's
  ``[controller] watchdog_ms``, the host's watchdog ends the stream holding the last setpoint
  (``watchdog_action = "hold"``: the servos keep their goal) or turns torque off (``"release"``:
  the servos go limp). The STS3215 has no watchdog of its own: when the host process ends, the
  servos keep their last goal.

Example::

    params = ArmParams.load("so101.toml")
    with FeetechDriver("/dev/ttyACM0", params) as arm:
        arm.enable()
        arm.move_to([0.0, 0.2, -0.3, 0.0, 0.0, 0.5], duration=2.0)
        print(arm.wait_settled().load)
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Sequence

import numpy as np

from ..._query import CollisionQuery, as_query
from ..._validate import integer, nonnegative, positive
from ...description.bus import BusServo
from ...description.params import ArmParams
from ...description.servos import catalogue
from ...exceptions import ParamsError
from ...trajectory import Resampleable
from ..driver import (
    DriverCapabilities,
    DriverLimits,
    DriverState,
    JointFault,
    JointState,
    ServoRangeError,
    StreamReport,
)
from ..setpoints import RATE_RANGE_HZ, check_motion, check_rate, samples
from .bus import BusError, FeetechBus
from .checks import MODEL_NUMBERS, ServoInfo, check_servo, check_supply
from .emulated import emulated_bus
from .errors import (
    CalibrationMismatchError,
    DriverStateError,
    DuplicateIdError,
    FeetechDriverError,
    FeetechInputError,
    ServoFaultError,
    ServoMissingError,
    SupplyVoltageError,
    WrongModelError,
)
from .feedback import Feedback, bus_report, faults_of, in_si, read_feedback
from .goals import GOAL_SIZE, GOAL_START, MAX_SPEED_TICKS, goal_block, line_rate_hz, move_speed, setpoint_speed
from .protocol import FEEDBACK_SIZE, FEEDBACK_START, STS3215, TICKS_PER_TURN, VOLT_PER_COUNT, encode_value, sync_write
from .ticks import RAD_PER_TICK, TickMap
from .watchdog import HostWatchdog

log = logging.getLogger(__name__)

R = STS3215
#: A joint counts as at its goal within this many ticks.
SETTLE_TICKS = 3


class FeetechDriver:
    """An arm's joints on one Feetech STS bus (:class:`~arm5_pin.hardware.driver.ServoDriver`).

    Args:
        port: The bus's serial port (default: the description's ``[bus] port``).
        params: The arm description; every joint has a calibrated bus servo.
        timeout: How long to wait for a servo's answer (s; default: ``[bus] timeout_ms``).
        retries: How often an instruction is sent again after no or a damaged answer.
        bus: An open :class:`~.bus.FeetechBus` to use instead of opening ``port``.
        open: Open the bus and check the servos now (otherwise :meth:`open`).

    Raises:
        ParamsError: The description has no bus servos, or a joint is not calibrated.
        BusPortError, ServoMissingError, DuplicateIdError, WrongModelError,
        CalibrationMismatchError: From :meth:`open`.
    """

    def __init__(
        self,
        port: str | None = None,
        params: ArmParams | None = None,
        *,
        timeout: float | None = None,
        retries: int = 2,
        bus: FeetechBus | None = None,
        open: bool = True,
    ) -> None:
        if params is None:
            raise ParamsError("servos", "the description has no bus servos ([servos.<joint>] with bus = ...)")
        self._map = TickMap.of(params)  # every joint's servo calibrated
        self.params = params
        self.servos: tuple[BusServo, ...] = tuple(j.bus_servo for j in params.joints)  # type: ignore[misc]
        self.names = tuple(params.joint_names)
        self.ids = {n: s.id for n, s in zip(self.names, self.servos, strict=True)}
        spec = params.bus
        self.port_name = port or (spec.port if spec else None) or (bus.port_name if bus else None)
        if not self.port_name:
            raise FeetechInputError("port", "no port: give one, or [bus] port in the description")
        self.baud = spec.baud if spec else 1_000_000
        self.timeout = positive(
            timeout if timeout is not None else (spec.timeout if spec else 0.05),
            "timeout",
            error=FeetechInputError,
            unit="s",
        )
        self.retries = integer(retries, "retries", error=FeetechInputError, minimum=0, maximum=20)
        self._bus = bus
        self._own_bus = bus is None
        self.info: tuple[ServoInfo, ...] = ()
        n = len(self.servos)
        models = [catalogue()[s.model] for s in self.servos]
        self._vrange = [m.voltage_range for m in models]
        speed_cap = np.array(
            [
                sm.no_load_speed if sm is not None else MAX_SPEED_TICKS * RAD_PER_TICK
                for sm in (j.servo_model for j in params.joints)
            ]
        )
        self._limits = DriverLimits(
            names=self.names,
            lower=self._map.lower,
            upper=self._map.upper,
            velocity=np.minimum(params.velocity_limit, speed_cap),
            resolution=np.full(n, RAD_PER_TICK),
        )
        self._capabilities = DriverCapabilities(
            position_feedback=True,
            load_feedback=True,
            temperature_feedback=True,
            voltage_feedback=True,
            current_feedback=True,
            remembers_pose=True,
            per_joint_enable=True,
            board_clock=False,
            max_rate_hz=min(RATE_RANGE_HZ[1], line_rate_hz(n, self.baud)),
        )
        self._lock = threading.RLock()
        self._state = DriverState.DISABLED
        self._torque = np.zeros(n, dtype=bool)
        self._active = np.ones(n, dtype=bool)  # the joints that follow commands (enable(joints))
        #: The emulated bus this driver started for ``port="sim"`` (else ``None``).
        self.sim = None
        self._goal: np.ndarray | None = None  # the goals sent last (unwrapped ticks)
        self._move_end = 0.0
        self._faults: tuple[JointFault, ...] = ()
        self._last_feedback: Feedback | None = None
        self._last_setpoint = 0.0
        self._live = False  # a live stream of send_setpoint (watched by the host's watchdog)
        self._watchdog = HostWatchdog(
            params.controller.watchdog,
            self._lock,
            live=lambda: self._live and self._state == DriverState.STREAMING,
            last=lambda: self._last_setpoint,
            trip=self._watchdog_stop,
        )
        if open:
            self.open()

    # -- the interface's fields -----------------------------------------------------------
    @property
    def capabilities(self) -> DriverCapabilities:
        """Position, load, temperature, voltage and current feedback; per-joint torque."""
        return self._capabilities

    @property
    def limits(self) -> DriverLimits:
        """The joint limits (rad; inside each servo's calibrated range) and speeds (rad/s)."""
        return self._limits

    @property
    def bus(self) -> FeetechBus:
        """The open bus."""
        if self._bus is None:
            raise DriverStateError(f"the driver on {self.port_name!r} is closed", field="port")
        return self._bus

    @property
    def last_feedback(self) -> Feedback | None:
        """The feedback read last (by any command), or ``None``."""
        return self._last_feedback

    @property
    def watchdog_trips(self) -> int:
        """How often the host's watchdog stopped a live stream."""
        return self._watchdog.trips

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.servos)

    # -- connection ----------------------------------------------------------------------
    def open(self) -> tuple[ServoInfo, ...]:
        """Open the bus and check every configured servo: it answers its ID alone, reports its
        model's number, and holds the homing offset calibration left. Idempotent.

        Raises:
            BusPortError: The port cannot be opened.
            ServoMissingError, DuplicateIdError, WrongModelError, CalibrationMismatchError: Name
                the joint and the ID (the port is closed again; nothing was written).
        """
        if self._bus is not None and self.info:
            return self.info
        if self._bus is None:
            port = self.port_name
            if port == "sim":
                port = self._start_sim()
            try:
                self._bus = FeetechBus(port, self.baud, timeout=self.timeout, retries=self.retries)
            except BaseException:
                self._stop_sim()
                raise
        try:
            self.info = tuple(self._check_servo(n, s) for n, s in zip(self.names, self.servos, strict=True))
            self._torque = np.array([bool(self.bus.read(s.id, R["torque_enable"])) for s in self.servos])
        except BaseException:
            self.close()
            raise
        if self._torque.all():
            self._state = DriverState.HOLDING
            self._goal = self._unwrap(self.read_feedback().ticks)
        log.info("feetech bus on %s: %d servos (IDs %s)", self.port_name, len(self.info), list(self.ids.values()))
        return self.info

    def _start_sim(self) -> str:
        """Start an emulated bus of the description's servos (:func:`emulated_bus`)."""
        self.sim = emulated_bus(self.params)
        return self.sim.start()

    def _stop_sim(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None

    def _check_servo(self, joint: str, s: BusServo) -> ServoInfo:
        return check_servo(self.bus, joint, s, tries=self.retries + 1)

    def close(self) -> None:
        """Stop the watchdog and close the bus. The servos keep what they were told last (holding,
        or limp where torque is off); with ``watchdog_action = "release"`` torque goes off first."""
        self._watchdog.stop()
        if self._bus is not None:
            try:
                if self.params.controller.watchdog_action == "release" and self._torque.any():
                    self._torque_off()
            except BusError as exc:
                log.warning("could not turn torque off on close: %s", exc)
            finally:
                if self._own_bus:
                    self._bus.close()
                self._bus = None
        self._stop_sim()
        self.info = ()

    def __enter__(self) -> FeetechDriver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- ticks and angles ----------------------------------------------------------------
    def _unwrap(self, ticks: np.ndarray) -> np.ndarray:
        """Reported ticks (0..4095) as unwrapped ticks in each servo's band around its calibrated range."""
        return self._map.unwrap(ticks)

    def angles(self, ticks: np.ndarray) -> np.ndarray:
        """Joint angles (rad) of reported ticks ``(..., n)``."""
        return self._map.angles(ticks)

    def ticks(self, q: object, field: str = "q") -> np.ndarray:
        """Unwrapped goal ticks (rounded) of joint angles ``q`` (rad, ``(..., n)``), checked against
        the joint limits first.

        Raises:
            ServoRangeError: Outside a joint's limits, not finite, or the wrong shape (names the joint).
        """
        return self._map.ticks(q, field)

    # -- the bus -------------------------------------------------------------------------
    def read_feedback(self) -> Feedback:
        """One SYNC_READ of every servo's feedback block.

        Raises:
            ServoMissingError: A servo did not answer (names the joint).
        """
        fb = read_feedback(self.bus, self.names, self.servos)
        self._last_feedback = fb
        return fb

    def _faults_of(self, fb: Feedback) -> tuple[JointFault, ...]:
        return faults_of(fb, self.names, self.servos)

    def _write_goals(self, goal: np.ndarray, speed: np.ndarray, joints: Sequence[int] | None = None) -> None:
        """SYNC_WRITE goal position, goal time 0 and goal speed (tick/s, >= 1) to the joints (default:
        the joints that follow commands)."""
        idx = np.flatnonzero(self._active) if joints is None else joints
        data = {self.servos[j].id: goal_block(goal[j], speed[j]) for j in idx}
        self.bus.sync_write(GOAL_START, GOAL_SIZE, data)

    def _speed_limit_ticks(self) -> np.ndarray:
        return self._limits.velocity / RAD_PER_TICK

    def _torque_off(self, joints: Sequence[int] | None = None) -> None:
        idx = list(range(self.n_joints) if joints is None else joints)
        self.bus.write_values(R["torque_enable"], {self.servos[j].id: 0 for j in idx})
        self._torque[idx] = False

    def _raise_on_faults(self, fb: Feedback) -> None:
        faults = self._faults_of(fb)
        if not faults:
            return
        with self._lock:
            self._faults = faults
            self._state = DriverState.FAULT
            healthy = [j for j in range(self.n_joints) if not fb.status[j] and self._torque[j]]
            here = self._unwrap(fb.ticks)
            if healthy:
                self._write_goals(here, self._speed_limit_ticks(), healthy)
            self._goal = here
        raise ServoFaultError(faults, self.ids)

    # -- commands -----------------------------------------------------------------------
    def check_supply(self, fb: Feedback | None = None, joints: Sequence[int] | None = None) -> np.ndarray:
        """The supply voltage each servo measures (V), checked against its model's range.

        Raises:
            SupplyVoltageError: A servo's supply is outside its model's range (names the joint).
        """
        fb = fb or self.read_feedback()
        return check_supply(fb.voltage * VOLT_PER_COUNT, self.names, self.servos, self._vrange, joints)

    def enable(self, joints: object = None) -> None:
        """Torque on for every joint (or only ``joints``, indices): the supply voltage is checked
        first, and each goal is set to the measured position, so nothing moves. Clears an
        emergency stop or a fault that has gone. With ``joints``, only those follow the commands
        that come next; the others stay as they are (holding their goal, or limp where torque
        is off). ``enable()`` selects every joint again.

        Raises:
            SupplyVoltageError: A supply outside the model's range (torque stays off).
            ServoFaultError: A servo still reports an error.
            FeetechInputError: A bad joint index.
        """
        idx = self._joint_indices(joints)
        with self._lock:
            fb = self.read_feedback()
            self.check_supply(fb, idx)
            faults = [f for f in self._faults_of(fb) if self.names.index(f.joint) in idx]
            if faults:
                self._state = DriverState.FAULT
                self._faults = tuple(faults)
                raise ServoFaultError(faults, self.ids)
            here = self._unwrap(fb.ticks)
            goal = here.copy() if self._goal is None else self._goal.copy()
            start = [j for j in idx if not self._torque[j] or self._state in (DriverState.ESTOP, DriverState.FAULT)]
            goal[start] = here[start]  # torque comes on where the joint is
            acc = self._acceleration_register()
            if start:
                self.bus.write_values(R["acceleration"], {self.servos[j].id: acc for j in start})
                self._write_goals(goal, self._speed_limit_ticks(), start)
                self.bus.write_values(R["torque_enable"], {self.servos[j].id: 1 for j in start})
            self._torque[idx] = True
            self._active[:] = False
            self._active[idx] = True
            self._goal = goal
            self._faults = ()
            self._move_end = 0.0
            self._state = DriverState.HOLDING

    def _acceleration_register(self) -> int:
        acc = float(np.min(self.params.acceleration_limit)) / RAD_PER_TICK / 100.0
        return int(min(254, max(1, math.ceil(acc))))

    def _joint_indices(self, joints: object) -> list[int]:
        if joints is None:
            return list(range(self.n_joints))
        raw = [joints] if isinstance(joints, int | np.integer) else list(joints)  # type: ignore[call-overload]
        if not raw:
            raise FeetechInputError("joints", "name at least one joint")
        top = self.n_joints - 1
        return sorted({integer(j, "joints", error=FeetechInputError, minimum=0, maximum=top) for j in raw})

    def disable(self) -> None:
        """Torque off: the servos go limp."""
        with self._lock:
            self._torque_off()
            self._state = DriverState.DISABLED
            self._goal = None

    def estop(self) -> None:
        """Emergency stop: torque off on every servo at once (one SYNC_WRITE), then confirmed by
        reading each servo's torque register back. :meth:`enable` re-arms.

        Raises:
            DriverStateError: A servo still has torque on after the stop (names the joint).
        """
        self.estop_now()
        with self._lock:
            for j, s in enumerate(self.servos):
                if self.bus.read(s.id, R["torque_enable"]):
                    self._torque_off([j])
                    if self.bus.read(s.id, R["torque_enable"]):
                        raise DriverStateError(
                            f"{self.names[j]} (ID {s.id}): torque is still on after the E-STOP",
                            joint=self.names[j],
                            servo_id=s.id,
                            field="torque_enable",
                        )

    def estop_now(self) -> None:
        """Torque off on every servo in one SYNC_WRITE, without waiting for anything; safe from any
        thread (it does not wait for an exchange of another thread to end)."""
        self._state = DriverState.ESTOP
        self._goal = None
        off = encode_value(R["torque_enable"], 0)
        self.bus.send(sync_write(R["torque_enable"].address, 1, {s.id: off for s in self.servos}))
        self._torque[:] = False

    def _require_enabled(self, what: str) -> None:
        if self._state == DriverState.ESTOP:
            raise DriverStateError(f"{what}: emergency-stopped; enable() re-arms", field="state")
        if self._state == DriverState.FAULT:
            names = ", ".join(f"{f.joint}: {f.kind}" for f in self._faults)
            raise DriverStateError(f"{what}: a servo reported a fault ({names}); enable() re-arms", field="state")
        if not self._torque[self._active].all():
            off = [n for n, on, a in zip(self.names, self._torque, self._active, strict=True) if a and not on]
            raise DriverStateError(f"{what}: torque is off on {', '.join(off)}: enable() first", field="torque_enable")

    def move_to(self, q: object, duration: float = 1.0, *, checker: CollisionQuery | None = None) -> None:
        """Go to ``q`` (rad) in ``duration`` s: every servo's goal and a speed that gets it there in
        that time (its joint's speed limit at most), in one SYNC_WRITE; returns at once
        (:meth:`wait_settled` waits). The move starts from the measured position.

        With ``checker``, the straight joint-space line from the measured pose to ``q`` is checked
        for collisions first.

        Raises:
            ServoRangeError: ``q`` outside the limits (nothing sent).
            FeetechInputError: A bad ``duration``.
            CollisionError: With ``checker``, the move collides (nothing sent).
            DriverStateError: Torque is off, or after an E-STOP or a fault.
        """
        goal = self.ticks(q)
        if goal.shape != (self.n_joints,):
            raise ServoRangeError("q", "all", math.nan, f"expected {self.n_joints} joint angles, got {goal.shape}")
        duration = nonnegative(duration, "duration", error=FeetechInputError, unit="s", maximum=3600.0)
        with self._lock:
            self._require_enabled("move_to")
            fb = self.read_feedback()
            self._raise_on_faults(fb)
            here = self._unwrap(fb.ticks)
            if checker is not None:
                path = np.stack([self.angles(fb.ticks), np.asarray(q, dtype=float)])
                as_query(checker, "checker", FeetechInputError).require_free(path, "move_to")
            goal = self._merge(goal, here)
            vmax = self._speed_limit_ticks()
            speed = move_speed(goal, here, duration, vmax)
            self._write_goals(goal, speed)
            self._goal = goal
            self._move_end = time.monotonic() + float(np.max(np.abs(goal - here) / speed))
            self._state = DriverState.MOVING

    def _merge(self, goal: np.ndarray, here: np.ndarray) -> np.ndarray:
        """``goal`` for the joints that follow commands, the held goal (or the measured tick) elsewhere."""
        if self._active.all():
            return goal
        held = self._goal if self._goal is not None else here
        return np.where(self._active, goal, held)

    def _check_rate(self, rate_hz: float) -> float:
        rate_hz = check_rate(rate_hz, FeetechInputError)
        top = self._capabilities.max_rate_hz
        if rate_hz > top:
            raise FeetechInputError(
                "rate_hz",
                f"{rate_hz:g} Hz is above what the bus carries with feedback ({top:.0f} Hz for "
                f"{self.n_joints} servos at {self.baud} baud)",
            )
        return rate_hz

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
        """Stream a trajectory (or ``(times s, q rad)``) as setpoints at ``rate_hz`` (Hz), paced by
        the host's clock: each setpoint is one SYNC_WRITE of every joint's goal, followed by one
        SYNC_READ of the feedback. Every setpoint is checked before the first is sent (limits,
        speeds with a 2 % margin, collisions with ``checker``, the supply current with
        ``[power] current_a`` unless ``force``). A servo that reports an error stops the stream.
        Ends with the servos on their way to the last setpoint (``MOVING``; :meth:`wait_settled`
        waits until they hold it). The report's ``max_tracking_error`` is the largest difference
        between a setpoint and the position the servos measured right after it (rad).

        Raises:
            ServoRangeError, FeetechInputError, CollisionError, SupplyLimitError: Nothing sent.
            DriverStateError: Torque is off, or after an E-STOP or a fault.
            ServoFaultError: A servo reported an error: the others hold where they are.
        """
        rate_hz = self._check_rate(rate_hz)
        times, q = samples(trajectory, rate_hz, self.n_joints, FeetechInputError)
        goals = self.ticks(q)
        dt = np.diff(times)
        check_motion(
            trajectory,
            times,
            q,
            params=self.params,
            names=self.names,
            velocity=self._limits.velocity,
            check_speed=check_speed,
            checker=checker,
            force=force,
            arm=self._dynamics_arm,
            speed_error=FeetechInputError,
            input_error=FeetechInputError,
        )
        self._require_enabled("stream")
        period = 1.0 / rate_hz
        vmax = self._speed_limit_ticks()
        retries0 = self.bus.counters.retries
        max_rtt = max_error = 0.0
        t0 = time.monotonic()
        first = last = t0
        prev = self._goal if self._goal is not None else goals[0]
        with self._lock:
            self._state = DriverState.STREAMING
            self._live = False
        try:
            for k, row in enumerate(goals):
                wait = t0 + k * period - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
                if self._state != DriverState.STREAMING:  # an E-STOP or a stop from another thread
                    why = "emergency stop" if self._state == DriverState.ESTOP else self._state.value
                    raise DriverStateError(f"stream: stopped after {k} setpoints ({why})", field="state")
                last = time.monotonic()
                if k == 0:
                    first = last
                step = dt[k - 1] if k else period
                speed = self._setpoint_speed(row, prev, step, vmax)
                with self._lock:
                    row = self._merge(row, row)
                    self._write_goals(row, speed)
                    self._goal = row
                    fb = self.read_feedback()
                    self._raise_on_faults(fb)
                max_rtt = max(max_rtt, time.monotonic() - last)
                max_error = max(max_error, float(np.max(np.abs(self.angles(fb.ticks) - q[k]))))
                prev = row
                if progress is not None:
                    progress(k + 1, len(goals))
        finally:
            with self._lock:
                if self._state == DriverState.STREAMING:  # the servos finish the last setpoint
                    self._state = DriverState.MOVING
                    self._move_end = time.monotonic() + period
        n = len(goals)
        duration = last - first
        return StreamReport(
            setpoints=n,
            retries=self.bus.counters.retries - retries0,
            duration=duration,
            rate_hz=(n - 1) / duration if n > 1 and duration > 0 else 0.0,
            max_rtt=max_rtt,
            clock="host",
            max_tracking_error=max_error,
        )

    def _dynamics_arm(self):
        """The arm's model, for the supply check."""
        from ...kinematics.model import Arm

        return Arm(self.params)

    def send_setpoint(self, q: object, dt: float) -> None:
        """One live setpoint ``q`` (rad) to be reached in ``dt`` s (jog, panel): one SYNC_WRITE of
        the goals at the speed that gets there in ``dt``, then one SYNC_READ of the feedback.
        When setpoints stop for longer than ``[controller] watchdog_ms``, the host's watchdog
        ends the stream holding the last setpoint, or turns torque off (``watchdog_action =
        "release"``).

        Raises:
            ServoRangeError: ``q`` outside the limits (nothing sent).
            DriverStateError: Torque is off, or after an E-STOP or a fault.
            ServoFaultError: A servo reported an error: the others hold where they are.
        """
        goal = self.ticks(q)
        if goal.shape != (self.n_joints,):
            raise ServoRangeError("q", "all", math.nan, f"expected {self.n_joints} joint angles, got {goal.shape}")
        dt = positive(dt, "dt", error=FeetechInputError, unit="s", maximum=10.0)
        with self._lock:
            self._require_enabled("send_setpoint")
            prev = self._goal if self._goal is not None else goal
            goal = self._merge(goal, prev)
            speed = self._setpoint_speed(goal, prev, dt, self._speed_limit_ticks())
            self._write_goals(goal, speed)
            self._goal = goal
            self._state = DriverState.STREAMING
            self._live = True
            self._last_setpoint = time.monotonic()
            self._watchdog.start()
            fb = self.read_feedback()
            self._raise_on_faults(fb)

    def _setpoint_speed(self, goal: np.ndarray, prev: np.ndarray, dt: float, vmax: np.ndarray) -> np.ndarray:
        fb = self._last_feedback
        return setpoint_speed(goal, prev, dt, vmax, None if fb is None else self._unwrap(fb.ticks))

    def _watchdog_stop(self) -> None:
        """No setpoint for longer than ``[controller] watchdog_ms``: hold the last setpoint, or
        torque off (``watchdog_action = "release"``); the lock is held."""
        self._live = False
        limit = self.params.controller.watchdog
        try:
            if self.params.controller.watchdog_action == "release":
                log.warning("no setpoint for %.0f ms: torque off (watchdog_action = release)", limit * 1e3)
                self._torque_off()
                self._state = DriverState.DISABLED
                self._goal = None
            else:
                log.warning("no setpoint for %.0f ms: holding the last setpoint", limit * 1e3)
                self._state = DriverState.MOVING  # on the way to the last goal, then holding it
                self._move_end = time.monotonic()
        except BusError as exc:
            log.error("the watchdog could not stop the arm: %s", exc)

    def _halt(self) -> None:
        fb = self.read_feedback()
        here = self._merge(self._unwrap(fb.ticks), self._unwrap(fb.ticks))
        self._write_goals(here, self._speed_limit_ticks())
        self._goal = here
        self._state = DriverState.HOLDING

    def stop(self, halt: bool = True) -> None:
        """End a move or a live stream and hold: where the arm is now (``halt``), or at the last goal."""
        with self._lock:
            if self._state in (DriverState.MOVING, DriverState.STREAMING, DriverState.HOLDING):
                if halt:
                    self._halt()
                else:  # on the way to the last goal (wait_settled waits), then holding it
                    self._state = DriverState.MOVING
                    self._move_end = time.monotonic()
                self._live = False

    # -- state ---------------------------------------------------------------------------
    def joint_state(self) -> JointState:
        """Every servo's feedback now (one SYNC_READ), in joint angles and SI units."""
        with self._lock:
            fb = self.read_feedback()
            faults = self._faults_of(fb) or (self._faults if self._state == DriverState.FAULT else ())
            if self._state == DriverState.MOVING and self._settled(fb):
                self._state = DriverState.HOLDING
            state = self._state
            if faults and state not in (DriverState.ESTOP,):
                state = DriverState.FAULT
            goal = self._goal
        return JointState(
            state=state,
            time=fb.time,
            q_command=None if goal is None else self._map.goal_angles(goal),
            q_measured=self.angles(fb.ticks),
            **in_si(fb, self._map.direction),
            faults=faults,
            detail=self._detail(fb, state),
        )

    def _detail(self, fb: Feedback, state: DriverState) -> dict[str, object]:
        """The bus's own report: each servo's ID, reported tick, status bits and moving flag, the
        watchdog's trips and the line's counters (for displays; control never reads it)."""
        return bus_report(fb, state, self.servos, self._torque, self.watchdog_trips, self.bus.counters)

    def _settled(self, fb: Feedback) -> bool:
        """The move's time is over, no servo moves, and each is within a tick of its goal (or the
        move's time is a second over: a servo under load may stay a few ticks off)."""
        now = time.monotonic()
        if now < self._move_end or fb.moving.any():
            return False
        if self._goal is None or now > self._move_end + 1.0:
            return True
        err = np.abs(self._unwrap(fb.ticks) - self._goal)[self._torque]
        return bool((err <= 1.0).all())

    def last_pose(self) -> np.ndarray:
        """The measured pose (rad): the servos know where they are, torque on or off."""
        return self.angles(self.read_feedback().ticks)

    def clock(self) -> float:
        """The host's monotonic clock (s): the servos have none the host can read."""
        return time.monotonic()

    def wait_time(self, seconds: float, *, timeout: float | None = None) -> JointState:
        """Wait ``seconds`` (s) of the host's clock; the state then."""
        seconds = nonnegative(seconds, "seconds", error=FeetechInputError, unit="s")
        time.sleep(seconds)
        return self.joint_state()

    def wait_settled(self, *, timeout: float = 120.0) -> JointState:
        """Wait until no move is under way (every servo at rest after the move's time); the state then.

        Raises:
            FeetechDriverError: Still moving after ``timeout`` s.
            ServoFaultError: A servo reported an error while moving.
        """
        timeout = positive(timeout, "timeout", error=FeetechInputError, unit="s")
        end = time.monotonic() + timeout
        while True:
            st = self.joint_state()
            if st.faults and self._state == DriverState.MOVING:
                self._raise_on_faults(self._last_feedback)  # type: ignore[arg-type]
            if st.state != DriverState.MOVING:
                return st
            if time.monotonic() > end:
                raise FeetechDriverError(f"still moving after {timeout:g} s", field="moving")
            time.sleep(0.01)


__all__ = [
    "FEEDBACK_SIZE",
    "FEEDBACK_START",
    "GOAL_SIZE",
    "GOAL_START",
    "MAX_SPEED_TICKS",
    "MODEL_NUMBERS",
    "RAD_PER_TICK",
    "SETTLE_TICKS",
    "TICKS_PER_TURN",
    "CalibrationMismatchError",
    "DriverStateError",
    "DuplicateIdError",
    "FeetechDriver",
    "FeetechDriverError",
    "FeetechInputError",
    "Feedback",
    "ServoFaultError",
    "ServoInfo",
    "ServoMissingError",
    "SupplyVoltageError",
    "WrongModelError",
    "check_servo",
    "emulated_bus",
    "line_rate_hz",
]
