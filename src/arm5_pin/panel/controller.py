"""The panel's controller: every motion the page asks for, checked and streamed to the hardware.

:class:`PanelController` owns an opened :class:`~arm5_pin.hardware.driver.ServoDriver` (the
Mega2560 firmware's: :class:`~arm5_pin.hardware.bridge.ServoBridge`) and runs one control
thread at ``rate_hz`` (50 Hz) that sends the next setpoint of the current motion
(:meth:`~arm5_pin.hardware.driver.ServoDriver.send_setpoint`) and polls the hardware's state for
the live twin. A motion (:mod:`arm5_pin.panel.motions`) is one of:

* ``target``: the joints go to a target (the page's sliders) at ``speed`` times each joint's
  speed limit;
* ``jog``: the tool moves along axes of the base or tool frame, one setpoint per period from
  :class:`arm5_pin.motion.jog.JogController` (the logic of ``arm5 jog``: the resolved-rate IK
  :func:`arm5_pin.ik.jog_step`, joints at a limit frozen, with a scene slowed near obstacles and
  stopped before contact), either while the page holds the button (it repeats the request;
  without a repeat within ``jog_hold`` s the jog ends: a deadman) or for one step of a given
  length;
* ``trajectory``: a planned move (:func:`arm5_pin.trajectory.plan_move`) to an IK target, or a
  program of :mod:`arm5_pin.planning.program` (joint S-curves and straight tool lines, planned
  as a whole by :func:`~arm5_pin.planning.program.plan_program`: :mod:`arm5_pin.panel.programs`),
  streamed sample by sample.

Every value is checked as the library checks it before anything moves: joint angles by the
driver's limits (:meth:`~arm5_pin.hardware.driver.DriverLimits.check`, the check the driver
applies), every setpoint again before it is sent, and, with a
:class:`~arm5_pin.collision.CollisionChecker` (or any collision callable ``is_free(q) -> bool``),
every target, every planned sample and every setpoint (a configuration in collision is never
sent; a motion that reaches one stops before it, and the colliding links are kept in
:attr:`PanelController.collision` for the page). Streaming keeps the hardware's watchdog
armed, so a host that dies mid-motion leaves the arm holding (or releasing, as the
description says) within the watchdog time. What the page shows is built in
:mod:`arm5_pin.panel.view`.

The live twin (:class:`~arm5_pin.hardware.twin.LiveTwin`, fed with every setpoint and every
state the control thread reads) gives the tracking error: commanded minus actual, where actual
is the measured pose when the servos measure it (bus servos), else the emulated servo model
when the board has one, else the pose the board reports.

What the hardware reports per joint (measured angle, load, temperature, voltage, current) is
shown where :attr:`~arm5_pin.hardware.driver.ServoDriver.capabilities` says it exists; with
servo models in the description, the torque margin of every servo holding the commanded pose
(with the arm's payload) is computed outside the control thread, when the page's state is built
(:class:`~arm5_pin.hardware.twin.MarginMonitor`, at most every ``margin_interval`` s). A fault
a servo reports (:attr:`~arm5_pin.hardware.driver.JointState.faults`: overload, overheat,
voltage, ...) stops the motion, and the stop's reason names the joint and the fault.

E-STOP (:meth:`PanelController.estop`) runs in the caller's thread: it writes the ESTOP frame
first (:meth:`PanelController.estop_now`: no lock of the controller is taken before the frame is
on the port, so neither a control tick nor a command being checked can delay it), then cancels
the motion and confirms the board's state; the board stays in ESTOP until an explicit
:meth:`PanelController.enable`, and no motion starts in between. :meth:`PanelController.heartbeat`
must be called by the controlling page at least every ``heartbeat_timeout`` s while something
moves, or the motion stops.

Every stop that was not the normal end of a motion (E-STOP, the Stop button, a missing heartbeat,
the controlling page closing, a refused setpoint, a jog that cannot go further, a frame the board
refused) is kept with its reason in :attr:`PanelController.stop` for the page to show.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import _query, _validate
from .._query import CollisionQuery, as_query
from ..hardware.driver import CommandRefusedError, DriverError, JointState, ServoDriver, ServoRangeError
from ..hardware.twin import LiveTwin, MarginMonitor, TwinSample
from ..ik import solve_ik
from ..kinematics.model import Arm
from ..motion.jog import JogController
from ..planning.program import Program
from ..trajectory import plan_move
from . import programs, view
from .errors import PanelError, PanelInputError
from .motions import JogMotion, Motion, Pace, TargetMotion, TrajectoryMotion
from .programs import PROGRAM_NAME, TEACH_MOVES

__all__ = ["FRAMES", "JOG_MODES", "PROGRAM_NAME", "TEACH_MOVES", "PanelController", "Program"]

log = logging.getLogger(__name__)

#: Directions of a jog, in the base frame or in the tool frame.
FRAMES = ("base", "tool")
#: Jog modes: move while held, or one step of a given length.
JOG_MODES = ("hold", "step")
#: Longest jog step (m).
MAX_JOG_STEP = 0.05
#: Fastest tool speed of a jog (m/s).
MAX_JOG_SPEED = 0.2


@dataclass
class _JogScene:
    """The scene as :class:`~arm5_pin.motion.jog.JogController` asks for it."""

    is_free: Callable[[np.ndarray], bool]
    distance: Callable[[np.ndarray], float]


def _direction(value: object, field_name: str) -> np.ndarray:
    v = _validate.vector(value, field_name, 3, error=PanelInputError)
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        raise PanelInputError(field_name, f"must be a nonzero vector, got {v.tolist()}")
    return v / n


class PanelController:
    """Drives the hardware for the panel (see the module docstring).

    Args:
        driver: An opened :class:`~arm5_pin.hardware.driver.ServoDriver`.
        arm: The arm model, whose joints the driver drives (default for a driver that knows its
            description, the Mega2560's :class:`~arm5_pin.hardware.bridge.ServoBridge` and the
            Feetech bus driver: built from it). Its servo models and payload give the torque
            margins.
        is_free: Optional collision callable ``is_free(q) -> bool`` (rad); every target, every
            setpoint and every sample of a planned move is checked with it.
        checker: Optional :class:`~arm5_pin.collision.CollisionQuery` (the arm in its scene):
            ``is_free`` becomes its free (:func:`~arm5_pin.collision.is_free`, unless given), and a
            refusal names the colliding links (``checker.check``).
        rate_hz: Setpoint rate of the control thread (Hz).
        speed: Fraction (0..1] of each joint's speed and acceleration limit used by the panel's
            motions (the page can change it).
        jog_speed: Tool speed of a jog (m/s).
        jog_hold: A held jog ends this long after its last repeat (s).
        heartbeat_timeout: A motion stops when the controlling page's heartbeat is older (s).
            The page sends its heartbeats from a worker (its own thread), so a page busy
            drawing the 3-D view on a slow machine keeps beating.
        page_timeout: The page's worker stops beating when the page's own timers have not run
            for this long (s): a page that hangs stops the motion after ``page_timeout +
            heartbeat_timeout`` at most, a page that draws slowly does not.
        status_every: Poll the hardware's state every this many control periods.
        margin_interval: Shortest time between two computations of the torque margins (s).

    Raises:
        PanelInputError: No ``arm`` for a driver that does not know its arm, or an arm whose
            joints are not the driver's.
    """

    def __init__(
        self,
        driver: ServoDriver,
        arm: Arm | None = None,
        *,
        is_free: Callable[[np.ndarray], bool] | None = None,
        checker: CollisionQuery | None = None,
        rate_hz: float = 50.0,
        speed: float = 0.3,
        jog_speed: float = 0.03,
        jog_hold: float = 0.25,
        heartbeat_timeout: float = 2.0,
        page_timeout: float = 4.0,
        status_every: int = 2,
        margin_interval: float = 0.2,
    ) -> None:
        self.driver = driver
        self.limits = driver.limits
        self._loop_arm = arm if arm is not None else _arm_of(driver)
        if tuple(self._loop_arm.joint_names) != tuple(self.limits.names):
            raise PanelInputError(
                "arm", f"the arm's joints {self._loop_arm.joint_names} are not the driver's {list(self.limits.names)}"
            )
        self.params = self._loop_arm.params
        self.arm = Arm(self.params)  # for planning, under self._plan_lock (an Arm is not thread-safe)
        self.checker = None if checker is None else as_query(checker, "checker", PanelInputError)
        self._check_lock = threading.Lock()  # a checker's data is not thread-safe
        if is_free is None and checker is not None:
            is_free = lambda q: _query.is_free(self.checker, q)  # noqa: E731
        self.is_free: Callable[[np.ndarray], bool] | None = None
        if is_free is not None:
            free = is_free

            def checked(q: np.ndarray) -> bool:
                with self._check_lock:
                    return bool(free(q))

            self.is_free = checked
        #: What the jog asks of the scene: is_free, and with a checker the clearance (it slows
        #: down an approach, motion.jog.JogController).
        self._jog_scene: Any = self.is_free
        if checker is not None and self.is_free is not None:
            self._jog_scene = _JogScene(self.is_free, self._clearance)
        #: The last configuration refused for a collision: ``{"q", "links", "what"}`` (or None).
        self.collision: dict[str, Any] | None = None
        self.rate_hz = _validate.positive(rate_hz, "rate_hz", error=PanelInputError, unit="Hz")
        self.dt = 1.0 / self.rate_hz
        self._pace = Pace(self._loop_arm.velocity_limit, self.dt, self._check_speed(speed))
        self.jog_speed = self._check_jog_speed(jog_speed)
        self.jog_hold = _validate.positive(jog_hold, "jog_hold", error=PanelInputError, unit="s")
        self.heartbeat_timeout = _validate.positive(
            heartbeat_timeout, "heartbeat_timeout", error=PanelInputError, unit="s"
        )
        self.page_timeout = _validate.positive(page_timeout, "page_timeout", error=PanelInputError, unit="s")
        self.status_every = max(1, int(status_every))
        self.n = self.limits.n_joints
        self._lock = threading.RLock()  # controller state
        self._bridge_lock = threading.Lock()  # one exchange at a time with the hardware
        self._plan_lock = threading.Lock()
        self._motion: Motion | None = None
        self._streaming = False
        self._stop_pending: bool | None = None  # None: nothing; True: STOP(halt); False: STOP(finish)
        self._wake = threading.Event()
        self._last_beat = time.monotonic()
        #: The hardware's last state (:meth:`~arm5_pin.hardware.driver.ServoDriver.joint_state`).
        self.status: JointState | None = None
        self.status_time = 0.0
        self.rtt = 0.0
        self.naks = 0
        self.errors = 0
        self.events: list[tuple[float, str]] = []
        self.preview: dict[str, Any] | None = None
        #: Programs (:class:`arm5_pin.planning.program.Program`) by name.
        self.programs: dict[str, Program] = {}
        self.trace: list[list[float]] = []
        #: perf_counter times of the last E-STOP: entered, frame written, answered.
        self.last_estop: dict[str, float] = {}
        #: The last stop that was not a motion's normal end: ``{"reason", "kind", "time", "id"}``
        #: (kind: ``estop``, ``stop`` or ``fault``; time: Unix s), None before the first or once
        #: a new motion started.
        self.stop: dict[str, Any] | None = None
        self._stops = 0
        #: Set by an E-STOP, cleared by :meth:`enable`: no motion starts in between.
        self._estopped = threading.Event()
        self._estop_gen = 0  # E-STOPs so far (estop_now), and the last one confirmed
        self._confirmed_gen = 0
        self._confirm_lock = threading.Lock()
        #: perf_counter times of the last motion: created, its first setpoint written.
        self.last_motion_start: dict[str, float] = {}
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        #: Control periods run so far (the control thread's own clock: a wait for a motion can
        #: count periods instead of wall-clock seconds, which a busy machine stretches).
        self.ticks = 0
        #: The live twin: told every setpoint; its samples pair it with the board's pose.
        self.twin = LiveTwin(driver, use_status=False, max_samples=1)
        self.twin_sample: TwinSample | None = None
        #: The servos' torque margins holding the commanded pose (None: no servo models).
        self.margins: MarginMonitor | None = None
        if self._loop_arm.params.has_servo_models:
            self.margins = MarginMonitor(
                self._loop_arm,
                _validate.nonnegative(margin_interval, "margin_interval", error=PanelInputError, unit="s"),
            )
        self._fault_key: tuple[tuple[str, str], ...] = ()  # the faults reported last
        self.error_history: list[float] = []  # largest joint tracking error of recent samples (rad)
        self._poll_status()
        q0 = self.board_q()
        if q0 is None:
            q0 = self._loop_arm.neutral()
        self.q_cmd: np.ndarray = np.clip(np.asarray(q0, dtype=float), self.limits.lower, self.limits.upper)

    @property
    def bridge(self) -> ServoDriver:
        """The driver (:attr:`driver`)."""
        return self.driver

    @property
    def speed(self) -> float:
        """The fraction (0.01..1) of the joint speed limits the panel's motions use."""
        return self._pace.speed

    @speed.setter
    def speed(self, value: float) -> None:
        self._pace.speed = value

    # -- life cycle ------------------------------------------------------------------------
    def start(self) -> None:
        """Start the control thread."""
        if self._thread is not None:
            return
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="arm5-panel-control", daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop any motion (the board holds its pose) and the control thread."""
        self.halt("the panel stops")
        if self._thread is not None:
            time.sleep(2 * self.dt)
            self._running.clear()
            self._thread.join(timeout=5.0)
            self._thread = None
        with self._bridge_lock:
            if self._streaming:
                self._try(lambda: self.driver.stop(halt=True))
                self._streaming = False

    def __enter__(self) -> PanelController:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- events --------------------------------------------------------------------------
    def _event(self, text: str) -> None:
        log.info("%s", text)
        with self._lock:
            self.events.append((time.time(), text))
            del self.events[:-50]

    # -- safety ---------------------------------------------------------------------------
    def estop_now(self) -> float:
        """Write the ESTOP frame now and cancel the motion, without waiting for anything.

        No lock of the controller is taken before the frame is on the port (the bridge's own
        write lock is held only while a frame is written), so this never waits for a control
        tick, a collision check or a plan in another thread. Safe from any thread; follow it
        with :meth:`estop_confirm` (or call :meth:`estop`, which does both). Returns the
        ``perf_counter`` time at which the frame was written (s).
        """
        t0 = time.perf_counter()
        self._estop_gen += 1  # an enable in progress sees it and re-asserts the E-STOP
        self._estopped.set()  # before the frame: no tick or command starts a motion after it
        self._motion = None  # a plain assignment: the tick re-checks it before it writes a setpoint
        try:
            self.driver.estop_now()
        except (DriverError, OSError) as exc:
            self._event(f"E-STOP: the immediate frame failed: {exc}")
        t1 = time.perf_counter()
        self.last_estop = {"entered": t0, "written": t1}
        return t1

    def estop_confirm(self) -> float:
        """After :meth:`estop_now`: clear the motion state, send the bridge's own ESTOP (which
        waits for the frame in flight) and read the board's state. Returns the time from
        :meth:`estop_now` to the board's answer (s); 0 when that E-STOP was confirmed already
        (:meth:`enable` confirms a pending one first, so that a late confirmation never
        undoes the enable that followed it)."""
        with self._confirm_lock:
            return self._confirm()

    def _confirm(self) -> float:
        gen = self._estop_gen
        if gen == self._confirmed_gen:
            return 0.0
        with self._lock:
            self._motion = None
            self._stop_pending = None
            self.preview = None
        with self._bridge_lock:
            self._streaming = False
            self._try(self.driver.estop)
        t0 = self.last_estop.get("entered", time.perf_counter())
        dt = time.perf_counter() - t0
        self.last_estop = {**self.last_estop, "answered": t0 + dt}
        self._confirmed_gen = gen
        self._stopped("E-STOP", "estop")
        self._event(f"E-STOP ({dt * 1e3:.1f} ms to the board's answer)")
        self._poll_status()
        return dt

    def estop(self) -> float:
        """Emergency stop from any state: the ESTOP frame first (:meth:`estop_now`), then the
        motion state cleared and the board's answer (:meth:`estop_confirm`).

        Returns the time to the board's answer (s), waiting for the frame in flight included.
        The board stays in ESTOP, and no motion starts, until :meth:`enable`.
        """
        self.estop_now()
        return self.estop_confirm()

    def _stopped(self, reason: str, kind: str = "stop") -> None:
        """Keep the reason of a stop for the page (see :attr:`stop`)."""
        with self._lock:
            self._stops += 1
            self.stop = {"reason": reason, "kind": kind, "time": time.time(), "id": self._stops}

    def _start(self, motion: Motion) -> None:
        """Make ``motion`` the current one (state lock held): refused after an E-STOP until
        :meth:`enable`; clears the previous stop's reason."""
        if self._estopped.is_set():
            raise PanelError("the board is in E-STOP: enable it first")
        self._motion = motion
        self.stop = None

    def halt(self, reason: str = "stop") -> None:
        """Stop the motion where it is now; the board holds the pose."""
        with self._lock:
            had = self._motion is not None
            self._motion = None
            if self._streaming:
                self._stop_pending = True
        if had:
            self._stopped(reason, "stop")
            self._event(f"motion stopped: {reason}")

    def heartbeat(self) -> None:
        """The controlling page is alive (call at least every ``heartbeat_timeout`` s)."""
        self._last_beat = time.monotonic()

    def enable(self) -> None:
        """Arm the outputs (also the way out of an E-STOP); pulses start with the first motion, at
        the commanded pose (the ghost).

        Raises:
            PanelError: An E-STOP came while the board was being enabled (it stays in ESTOP).
        """
        with self._confirm_lock:
            self._confirm()  # an E-STOP not confirmed yet: before the enable, never after it
            gen = self._estop_gen
            with self._bridge_lock:
                self._streaming = False
                self._try(self.driver.enable, raise_=True)
                if self._estop_gen != gen:  # its frame may have reached the board before ENABLE
                    self._try(self.driver.estop)
                else:
                    self._estopped.clear()
        if self._estop_gen != gen:
            self._poll_status()
            raise PanelError("an E-STOP came during the enable: the board stays in ESTOP")
        self._event("enabled")
        self._poll_status()

    def disable(self) -> None:
        """Stop any motion and the pulses (the servos go limp)."""
        with self._lock:
            self._motion = None
            self._stop_pending = None
        with self._bridge_lock:
            self._streaming = False
            self._try(self.driver.disable, raise_=True)
        self._event("disabled")
        self._poll_status()

    # -- checks ----------------------------------------------------------------------------
    @staticmethod
    def _check_speed(value: object) -> float:
        v = _validate.real(value, "speed", error=PanelInputError)
        if not 0.01 <= v <= 1.0:
            raise PanelInputError("speed", f"must be 0.01..1 (a fraction of the joint limits), got {v!r}")
        return v

    @staticmethod
    def _check_jog_speed(value: object) -> float:
        v = _validate.positive(value, "jog_speed", error=PanelInputError, unit="m/s")
        if v > MAX_JOG_SPEED:
            raise PanelInputError("jog_speed", f"must be at most {MAX_JOG_SPEED} m/s, got {v!r}")
        return v

    def check_q(self, q: object, field_name: str = "q") -> np.ndarray:
        """``q`` (rad) checked as the driver checks it (joint ranges, finite) and by ``is_free``.

        Raises:
            ServoRangeError: Outside a joint range or not finite.
            PanelError: In collision.
        """
        v = _validate.vector(q, field_name, self.n, error=PanelInputError)  # numbers only: no "0.5", no true
        a = self.limits.check(v, field=field_name)
        if self.is_free is not None and not self.is_free(a):
            self._refuse(a, f"{field_name}: the configuration is in collision")
        return a

    def _clearance(self, q: np.ndarray) -> float:
        with self._check_lock:
            return float(self.checker.distance(q).distance)

    def _collision_links(self, q: np.ndarray) -> list[list[str]]:
        if self.checker is None:
            return []
        with self._check_lock:
            report = self.checker.check(q)
        return [list(pair) for pair in report.links]

    def _refuse(self, q: np.ndarray, what: str) -> None:
        """Keep ``q`` as the refused configuration (with its colliding links) and raise ``what``."""
        links = self._collision_links(q)
        with self._lock:
            self.collision = {"q": np.asarray(q, dtype=float).tolist(), "links": links, "what": what}
        pairs = ", ".join(f"{a} / {b}" for a, b in links)
        self._event(what + (f" ({pairs})" if pairs else ""))
        raise PanelError(what + (f" ({pairs})" if pairs else ""))

    def _target_path(self, q0: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The setpoints a ``target`` motion will send from ``q0`` (each joint at its speed)."""
        step = self._pace.step
        n = int(np.ceil(np.max(np.abs(target - q0) / step))) if np.any(target != q0) else 0
        out = [q0]
        q = q0.copy()
        for _ in range(n):
            q = q + np.clip(target - q, -step, step)
            out.append(q.copy())
        return np.array(out)

    def _require_enabled(self) -> None:
        if self._estopped.is_set():
            raise PanelError("the board is in E-STOP: enable it first")
        st = self.status
        if st is None or not st.enabled:
            name = str(st.detail.get("state", st.state.name)) if st is not None else "unknown"
            raise PanelError(f"the board is {name}: enable it first")

    def set_speed(self, value: object) -> None:
        """The fraction (0.01..1) of the joint speed limits the panel's motions use."""
        v = self._check_speed(value)
        with self._lock:
            self.speed = v

    # -- motions ---------------------------------------------------------------------------
    def set_joint(self, index: object, value: object) -> np.ndarray:
        """Move one joint to ``value`` (rad), the others to where they are going. Returns the target."""
        j = _validate.integer(index, "index", error=PanelInputError)
        if not 0 <= j < self.n:
            raise PanelInputError("index", f"expected a joint index 0..{self.n - 1}, got {j}")
        v = _validate.real(value, "value", error=PanelInputError, unit="rad")
        with self._lock:
            heading = self._motion.heading() if self._motion is not None else None
            q = (heading if heading is not None else self.q_cmd).copy()
        q[j] = v
        return self.move_joints(q, label=f"{self.limits.names[j]}")

    def move_joints(self, q: object, label: str = "joints") -> np.ndarray:
        """Go to the joint angles ``q`` (rad) at the panel's speed. Returns the checked target."""
        target = self.check_q(q, "q")
        self._require_enabled()
        if self.is_free is not None:  # the whole way there, setpoint by setpoint, before it starts
            with self._lock:
                q0 = self.q_cmd.copy()
            for k, qk in enumerate(self._target_path(q0, target)):
                if not self.is_free(qk):
                    self._refuse(qk, f"{label}: the move collides {k * self.dt:.2f} s after its start")
        with self._lock:
            self._start(TargetMotion(label=label, target=target, pace=self._pace))
            self.preview = None
            self.collision = None
        self._wake.set()
        return target

    def jog(
        self,
        direction: object,
        frame: str = "base",
        mode: str = "hold",
        step: float = 0.005,
        speed: float | None = None,
    ) -> None:
        """Move the tool along ``direction`` of the ``base`` or ``tool`` frame (position task).

        ``direction`` is an axis or a sum of axes of the frame (``[0, 0, 1]``, ``[1, -1, 0]``:
        the keys of a jog held together). ``mode="hold"``: until no repeat of the same request
        arrives within ``jog_hold`` s (the page repeats it while the button is held).
        ``mode="step"``: ``step`` m, then stop.
        """
        d = _direction(direction, "direction")
        nonzero = np.abs(d) > 1e-9
        if not np.allclose(np.abs(d[nonzero]), np.abs(d[nonzero]).max(), atol=1e-6):
            raise PanelInputError(
                "direction",
                f"a jog moves along the frame's axes (e.g. [0, 0, 1] or [1, -1, 0]), got {d.round(3).tolist()}",
            )
        keys = {("+" if x > 0 else "-") + axis for x, axis in zip(d, "xyz", strict=True) if abs(x) > 1e-9}
        if frame not in FRAMES:
            raise PanelInputError("frame", f"expected one of {', '.join(FRAMES)}, got {frame!r}")
        if mode not in JOG_MODES:
            raise PanelInputError("mode", f"expected one of {', '.join(JOG_MODES)}, got {mode!r}")
        length = _validate.positive(step, "step", error=PanelInputError, unit="m")
        if length > MAX_JOG_STEP:
            raise PanelInputError("step", f"must be at most {MAX_JOG_STEP} m, got {length!r}")
        v = self.jog_speed if speed is None else self._check_jog_speed(speed)
        self._require_enabled()
        with self._lock:
            m = self._motion
            now = time.monotonic()
            if mode == "hold" and m is not None and m.repeat(frame, d, now + self.jog_hold):
                return  # a repeat: keep going
            jogger = JogController(
                self._loop_arm,
                self.q_cmd,
                rate_hz=self.rate_hz,
                linear_speed=v,
                frame=frame,
                scene=self._jog_scene,
            )
            jogger.held = keys
            self._start(
                JogMotion(
                    label=f"jog {frame} {np.round(d, 3).tolist()}",
                    jogger=jogger,
                    arm=self._loop_arm,
                    direction=d,
                    frame=frame,
                    jog_speed=v,
                    dt=self.dt,
                    deadline=now + self.jog_hold if mode == "hold" else math.inf,
                    remaining=math.inf if mode == "hold" else length,
                )
            )
            self.preview = None
            self.collision = None
        self._wake.set()

    def jog_release(self) -> None:
        """End a held jog now."""
        with self._lock:
            if self._motion is not None and self._motion.release():
                self._motion = None
                if self._streaming:
                    self._stop_pending = True

    def _plan(self, q0: np.ndarray, q1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A rest-to-rest S-curve from q0 to q1 at the panel's speed, sampled and checked."""
        if np.allclose(q0, q1, atol=1e-9):
            return np.array([0.0]), q1[None, :].copy()
        with self._plan_lock:
            traj = plan_move(
                q0,
                q1,
                profile="scurve",
                arm=self.arm,
                velocity_limit=self.arm.velocity_limit * self.speed,
                acceleration_limit=self.arm.acceleration_limit * self.speed,
            )
        times, Q = traj.resample(self.rate_hz)
        Q = self.limits.check(Q, field="trajectory")
        if self.is_free is not None:
            for k, q in enumerate(Q):
                if not self.is_free(q):
                    self._refuse(q, f"the move collides at t = {times[k]:.2f} s")
        return times, Q

    def preview_target(self, position: object, approach: object | None = None) -> dict[str, Any]:
        """Solve the IK for a tool ``position`` (m, base frame) and optional ``approach`` axis, plan
        the move from the commanded pose and keep it as the preview. Returns its summary."""
        p = _validate.vector(position, "position", 3, error=PanelInputError)
        a = None if approach is None else _direction(approach, "approach")
        with self._lock:
            q0 = self.q_cmd.copy()
        with self._plan_lock:
            if a is None:
                r = solve_ik(self.arm, p, mode="position", q0=q0)
            else:
                r = solve_ik(self.arm, p, mode="position+axis", q0=q0, approach=a)
        if not r.success:
            with self._lock:
                self.preview = None
            raise PanelError(f"IK: {r.status.value if hasattr(r.status, 'value') else r.status}: {r.message}")
        q1 = self.check_q(r.q, "ik.q")
        times, Q = self._plan(q0, q1)
        with self._plan_lock:
            tool = self.arm.fk(Q)[:, :3, 3]
        prev = {
            "position": p.tolist(),
            "approach": None if a is None else a.tolist(),
            "q": q1.tolist(),
            "q_start": q0.tolist(),
            "duration": float(times[-1]),
            "path": tool.tolist(),
            "times": times,
            "Q": Q,
            "position_error": float(r.position_error),
        }
        with self._lock:
            self.preview = prev
        self._event(f"preview: {times[-1]:.2f} s to {np.round(p * 1e3, 1).tolist()} mm")
        return prev

    def run_preview(self) -> None:
        """Run the previewed move (refused if the arm moved since the preview)."""
        self._require_enabled()
        with self._lock:
            prev = self.preview
            if prev is None:
                raise PanelError("nothing previewed: preview a target first")
            if not np.allclose(prev["q_start"], self.q_cmd, atol=1e-6):
                self.preview = None
                raise PanelError("the arm moved since the preview: preview again")
            self._start(TrajectoryMotion(label="IK move", times=prev["times"], Q=prev["Q"], dt=self.dt))
            self.collision = None
            self.preview = None

    def teach(self, program: object, move: str = "joint") -> int:
        """Append the commanded pose to ``program`` (created if new) as a waypoint reached by a
        ``joint`` move (an S-curve) or a ``line`` move (the tool on a straight line). Returns the
        program's step count."""
        name = self._program_name(program)
        move = programs.check_move(move)
        with self._lock:
            q = self.q_cmd.copy()
            prog = self.programs.get(name)
            if prog is None:
                prog = Program(name, self.speed, {}, [])
                self.programs[name] = prog
            with self._plan_lock:
                wp = programs.teach(self.arm, prog, q, move)
            count = len(prog.steps)
        self._event(f"{name}: waypoint {wp} recorded ({move} move)")
        return count

    def add_program(self, name: object, waypoints: Sequence[object], moves: Sequence[str] | None = None) -> Program:
        """Add (or replace) a program through joint-space waypoints (rad, each checked), reached
        by joint moves (or ``moves[k]``: ``joint`` / ``line``)."""
        n = self._program_name(name)
        wps = [self.check_q(w, f"{n}.waypoints[{k}]") for k, w in enumerate(waypoints)]
        with self._plan_lock:
            prog = programs.through_waypoints(self.arm, n, wps, moves, self.speed)
        with self._lock:
            self.programs[n] = prog
        return prog

    def load_program(self, path: str | Path) -> Program:
        """Read a program file (:meth:`arm5_pin.planning.program.Program.load`) and keep it by its name.

        Raises:
            ProgramError: The file cannot be read (the field is named).
        """
        prog = Program.load(path)
        try:
            prog.name = self._program_name(prog.name, "name")
        except PanelInputError as exc:
            raise PanelInputError("name", f"{path}: {exc}") from exc
        with self._lock:
            self.programs[prog.name] = prog
        self._event(f"program {prog.name} loaded from {path}")
        return prog

    def save_program(self, name: object, path: str | Path) -> Path:
        """Write a program to ``path`` (TOML, :meth:`arm5_pin.planning.program.Program.save`)."""
        n = self._program_name(name, "name")
        with self._lock:
            prog = self.programs.get(n)
        if prog is None:
            raise PanelError(f"program: no program {n!r}")
        out = prog.save(path)
        self._event(f"program {n} saved to {out}")
        return out

    @staticmethod
    def _program_name(name: object, field_name: str = "program") -> str:
        """``name`` checked by :data:`~arm5_pin.panel.programs.PROGRAM_NAME` (one rule for teach,
        save, run and load)."""
        return programs.program_name(name, field_name)

    def _plan_program(self, prog: Program, q_start: np.ndarray) -> tuple[np.ndarray, list[int], list[str]]:
        """A program planned from ``q_start`` (every sample checked): its setpoints at the
        control rate, the first sample of each segment and the segments' labels."""
        with self._plan_lock:
            Q, starts, labels = programs.plan_setpoints(self.arm, prog, q_start, self.rate_hz, self.is_free)
        Q = self.limits.check(Q, field="program")
        return Q, starts, labels

    def run_program(self, name: object, loop: bool = False) -> None:
        """Run a program from the commanded pose through its steps (``loop``: again and again).

        The whole program (and, with ``loop``, the pass from its last waypoint back to its
        first) is planned and checked before anything moves.
        """
        n = self._program_name(name, "name")
        if not isinstance(loop, bool | np.bool_):
            raise PanelInputError("loop", f"expected true or false, got {loop!r}")
        loop = bool(loop)
        self._require_enabled()
        with self._lock:
            prog = self.programs.get(n)
            if prog is None or not prog.steps:
                raise PanelError(f"program: no program {n!r} with steps")
            q0 = self.q_cmd.copy()
        Q, starts, labels = self._plan_program(prog, q0)
        again = self._plan_program(prog, Q[-1]) if loop else None
        with self._lock:
            self._start(
                TrajectoryMotion(
                    label=f"program {n}",
                    times=np.arange(len(Q)) * self.dt,
                    Q=Q,
                    program=n,
                    starts=starts,
                    labels=labels,
                    loop_plan=again,
                    loop=loop,
                    dt=self.dt,
                )
            )
            self.preview = None
            self.collision = None
        self._wake.set()
        self._event(f"program {n} started ({len(prog.steps)} steps{', loop' if loop else ''})")

    def pause(self) -> None:
        """Pause a running program or move (stops where it is; :meth:`resume` goes on)."""
        with self._lock:
            m = self._motion
            if m is None:
                raise PanelError("nothing to pause")
            m.pause()
            if self._streaming:
                self._stop_pending = True

    def resume(self) -> None:
        """Resume a paused program or move from the sample where it stopped (a program's line
        moves stay on their lines)."""
        self._require_enabled()
        with self._lock:
            m = self._motion
            if m is None:
                raise PanelError("nothing paused")
            q_next = m.resume_point()
            if np.max(np.abs(q_next - self.q_cmd)) > 2 * float(np.max(self._loop_arm.velocity_limit)) * self.dt:
                raise PanelError("the arm moved since the pause: run the program again")
            m.paused = False
            self.stop = None
        self._wake.set()

    # -- the control thread ----------------------------------------------------------------
    def _try(self, fn: Callable[[], Any], raise_: bool = False) -> Any:
        """Call a driver function (driver lock held by the caller); count and log refusals."""
        t0 = time.perf_counter()
        try:
            out = fn()
        except CommandRefusedError as exc:
            self.naks += 1
            self._event(str(exc))
            if raise_:
                raise
            return None
        except DriverError as exc:
            self.errors += 1
            self._event(str(exc))
            if raise_:
                raise
            return None
        self.rtt = time.perf_counter() - t0
        return out

    def _poll_status(self) -> JointState | None:
        """Read the hardware's state (and sample the twin); ``None`` when the read failed."""
        with self._bridge_lock:
            st = self._try(self.driver.joint_state)
        if st is not None:
            with self._lock:
                self.status = st
                self.status_time = time.monotonic()
                q = self.board_q()
                if q is not None:
                    with self._plan_lock:
                        p = self.arm.fk(q)[:3, 3]
                    self.trace.append(p.tolist())
                    del self.trace[:-300]
                # the twin: this state (measured positions where the servos measure them),
                # the servo model of an emulated board (no serial traffic), the commanded pose
                s = self.twin.sample(st)
                self.twin_sample = s
                if s.error is not None:
                    self.error_history.append(float(np.max(np.abs(s.error))))
                    del self.error_history[:-100]
                self._check_faults(st)
        return st

    def _check_faults(self, st: JointState) -> bool:
        """A new fault reported by the servos stops the motion, its reason naming the joint and the
        fault (state lock held). Whether the servos report a fault now."""
        key = tuple((f.joint, f.kind) for f in st.faults)
        new = bool(key) and key != self._fault_key
        self._fault_key = key
        if new:
            if self._motion is not None:
                self._motion = None
                if self._streaming:
                    self._stop_pending = True
            why = view.fault_reason(st.faults)
            self._stopped(why, "fault")
            self._event(f"motion stopped: {why}")
        return bool(key)

    def board_q(self) -> np.ndarray | None:
        """The pose the hardware reports (rad), or None while it reports none on every joint."""
        st = self.status
        q = st.q if st is not None else None
        if q is None or not np.all(np.isfinite(q)):
            return None
        return np.array(q, dtype=float)

    def _tick(self, tick: int) -> None:
        now = time.monotonic()
        with self._lock:
            m = self._motion
            q_next = None
            if m is not None:
                if now - self._last_beat > self.heartbeat_timeout:
                    self._motion = None
                    self._stop_pending = True if self._streaming else None
                    m = None
                    why = f"no heartbeat from the controlling page for {self.heartbeat_timeout:g} s"
                    self._stopped(why, "fault")
                    self._event(f"motion stopped: {why}")
            if m is not None:
                q_next = m.next_setpoint(self.q_cmd, now)
                events, m.events = m.events, []
                for text in events:
                    self._event(text)
                if m.fault is not None:
                    self._stopped(m.fault, "fault")
                    self._event(m.fault)
                if q_next is None and not m.paused:
                    self._motion = None
                    if self._streaming:
                        self._stop_pending = False
            if q_next is not None:
                try:
                    q_next = self.limits.check(q_next, field="setpoint")
                    if self.is_free is not None and not self.is_free(q_next):
                        self._refuse(q_next, "the next setpoint is in collision")
                except (ServoRangeError, PanelError) as exc:
                    self._motion = None
                    self._stop_pending = True if self._streaming else None
                    self._stopped(str(exc), "fault")
                    self._event(f"motion stopped: {exc}")
                    q_next = None
            stop = self._stop_pending
            self._stop_pending = None
        if q_next is not None:

            def send(q: np.ndarray = q_next) -> bool:
                self.driver.send_setpoint(q, self.dt)
                return True

            refused = False
            with self._bridge_lock:
                with self._lock:
                    # not cancelled (E-STOP, halt) since it was computed
                    still = self._motion is m and not self._estopped.is_set()
                if still:
                    if m.first_sent is None:
                        m.first_sent = time.perf_counter()
                        self.last_motion_start = {"created": m.created, "sent": m.first_sent}
                    sent = self._try(send)
                    with self._lock:
                        if sent:
                            self._streaming = True
                            self.q_cmd = q_next
                            self.twin.command(q_next)
                        elif self._motion is m:
                            self._motion = None
                            refused = not self._estopped.is_set()
            if refused:  # a servo's fault names itself (its reason); anything else: see the events
                st = self._poll_status()
                with self._lock:
                    if st is None or not st.faults:
                        self._stopped("the board did not take the setpoint (see the events)", "fault")
        elif stop is not None:
            with self._bridge_lock:
                if self._streaming:
                    self._try(lambda: self.driver.stop(halt=stop))
                    self._streaming = False
        if tick % self.status_every == 0:
            self._poll_status()

    def _run(self) -> None:
        tick = 0
        t0 = time.monotonic()
        while self._running.is_set():
            try:
                self._tick(tick)
            except Exception:  # noqa: BLE001 - the loop must survive; the board watchdog covers the rest
                log.exception("panel control tick failed")
                with self._lock:
                    self._motion = None
            tick += 1
            self.ticks = tick
            wait = t0 + tick * self.dt - time.monotonic()
            if wait > 0 and self._wake.wait(wait):  # a new motion: its first setpoint now
                t0 = time.monotonic() - tick * self.dt
            elif wait <= 0:
                t0 = time.monotonic() - tick * self.dt  # late: do not try to catch up
            self._wake.clear()

    # -- the page's view -----------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """Everything the page shows, as plain data (angles in rad, lengths in m, times in s)."""
        q_cmd = self.q_cmd  # replaced, never changed in place
        margin = None if self.margins is None else self.margins.update(q_cmd)  # outside the lock
        caps = self.driver.capabilities
        with self._lock:
            st = self.status
            q_board = self.board_q()
            return {
                "stop": None if self.stop is None else dict(self.stop),
                "margin": margin,
                "feedback": view.feedback_view(st, caps),
                "faults": view.faults_view(st),
                "q_cmd": self.q_cmd.tolist(),
                "q_board": None if q_board is None else q_board.tolist(),
                "motion": None if self._motion is None else self._motion.view(),
                "speed": self.speed,
                "programs": {k: len(p.steps) for k, p in self.programs.items()},
                "collision": None if self.collision is None else dict(self.collision),
                "twin": view.twin_view(self.twin_sample, self.error_history, self.twin.source),
                "preview": view.preview_view(self.preview),
                "events": [e[1] for e in self.events[-8:]],
                "link": {
                    "rtt_ms": self.rtt * 1e3,
                    "retries": int(st.detail.get("retries", 0)) if st is not None else 0,
                    "naks": self.naks,
                    "errors": self.errors,
                    "status_age_s": time.monotonic() - self.status_time if st is not None else None,
                },
                "board": view.board_view(st),
            }

    def joints_info(self) -> list[dict[str, Any]]:
        """Name and limits (rad) of each joint."""
        return view.joints_info(self.limits)

    def scene_view(self) -> dict[str, Any]:
        """What the 3-D scene shows: the commanded and reported poses, the tool trace, the preview."""
        with self._lock:
            q_board = self.board_q()
            prev = self.preview
            return {
                "q_cmd": self.q_cmd.tolist(),
                "q_board": None if q_board is None else q_board.tolist(),
                "trace": list(self.trace),
                "preview_full": view.scene_preview(prev),
                "collision": None if self.collision is None else dict(self.collision),
            }


def _arm_of(driver: ServoDriver) -> Arm:
    """The arm model of a driver that knows its description (the Mega2560's bridge, the Feetech
    bus driver: their ``params``)."""
    from ..description.params import ArmParams

    params = getattr(driver, "params", None)
    if isinstance(params, ArmParams):
        return Arm(params)
    raise PanelInputError("arm", f"give the arm model the {type(driver).__name__} drives")
