"""Jogging from a gamepad (``arm5 jog --gamepad``), read through ``pygame``'s event queue.

``pygame`` is an optional extra: ``pip install 'arm5-pin[gamepad]'``. :class:`GamepadInput`
is a key source for :class:`~arm5_pin.hands_on.session.JogSession` like the keyboard's: it turns
the joystick events of pygame's event queue (``JOYAXISMOTION``, ``JOYBUTTONDOWN``,
``JOYBUTTONUP``, ``JOYDEVICEREMOVED``) into :class:`~arm5_pin.motion.jog.KeyEvent` s that
name the jog action directly, with the stick's deflection as the fraction of the speed:

* a stick axis past the dead zone holds a motion action (``+x`` ... in Cartesian mode, the
  selected joint's ``joint+`` / ``joint-`` in joint mode) at a speed that grows from 0 at the
  edge of the dead zone to the full speed at the end of its travel;
* a stick let go (back inside the dead zone) releases the action: the deadman, exactly as a
  released key (the session sends STOP in the next period); a gamepad that is unplugged
  releases everything;
* buttons trigger the discrete actions (ESTOP, record a waypoint, mode toggle, ...).

Default mapping (the SDL numbering of an Xbox-style pad on Linux; other pads number their
axes and buttons differently: remap them with :func:`load_gamepad_map`):

==============================  ==============================================
input                           action
==============================  ==============================================
left stick up / down (axis 1)   +x / -x (Cartesian); the selected joint + / -
left stick left / right (ax 0)  +y / -y
right stick up / down (axis 4)  +z / -z
right stick left/right (ax 3)   turn about +z / -z
button 0 (A)                    record the pose (joint move)
button 1 (B)                    emergency stop (ESTOP)
button 2 (X)                    record the pose (straight tool line)
button 3 (Y)                    toggle joint mode
button 4 / 5 (LB / RB)          select the previous / next joint
button 6 (back)                 toggle the frame: base_link / tool0
button 7 (start)                quit (the arm holds)
==============================  ==============================================

A stick's up is its negative direction (SDL). The dead zone is 0.15 of the travel.

A mapping file is TOML::

    dead_zone = 0.2
    joint_axis = 1          # the axis that turns the selected joint in joint mode
    [axes]                  # axis number = [action when negative, action when positive]
    1 = ["+x", "-x"]
    0 = ["+y", "-y"]
    [buttons]               # button number = action ("" unbinds)
    1 = "estop"

Example:
    >>> m = GamepadMap()
    >>> m.axes[1], m.buttons[1], m.dead_zone
    (('+x', '-x'), 'estop', 0.15)
    >>> round(m.scaled(0.575), 3), m.scaled(-0.1)
    (0.5, 0.0)
"""

from __future__ import annotations

import logging
import math
import os
import time
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..motion.jog import ACTIONS, JogError, KeyEvent

log = logging.getLogger(__name__)

#: What to install when pygame is missing.
INSTALL_HINT = "the gamepad needs pygame: pip install 'arm5-pin[gamepad]' (the optional extra 'gamepad')"

#: Actions of the gamepad buttons besides the key actions: step the selected joint.
BUTTON_ACTIONS = (*ACTIONS, "joint-next", "joint-prev")

DEFAULT_AXES: dict[int, tuple[str, str]] = {1: ("+x", "-x"), 0: ("+y", "-y"), 4: ("+z", "-z"), 3: ("+rz", "-rz")}
DEFAULT_BUTTONS: dict[int, str] = {
    0: "record",
    1: "estop",
    2: "record-line",
    3: "mode",
    4: "joint-prev",
    5: "joint-next",
    6: "frame",
    7: "quit",
}


class GamepadError(JogError):
    """No pygame, no gamepad, or a bad gamepad mapping (the field is named)."""


@dataclass(frozen=True)
class GamepadMap:
    """Which stick axis and button does what.

    Attributes:
        axes: Axis number -> (action when the axis is negative, action when positive), used
            in Cartesian mode.
        joint_axis: The axis that turns the selected joint in joint mode (negative: ``joint+``,
            i.e. stick up turns it the positive way); ``None``: no axis does.
        buttons: Button number -> action (:data:`BUTTON_ACTIONS`).
        dead_zone: Axis values with ``|v| <= dead_zone`` count as the stick at rest (0..1).
    """

    axes: Mapping[int, tuple[str, str]] = field(default_factory=lambda: dict(DEFAULT_AXES))
    joint_axis: int | None = 1
    buttons: Mapping[int, str] = field(default_factory=lambda: dict(DEFAULT_BUTTONS))
    dead_zone: float = 0.15

    def __post_init__(self) -> None:
        if not (isinstance(self.dead_zone, int | float) and 0.0 <= self.dead_zone < 1.0):
            raise GamepadError("dead_zone", f"must be in 0..1 (excluding 1), got {self.dead_zone!r}")
        for axis, pair in self.axes.items():
            for a in pair:
                if a and a not in ACTIONS:
                    raise GamepadError(f"axes.{axis}", f"unknown action {a!r} (one of {', '.join(ACTIONS)})")
        for button, a in self.buttons.items():
            if a and a not in BUTTON_ACTIONS:
                raise GamepadError(f"buttons.{button}", f"unknown action {a!r} (one of {', '.join(BUTTON_ACTIONS)})")

    def scaled(self, value: float) -> float:
        """The speed fraction (0..1) for an axis value (-1..1): 0 inside the dead zone, then linear."""
        v = min(abs(float(value)), 1.0)
        if v <= self.dead_zone:
            return 0.0
        return (v - self.dead_zone) / (1.0 - self.dead_zone)


def load_gamepad_map(path: str | Path | None = None) -> GamepadMap:
    """The default mapping with a TOML file's ``dead_zone``, ``joint_axis``, ``[axes]`` and
    ``[buttons]`` over it (see the module's docstring).

    Raises:
        GamepadError: An unknown key or action, an axis that is not two actions, a bad number.
    """
    if path is None:
        return GamepadMap()
    data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    unknown = set(data) - {"dead_zone", "joint_axis", "axes", "buttons"}
    if unknown:
        raise GamepadError(sorted(unknown)[0], "unknown key (dead_zone, joint_axis, [axes], [buttons])")
    axes = dict(DEFAULT_AXES)
    for k, pair in data.get("axes", {}).items():
        n = _number(k, f"axes.{k}")
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(a, str) for a in pair)):
            raise GamepadError(f"axes.{k}", f"expected [action when negative, action when positive], got {pair!r}")
        axes[n] = (pair[0], pair[1])
    buttons = dict(DEFAULT_BUTTONS)
    for k, a in data.get("buttons", {}).items():
        n = _number(k, f"buttons.{k}")
        if not isinstance(a, str):
            raise GamepadError(f"buttons.{k}", f"expected an action name, got {a!r}")
        for other in [b for b, x in buttons.items() if x == a and a]:
            del buttons[other]
        buttons[n] = a
    joint_axis = data.get("joint_axis", 1)
    if joint_axis is not None and (isinstance(joint_axis, bool) or not isinstance(joint_axis, int)):
        raise GamepadError("joint_axis", f"expected an axis number, got {joint_axis!r}")
    return GamepadMap(
        axes=axes, joint_axis=joint_axis, buttons=buttons, dead_zone=data.get("dead_zone", GamepadMap.dead_zone)
    )


def _number(key: str, field_name: str) -> int:
    try:
        return int(key)
    except ValueError:
        raise GamepadError(field_name, f"expected an axis or button number, got {key!r}") from None


def import_pygame():
    """``pygame``, or :class:`GamepadError` saying which extra to install."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # pygame greets on stdout otherwise
    try:
        import pygame
    except ImportError as exc:
        raise GamepadError("gamepad", INSTALL_HINT) from exc
    return pygame


def init_pygame():
    """Start pygame's event queue and joystick support without a window.

    Without a display (``SDL_VIDEODRIVER`` unset and no ``DISPLAY``) the ``dummy`` video
    driver is used; joystick events are delivered without a focused window
    (``SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS=1``).
    """
    if "SDL_VIDEODRIVER" not in os.environ and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ["SDL_VIDEODRIVER"] = "dummy"
    os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
    pygame = import_pygame()
    pygame.display.init()
    pygame.joystick.init()
    return pygame


def open_gamepad(index: int = 0):
    """Open the gamepad ``index`` (so that its events arrive); returns the pygame joystick.

    Raises:
        GamepadError: pygame missing, or no gamepad ``index`` plugged in.
    """
    pygame = init_pygame()
    n = pygame.joystick.get_count()
    if index >= n:
        raise GamepadError("gamepad", f"no gamepad {index} found ({n} plugged in): plug one in, or jog from the keys")
    js = pygame.joystick.Joystick(index)
    js.init()
    log.info("gamepad %d: %s, %d axes, %d buttons", index, js.get_name(), js.get_numaxes(), js.get_numbuttons())
    return js


class GamepadInput:
    """A key source for :class:`~arm5_pin.hands_on.session.JogSession` reading pygame's event queue.

    Args:
        controller: The :class:`~arm5_pin.motion.jog.JogController` it drives (its mode picks
            the axis mapping, its selected joint the next / previous joint).
        mapping: A :class:`GamepadMap` (default: the documented mapping).
        device: A joystick from :func:`open_gamepad`, or ``None``: events from any joystick in
            the queue (which is how tests inject them with ``pygame.event.post``).
    """

    done = False
    end = math.inf

    def __init__(self, controller: object, mapping: GamepadMap | None = None, device: object = None) -> None:
        self.pygame = init_pygame()
        self.c = controller
        self.map = mapping or GamepadMap()
        self.device = device
        self.values: dict[int, float] = {}  # axis -> last value
        self._held: dict[str, float] = {}  # action -> speed fraction, as last sent
        self._mode = getattr(controller, "mode", "cartesian")
        self._pending: list = []
        self._sel = 0
        p = self.pygame
        self._types = {p.JOYAXISMOTION, p.JOYBUTTONDOWN, p.JOYBUTTONUP, p.JOYDEVICEREMOVED}

    def wait(self, timeout: float, now: float) -> bool:
        """Wait up to ``timeout`` s for a joystick event; ``True`` if one came."""
        end = time.monotonic() + max(0.0, timeout)
        while True:
            self._pending += self._events()
            if self._pending:
                return True
            left = end - time.monotonic()
            if left <= 0:
                return False
            time.sleep(min(left, 0.002))

    def _events(self) -> list:
        """The joystick events in the queue (the others are dropped: nothing else reads it)."""
        evs = [e for e in self.pygame.event.get() if e.type in self._types]
        if self.device is not None:  # only the opened pad's (a removal names its instance too)
            iid = self.device.get_instance_id()
            evs = [e for e in evs if getattr(e, "instance_id", iid) == iid]
        return evs

    def poll(self, now: float) -> list[KeyEvent]:
        """The jog events of the joystick events queued since the last call."""
        events, self._pending = self._pending + self._events(), []
        self._sel = int(getattr(self.c, "selected", 0))
        out: list[KeyEvent] = []
        for ev in events:
            if ev.type == self.pygame.JOYAXISMOTION:
                self.values[int(ev.axis)] = float(ev.value)
            elif ev.type == self.pygame.JOYDEVICEREMOVED:
                log.warning("gamepad unplugged: every stick released")
                self.values.clear()
            elif ev.type == self.pygame.JOYBUTTONDOWN:
                out += self._button(int(ev.button), now)
        out += self._sticks(now)
        return out

    def _button(self, button: int, now: float) -> list[KeyEvent]:
        action = self.map.buttons.get(button)
        if not action:
            log.info("gamepad button %d is not bound", button)
            return []
        key = f"button{button}"
        if action in ("joint-next", "joint-prev"):
            n = len(getattr(self.c, "q", ())) or 1
            self._sel = (self._sel + (1 if action == "joint-next" else -1)) % min(n, 9)
            action = f"select{self._sel + 1}"
        return [KeyEvent(now, key, True, action=action), KeyEvent(now, key, False, action=action)]

    def wanted(self) -> dict[str, float]:
        """The motion actions the sticks hold now, with their speed fractions."""
        out: dict[str, float] = {}
        joint = getattr(self.c, "mode", "cartesian") == "joint"
        for axis, v in self.values.items():
            s = self.map.scaled(v)
            if s == 0.0:
                continue
            if joint:
                if axis == self.map.joint_axis:
                    out["joint+" if v < 0 else "joint-"] = s
            elif axis in self.map.axes:
                a = self.map.axes[axis][0 if v < 0 else 1]
                if a:
                    out[a] = max(s, out.get(a, 0.0))
        return out

    def _sticks(self, now: float) -> list[KeyEvent]:
        mode = getattr(self.c, "mode", "cartesian")
        if mode != self._mode:  # the controller released everything when the mode changed
            self._held = {}
            self._mode = mode
        want = self.wanted()
        out = [KeyEvent(now, "stick", False, action=a) for a in self._held if a not in want]
        out += [KeyEvent(now, "stick", True, action=a, value=v) for a, v in want.items() if self._held.get(a) != v]
        self._held = want
        return out

    def release(self, now: float = 0.0) -> list[KeyEvent]:
        """Events that release every stick action (and forget the sticks)."""
        self.values.clear()
        return self._sticks(now)

    def close(self) -> None:
        """Stop reading (pygame's joystick support is shut down)."""
        self.pygame.joystick.quit()
