"""Deprecated module: the gamepad input moved to :mod:`arm5_pin.hands_on.gamepad`; this module re-exports them for
one release, with a ``DeprecationWarning``."""

from __future__ import annotations

from .._deprecation import moved_names

#: Name -> the module it lives in now.
MOVED = {
    "BUTTON_ACTIONS": "arm5_pin.hands_on.gamepad",
    "DEFAULT_AXES": "arm5_pin.hands_on.gamepad",
    "DEFAULT_BUTTONS": "arm5_pin.hands_on.gamepad",
    "GamepadError": "arm5_pin.hands_on.gamepad",
    "GamepadInput": "arm5_pin.hands_on.gamepad",
    "GamepadMap": "arm5_pin.hands_on.gamepad",
    "INSTALL_HINT": "arm5_pin.hands_on.gamepad",
    "import_pygame": "arm5_pin.hands_on.gamepad",
    "init_pygame": "arm5_pin.hands_on.gamepad",
    "load_gamepad_map": "arm5_pin.hands_on.gamepad",
    "open_gamepad": "arm5_pin.hands_on.gamepad",
}


__getattr__, __dir__ = moved_names(__name__, MOVED)
