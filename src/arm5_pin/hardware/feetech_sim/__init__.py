"""An emulated Feetech STS3215 bus on a pseudo-terminal, for tests and ``arm5 sim --bus feetech``.

* :mod:`.packets` -- the servo side of the Feetech packet protocol (parser, status packets);
* :mod:`.control_table` -- the STS3215's registers (addresses, sizes, factory values, sign-magnitude);
* :mod:`.servo` -- one servo: control table, EEPROM and lock, position model, status bits;
* :mod:`.hand` -- a scripted hand that moves torque-off servos (calibration tests);
* :mod:`.clock` -- the bus's own clock (real time, scaled, or manual);
* :mod:`.bus` -- :class:`FeetechBus`: the pseudo-terminal, the servos on it, faults on request.

This is an implementation of the protocol of its own, independent of the host driver.
"""

from .bus import BusError, FeetechBus
from .clock import BusClock
from .control_table import MODEL_STS3215, REGISTERS, decode_sign_magnitude, encode_sign_magnitude
from .hand import Hand
from .packets import BROADCAST_ID, ErrorBit, Instruction
from .servo import EmulatedServo, ServoFaults, ServoSpec

__all__ = [
    "BROADCAST_ID",
    "MODEL_STS3215",
    "REGISTERS",
    "BusClock",
    "BusError",
    "EmulatedServo",
    "ErrorBit",
    "FeetechBus",
    "Hand",
    "Instruction",
    "ServoFaults",
    "ServoSpec",
    "decode_sign_magnitude",
    "encode_sign_magnitude",
]
