"""Deprecated module: the jog logic moved to :mod:`arm5_pin.motion.jog`, the key sources to
:mod:`arm5_pin.hands_on.keys`, the loop against the hardware to :mod:`arm5_pin.hands_on.session` and waypoints
to :mod:`arm5_pin.planning.program`; this module re-exports them for one release, with a ``DeprecationWarning``."""

from __future__ import annotations

from .._deprecation import moved_names

#: Name -> the module it lives in now.
MOVED = {
    "ACTIONS": "arm5_pin.motion.jog",
    "DEFAULT_KEYS": "arm5_pin.motion.jog",
    "CheckerScene": "arm5_pin.motion.jog",
    "JogController": "arm5_pin.motion.jog",
    "JogError": "arm5_pin.motion.jog",
    "JogStep": "arm5_pin.motion.jog",
    "KeyEvent": "arm5_pin.motion.jog",
    "Scene": "arm5_pin.motion.jog",
    "key_name": "arm5_pin.motion.jog",
    "load_keymap": "arm5_pin.motion.jog",
    "ScriptedKeys": "arm5_pin.hands_on.keys",
    "TerminalKeys": "arm5_pin.hands_on.keys",
    "parse_key_script": "arm5_pin.hands_on.keys",
    "JogReport": "arm5_pin.hands_on.session",
    "JogSession": "arm5_pin.hands_on.session",
    "start_pose": "arm5_pin.hands_on.session",
    "Waypoint": "arm5_pin.planning.program",
}


__getattr__, __dir__ = moved_names(__name__, MOVED)
