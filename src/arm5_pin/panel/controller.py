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

The live twin (:class:`~arm5_pin.hands_on.twin.LiveTwin`, fed with every setpoint and every
state the control thread reads) gives the tracking error: commanded minus actual, where actual
is the measured pose when the servos measure it (bus servos), else the emulated servo model
when the board has one, else the pose the board reports.

What the hardware reports per joint (measured angle, load, temperature, voltage, current) is
shown where :attr:`~arm5_pin.hardware.driver.ServoDriver.capabilities` says it exists; with
servo models in the description, the torque margin of every servo holding the commanded pose
(with the arm's payload) is computed outside the control thread, when the page's state is built
(:class:`~arm5_pin.hands_on.twin.MarginMonitor`, at most every ``margin_interval`` s). A fault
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

The controller declares its state here and takes its behaviour from one part per concern:
:mod:`~arm5_pin.panel.control_loop` (the control thread, the state polling, the fault checks),
:mod:`~arm5_pin.panel.stops` (E-STOP, stop, enable, disable, the heartbeat),
:mod:`~arm5_pin.panel.clearance` (the collision checks), :mod:`~arm5_pin.panel.motion_commands`
(joint moves and jogs), :mod:`~arm5_pin.panel.preview` (the IK preview),
:mod:`~arm5_pin.panel.programs` (programs) and :mod:`~arm5_pin.panel.view` (the page's state).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import _validate
from .._query import CollisionQuery
from ..hands_on.twin import LiveTwin, MarginMonitor, TwinSample
from ..hardware.driver import JointState, ServoDriver
from ..kinematics.model import Arm
from ..planning.program import Program
from .clearance import Clearance
from .control_loop import ControlLoop
from .errors import PanelInputError
from .motion_commands import FRAMES, JOG_MODES, MotionCommands
from .motion_commands import MAX_JOG_SPEED as MAX_JOG_SPEED
from .motion_commands import MAX_JOG_STEP as MAX_JOG_STEP
from .motions import Motion, Pace
from .preview import Preview
from .programs import PROGRAM_NAME, TEACH_MOVES, ProgramCommands
from .stops import Stops
from .view import PageView

__all__ = ["FRAMES", "JOG_MODES", "PROGRAM_NAME", "TEACH_MOVES", "PanelController", "Program"]


class PanelController(ControlLoop, Stops, Clearance, MotionCommands, Preview, ProgramCommands, PageView):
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
        self._setup_clearance(checker, is_free)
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

    def __enter__(self) -> PanelController:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _arm_of(driver: ServoDriver) -> Arm:
    """The arm model of a driver that knows its description (the Mega2560's bridge, the Feetech
    bus driver: their ``params``)."""
    from ..description.params import ArmParams

    params = getattr(driver, "params", None)
    if isinstance(params, ArmParams):
        return Arm(params)
    raise PanelInputError("arm", f"give the arm model the {type(driver).__name__} drives")
