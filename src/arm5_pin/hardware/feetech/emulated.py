"""An emulated STS3215 bus of a description's calibrated bus servos (for ``--port sim`` and tests)."""

from __future__ import annotations

from ...description.params import ArmParams
from ...exceptions import ParamsError


def emulated_bus(params: ArmParams, **kwargs: object):
    """An emulated STS3215 bus (:class:`~arm5_pin.hardware.feetech_sim.FeetechBus`, not started) of
    a description's bus servos: their IDs, each servo's homing offset, and each shaft mounted where
    the calibration puts the joint's zero and direction, so that the joint angles the driver reads
    are the emulated shafts' (``kwargs`` go to the bus: ``initial``, ``voltage``, ``eeprom``, ...)."""
    from ..feetech_sim import FeetechBus as EmulatedBus

    servos = [j.bus_servo for j in params.joints]
    if not all(servos):
        raise ParamsError("servos", "the description has no bus servos ([servos.<joint>] with bus = ...)")
    mounting = [(s.zero_tick + s.homing_offset, s.direction) for s in servos]  # type: ignore[union-attr]
    bus = EmulatedBus(params, ids=[s.id for s in servos], mounting=mounting, **kwargs)  # type: ignore[union-attr]
    for s in servos:
        if s.homing_offset:  # type: ignore[union-attr]
            bus.servo(s.id).set("homing_offset", s.homing_offset, persist=True)  # type: ignore[union-attr]
    return bus


__all__ = ["emulated_bus"]
