"""Jogging: move the arm from the keyboard (or a script of keys) through the resolved-rate IK.

:class:`JogController` is the logic without I/O: it holds the pose, the keys that are down,
the mode (Cartesian or joint), the frame (base or tool) and the selected joint, and
:meth:`JogController.step` gives the next setpoint, one control period ahead:

* Cartesian mode: the held keys give a direction in the chosen frame; the tool moves along it
  at ``linear_speed`` through :func:`arm5_pin.ik.jog_step` (damped least squares, damping
  switched on near singularities, joints at a limit frozen, every joint within its speed
  limit), in one of the IK's task modes (``position``: the orientation follows;
  ``position+axis``: the approach axis is held too); the rotation keys turn the tool about
  the x, y or z axis of the chosen frame at ``angular_speed`` with the tool point held (see
  *Rotation keys* below);
* joint mode: ``+``/``-`` turn the selected joint at ``joint_speed`` (capped at its speed
  limit), never past its range;
* with a scene (``is_free(q) -> bool``, optionally ``distance(q) -> m``), a step that comes
  closer than ``slow_distance`` to an obstacle is slowed in proportion to the clearance left,
  and a step into a collision is shortened (halved until free) or refused: the arm stops
  before contact.

The loop that runs it against the hardware is :class:`arm5_pin.hands_on.session.JogSession`.

Default keys (remappable with :func:`load_keymap`):

=========  ==============================================================
key        action
=========  ==============================================================
w / s      +x / -x of the chosen frame (Cartesian mode)
a / d      +y / -y
r / f      +z / -z
i / k      turn about +x / -x of the chosen frame (Cartesian mode)
y / h      turn about +y / -y
u / o      turn about +z / -z
t          toggle the frame: base_link / tool0
m          toggle joint mode
1 .. 9     select joint 1 .. 9 (joint mode)
\\+ / \\-  turn the selected joint (joint mode)
p          record the pose as a waypoint, reached by a joint move
l          record the pose as a waypoint, reached by a straight tool line
g          record a gripper / I/O step (a placeholder command)
space      emergency stop (ESTOP)
q          quit (the arm holds)
=========  ==============================================================

Rotation keys: the tool turns about the chosen frame's axis at ``angular_speed`` with the tool
point held: damped least squares on the Jacobian's angular rows and its linear rows, the
linear ones weighted heavily (the point does not move) and a drift of the point pulled back
(:meth:`JogController.turn_rates`); the damping stops the turn at a singularity. An arm
with fewer than six joints cannot turn the tool about every axis with the point held: the part
it cannot make is left out (the step's ``reason`` is ``"turn"``), never made by moving the
point. For a yaw / three pitch / roll arm (the paper's), two turns remain: about the pitch
axis (tool0 x) and about the approach axis (tool0 z, the wrist roll); a turn about tool0 y
does nothing. Translation keys held at the same time move the point as usual.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> c = JogController(Arm.default(), np.radians([90.0, 60.0, -30.0, 45.0, 90.0]))
    >>> c.handle(KeyEvent(0.0, "w", True)), sorted(c.held)
    (None, ['+x'])
    >>> bool(c.step().moving)
    True
"""

from __future__ import annotations

import logging
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from .._query import CollisionQuery, as_query, is_free
from .._validate import positive
from ..exceptions import InputError
from ..ik import jog_step, turn_rates
from ..kinematics.model import Arm

log = logging.getLogger(__name__)

#: Actions a key can be bound to.
ACTIONS = (
    "+x",
    "-x",
    "+y",
    "-y",
    "+z",
    "-z",
    "+rx",
    "-rx",
    "+ry",
    "-ry",
    "+rz",
    "-rz",
    "frame",
    "mode",
    "joint+",
    "joint-",
    "record",
    "record-line",
    "io",
    "estop",
    "quit",
) + tuple(f"select{k}" for k in range(1, 10))

#: The default key bindings: key -> action.
DEFAULT_KEYS: dict[str, str] = {
    "w": "+x",
    "s": "-x",
    "a": "+y",
    "d": "-y",
    "r": "+z",
    "f": "-z",
    "i": "+rx",
    "k": "-rx",
    "y": "+ry",
    "h": "-ry",
    "u": "+rz",
    "o": "-rz",
    "t": "frame",
    "m": "mode",
    "+": "joint+",
    "-": "joint-",
    "p": "record",
    "l": "record-line",
    "g": "io",
    " ": "estop",
    "q": "quit",
    **{str(k): f"select{k}" for k in range(1, 10)},
}

_KEY_NAMES = {"space": " ", "plus": "+", "minus": "-"}
_AXES = {"+x": (0, 1.0), "-x": (0, -1.0), "+y": (1, 1.0), "-y": (1, -1.0), "+z": (2, 1.0), "-z": (2, -1.0)}
_TURNS = {f"{k[0]}r{k[1]}": v for k, v in _AXES.items()}
_DISCRETE = {"frame", "mode", "record", "record-line", "io", "estop", "quit"} | {f"select{k}" for k in range(1, 10)}


class JogError(InputError):
    """A bad key script, key map or jog setting (the field is named)."""


@dataclass(frozen=True)
class KeyEvent:
    """A key going down or up at ``t`` seconds after the start.

    An input that is not a keyboard (a gamepad: :mod:`arm5_pin.hands_on.gamepad`) names the
    ``action`` itself (bypassing the key map) and, for an analog stick, the fraction of the
    speed it asks for (``value``, 0..1; keys ask for all of it).
    """

    t: float
    key: str
    down: bool
    action: str | None = None
    value: float = 1.0


def key_name(token: str) -> str:
    """The key a script token names (``space`` -> ``" "``)."""
    return _KEY_NAMES.get(token.lower(), token)


def load_keymap(path: str | Path | None = None, base: dict[str, str] | None = None) -> dict[str, str]:
    """Key bindings: ``base`` (default: :data:`DEFAULT_KEYS`) with a TOML file's ``[keys]`` over it.

    The file maps keys to actions, e.g. ``[keys]`` ``i = "+x"``, ``k = "-x"``; a key bound to
    ``""`` is unbound. A key bound to an action replaces that action's default key.

    Raises:
        JogError: An unknown action or a key that is not one character (or ``space`` ...).
    """
    keys = dict(DEFAULT_KEYS if base is None else base)
    if path is None:
        return keys
    data = tomllib.loads(Path(path).read_text(encoding="utf-8")).get("keys", {})
    for raw_key, action in data.items():
        key = key_name(raw_key)
        if len(key) != 1:
            raise JogError(f"keys.{raw_key}", "a key is one character, or space/plus/minus")
        if action == "":
            keys.pop(key, None)
            continue
        if action not in ACTIONS:
            raise JogError(f"keys.{raw_key}", f"unknown action {action!r} (one of {', '.join(ACTIONS)})")
        for k in [k for k, a in keys.items() if a == action]:
            del keys[k]
        keys[key] = action
    return keys


@runtime_checkable
class Scene(Protocol):
    """What the jog loop asks of a scene: whether a configuration is free of collisions."""

    def is_free(self, q: np.ndarray) -> bool: ...


@dataclass
class JogStep:
    """What one period did.

    Attributes:
        q: The setpoint for the end of the period (rad).
        moving: Whether any motion key is held (and the step is not refused).
        scale: Fraction of the asked speed actually used (1: all; lower near limits, speed
            limits, singularities or obstacles; 0: refused).
        reason: Why it was slowed or refused (``""``, ``"limit"``, ``"collision"``, ...).
    """

    q: np.ndarray
    moving: bool
    scale: float = 1.0
    reason: str = ""


class CheckerScene:
    """A :class:`~arm5_pin.collision.CollisionQuery` (e.g. :class:`arm5_pin.collision.CollisionChecker`)
    as the jog loop's scene: ``is_free(q)`` and ``distance(q)`` (m), so that a step towards an
    obstacle slows down and stops before contact.
    """

    def __init__(self, checker: CollisionQuery) -> None:
        self.checker = as_query(checker, "checker", JogError)

    def is_free(self, q: np.ndarray) -> bool:
        return bool(is_free(self.checker, q))

    def distance(self, q: np.ndarray) -> float:
        return float(self.checker.distance(q).distance)


class JogController:
    """The jog logic: keys in, setpoints out, no I/O.

    Args:
        arm: The arm.
        q0: The pose to start from (rad).
        rate_hz: Control rate (Hz): one setpoint per period.
        linear_speed: Tool speed in Cartesian mode (m/s).
        angular_speed: Tool turning speed of the rotation keys (rad/s).
        joint_speed: Joint speed in joint mode (rad/s), capped at each joint's limit.
        frame: ``"base"`` or ``"tool"``: the axes of the Cartesian keys.
        mode: ``"cartesian"`` or ``"joint"``.
        task: IK task mode in Cartesian mode: ``"position"`` or ``"position+axis"``.
        keymap: Key -> action (default :data:`DEFAULT_KEYS`).
        scene: A :class:`~arm5_pin.collision.CollisionQuery` (its clearance slows an approach),
            or ``is_free(q) -> bool`` (a callable or an object with ``is_free``); an object
            with ``distance(q) -> m`` too gets slowed down near obstacles.
        slow_distance: Clearance below which an approaching step is slowed (m).
        stop_distance: Clearance at which it stops (m).
    """

    def __init__(
        self,
        arm: Arm,
        q0: np.ndarray,
        *,
        rate_hz: float = 50.0,
        linear_speed: float = 0.03,
        angular_speed: float = 0.5,
        joint_speed: float = 0.5,
        frame: str = "base",
        mode: str = "cartesian",
        task: str = "position",
        keymap: dict[str, str] | None = None,
        scene: Scene | Callable[[np.ndarray], bool] | None = None,
        slow_distance: float = 0.03,
        stop_distance: float = 0.005,
    ) -> None:
        self.arm = arm
        self.q = arm.check_q(q0, field="q0").copy()
        if not arm.within_limits(self.q, tol=1e-9):
            raise JogError("q0", f"{np.degrees(self.q).round(2).tolist()} deg is outside the joint limits")
        self.rate_hz = positive(rate_hz, "rate_hz", error=JogError, unit="Hz")
        if self.rate_hz < 50.0:
            raise JogError("rate_hz", f"jogging streams at 50 Hz or more, got {rate_hz:g}")
        self.dt = 1.0 / self.rate_hz
        self.linear_speed = positive(linear_speed, "linear_speed", error=JogError, unit="m/s")
        self.angular_speed = positive(angular_speed, "angular_speed", error=JogError, unit="rad/s")
        self.joint_speed = positive(joint_speed, "joint_speed", error=JogError, unit="rad/s")
        if frame not in ("base", "tool"):
            raise JogError("frame", f"expected 'base' or 'tool', got {frame!r}")
        if mode not in ("cartesian", "joint"):
            raise JogError("mode", f"expected 'cartesian' or 'joint', got {mode!r}")
        if task not in ("position", "position+axis"):
            raise JogError("task", f"expected 'position' or 'position+axis', got {task!r}")
        self.frame, self.mode, self.task = frame, mode, task
        self.keymap = dict(DEFAULT_KEYS if keymap is None else keymap)
        self.selected = 0
        self.held: set[str] = set()
        #: Fraction of the speed each held action asks for (an analog stick; keys: 1).
        self.gain: dict[str, float] = {}
        if isinstance(scene, CollisionQuery):
            scene = CheckerScene(scene)
        if scene is None:
            self._is_free: Callable[[np.ndarray], bool] | None = None
        elif isinstance(scene, Scene):
            self._is_free = scene.is_free
        elif callable(scene):
            self._is_free = scene
        else:
            raise JogError(
                "scene", f"expected a CollisionQuery, an is_free(q) callable or None, got {type(scene).__name__}"
            )
        self._distance = getattr(scene, "distance", None)
        self._hold_point: np.ndarray | None = None  # where the tool point stays while turning
        self.slow_distance = positive(slow_distance, "slow_distance", error=JogError, unit="m")
        self.stop_distance = positive(stop_distance, "stop_distance", error=JogError, unit="m")

    # -- keys ------------------------------------------------------------------------------
    def handle(self, event: KeyEvent) -> str | None:
        """Apply a key event; returns the discrete action it triggers (``estop``, ``quit``,
        ``record``, ``record-line``, ``io``), handled by the caller, else ``None``."""
        action = event.action or self.keymap.get(event.key)
        if action is None:
            if event.down:
                log.info("key %r is not bound", event.key)
            return None
        if action not in _DISCRETE:
            if event.down:
                self.held.add(action)
                self.gain[action] = float(np.clip(event.value, 0.0, 1.0))
            else:
                self.held.discard(action)
                self.gain.pop(action, None)
            return None
        if not event.down:
            return None
        if action == "frame":
            self.frame = "tool" if self.frame == "base" else "base"
            log.info("jog frame: %s", self.frame)
        elif action == "mode":
            self.mode = "joint" if self.mode == "cartesian" else "cartesian"
            self.release_all()
            log.info("jog mode: %s", self.mode)
        elif action.startswith("select"):
            j = int(action[6:]) - 1
            if j < self.arm.nq:
                self.selected = j
                log.info("jog joint: %s", self.arm.joint_names[j])
        else:
            return action
        return None

    def release_all(self) -> None:
        """Forget every held key (the deadman: nothing moves until a key goes down again)."""
        self.held.clear()
        self.gain.clear()

    # -- motion ----------------------------------------------------------------------------
    def direction(self) -> np.ndarray:
        """Direction of the held Cartesian keys in ``base_link`` axes (zero: none).

        A unit vector for keys; an analog stick's partial deflection (:attr:`gain`) gives a
        shorter one (a slower motion), never a longer one."""
        return self._held_unit(_AXES)

    def turn(self) -> np.ndarray:
        """Axis of the held rotation keys in ``base_link`` axes (zero: none), scaled like
        :meth:`direction`."""
        return self._held_unit(_TURNS)

    def _held_unit(self, keys: dict[str, tuple[int, float]]) -> np.ndarray:
        """Sum of the held keys' signed axes (``keys``: action -> (axis, sign)), each weighted by its
        :attr:`gain`, shortened to unit length when longer, in ``base_link`` axes (turned by the
        tool's orientation in the tool frame); zero when none is held."""
        v = np.zeros(3)
        for a in self.held:
            if a in keys:
                axis, sign = keys[a]
                v[axis] += sign * self.gain.get(a, 1.0)
        n = float(np.linalg.norm(v))
        if n == 0.0:
            return v
        if n > 1.0:
            v /= n
        if self.frame == "tool":
            v = self.arm.fk(self.q)[:3, :3] @ v
        return v

    def turn_rates(self, omega: np.ndarray, hold: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Joint rates (rad/s) that turn the tool as near to ``omega`` (rad/s, ``base_link``
        axes) as the arm can with the tool point held, and the angular velocity they give:
        :func:`arm5_pin.ik.turn_rates` from :attr:`q` with :attr:`POINT_WEIGHT` and
        :attr:`TURN_DAMPING`, joints that would cross a limit within one period frozen.
        """
        return turn_rates(
            self.arm, self.q, omega, hold, dt=self.dt, point_weight=self.POINT_WEIGHT, damping=self.TURN_DAMPING
        )

    #: Weight of the tool point against the turn in :meth:`turn_rates` (1/m: 1 mm weighs as 0.1 rad).
    POINT_WEIGHT = 100.0
    #: Damping of :meth:`turn_rates` (rad/s per unit of task error).
    TURN_DAMPING = 0.05

    def _cartesian(self, v: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, float, str]:
        angular = np.zeros(3) if self.task == "position+axis" and not w.any() else None
        reason = ""
        scale = 1.0
        if v.any():
            q_next, r = jog_step(self.arm, self.q, self.linear_speed * v, angular, dt=self.dt, mode=self.task)
            reason = "limit" if r.blocked else ("speed" if r.scale < 1.0 else ("singular" if r.damped else ""))
            scale = r.scale
        else:
            q_next = self.q.copy()
        if not w.any():
            self._hold_point = None
            return q_next, scale, reason
        omega = self.angular_speed * w
        hold = None
        if v.any():
            self._hold_point = None
        else:  # only turning: pull the point back where the turn started (second-order drift)
            p = self.arm.fk(self.q)[:3, 3]
            if self._hold_point is None:
                self._hold_point = p
            hold = 0.5 * (self._hold_point - p) / self.dt
        qd, achieved = self.turn_rates(omega, hold)
        if np.linalg.norm(achieved - omega) > 0.05 * self.angular_speed:
            reason = "turn"  # part of the turn needs the tool point to move: left out
        delta = (q_next - self.q) + qd * self.dt
        vmax = self.arm.velocity_limit * self.dt
        f = float(min(1.0, np.min(vmax / np.maximum(np.abs(delta), 1e-15))))
        if f < 1.0:  # every joint within its speed limit, the motion's direction kept
            delta *= f
            scale *= f
            reason = reason or "speed"
        return np.clip(self.q + delta, self.arm.lower, self.arm.upper), scale, reason

    def _candidate(self) -> tuple[np.ndarray, float, str] | None:
        if self.mode == "cartesian":
            v, w = self.direction(), self.turn()
            if not v.any() and not w.any():
                return None
            return self._cartesian(v, w)
        sign = ("joint+" in self.held) * self.gain.get("joint+", 1.0) - ("joint-" in self.held) * self.gain.get(
            "joint-", 1.0
        )
        if sign == 0:
            return None
        j = self.selected
        speed = min(self.joint_speed, float(self.arm.velocity_limit[j]))
        q_next = self.q.copy()
        q_next[j] = np.clip(self.q[j] + sign * speed * self.dt, self.arm.lower[j], self.arm.upper[j])
        at_limit = abs(q_next[j] - self.q[j]) < 0.5 * abs(sign) * speed * self.dt
        return q_next, 1.0, "limit" if at_limit else ""

    def step(self) -> JogStep:
        """The setpoint one period ahead; updates :attr:`q` to it."""
        cand = self._candidate()
        if cand is None:
            return JogStep(self.q.copy(), False, 0.0, "")
        q_next, scale, reason = cand
        delta = q_next - self.q
        if self._distance is not None:
            d_now, d_next = float(self._distance(self.q)), float(self._distance(q_next))
            if d_next < d_now:  # approaching: slow down with the clearance left
                f = (d_next - self.stop_distance) / (self.slow_distance - self.stop_distance)
                f = float(np.clip(f, 0.0, 1.0))
                if f < 1.0:
                    delta *= f
                    scale *= f
                    reason = "obstacle"
        if self._is_free is not None:
            f = 1.0
            for _ in range(8):
                if self._is_free(self.q + f * delta):
                    break
                f *= 0.5
            else:
                f = 0.0
            if f < 1.0:
                delta *= f
                scale *= f
                reason = "collision"
        if not np.any(np.abs(delta) > 1e-12):
            return JogStep(self.q.copy(), False, 0.0, reason or "limit")
        self.q = np.clip(self.q + delta, self.arm.lower, self.arm.upper)
        return JogStep(self.q.copy(), True, scale, reason)
