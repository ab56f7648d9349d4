"""Hands on the arm: the loops a person drives through a :class:`~arm5_pin.hardware.driver.ServoDriver`.

Key sources (:mod:`~arm5_pin.hands_on.keys`: scripts, the terminal; :mod:`~arm5_pin.hands_on.gamepad`),
the jog loop (:mod:`~arm5_pin.hands_on.session`), the replay of a planned program
(:mod:`~arm5_pin.hands_on.run`), the servo calibration session
(:mod:`~arm5_pin.hands_on.calibrate`) and the live twin (:mod:`~arm5_pin.hands_on.twin`). The
logic they run lives below: the jog logic in :mod:`arm5_pin.motion.jog`, programs in
:mod:`arm5_pin.planning.program`.
"""

from .gamepad import GamepadError
from .keys import ScriptedKeys, TerminalKeys, parse_key_script
from .run import RunReport, run_plan
from .session import JogReport, JogSession, start_pose
from .twin import LiveTwin, TwinSample

__all__ = [
    "GamepadError",
    "JogReport",
    "JogSession",
    "LiveTwin",
    "RunReport",
    "ScriptedKeys",
    "TerminalKeys",
    "TwinSample",
    "parse_key_script",
    "run_plan",
    "start_pose",
]
