"""Deprecated module: the live twin moved to :mod:`arm5_pin.hands_on.twin` (it sits above the
driver and the viewer), the emulated board's servo model to :mod:`arm5_pin.hardware.servo_model`;
this module re-exports them for one release, with a ``DeprecationWarning``."""

from __future__ import annotations

from .._deprecation import moved_names

#: Name -> the module it lives in now.
MOVED = {
    "LOW_MARGIN": "arm5_pin.hands_on.twin",
    "LiveTwin": "arm5_pin.hands_on.twin",
    "MarginMonitor": "arm5_pin.hands_on.twin",
    "TwinSample": "arm5_pin.hands_on.twin",
    "margin_flag": "arm5_pin.hands_on.twin",
    "F_CPU": "arm5_pin.hardware.servo_model",
    "ServoModel": "arm5_pin.hardware.servo_model",
    "ServoTrace": "arm5_pin.hardware.servo_model",
    "TwinError": "arm5_pin.hardware.servo_model",
    "emulated_servos": "arm5_pin.hardware.servo_model",
}


__getattr__, __dir__ = moved_names(__name__, MOVED)
