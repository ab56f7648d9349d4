"""Choose the servo driver an arm description asks for: one place for every command that moves an arm.

:func:`open_driver` opens the :class:`~arm5_pin.hardware.driver.ServoDriver` of a description:
the Feetech bus driver (:class:`~arm5_pin.hardware.feetech.driver.FeetechDriver`) when its
servos are bus servos (``[servos.<joint>]`` with ``bus = "feetech"``), else the Mega2560
firmware's :class:`~arm5_pin.hardware.bridge.ServoBridge` (``--port sim`` starts the emulated
board). :func:`bus_port` resolves the port of a bus arm: the one given, else the description's
``[bus] port``; :func:`driver_port` the port of either kind. :func:`check_angles` checks joint
angles against the limits the arm's driver will enforce, before any port is opened.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..description.params import ArmParams
from ..exceptions import InputError
from .driver import ServoDriver


def bus_port(params: ArmParams, port: str | None) -> str:
    """The bus's port: ``port`` (``auto``: the one bus-servo adapter or running emulated bus,
    :func:`~arm5_pin.hardware.ports.resolve_port`), else ``[bus] port`` of the description.

    Raises:
        InputError: Neither is given (field ``--port``).
        PortError: ``auto`` finds no bus, or several.
    """
    if port == "auto":
        from .ports import resolve_port

        return resolve_port(port, kind="feetech")
    if port:
        return port
    if params.bus is not None and params.bus.port:
        return params.bus.port
    raise InputError("--port", "give the bus's serial port (or [bus] port in the description)")


def driver_port(params: ArmParams, port: str | None) -> str:
    """The port the arm's driver opens: a bus arm's by :func:`bus_port`; the Mega2560 board's
    ``port`` with ``auto`` resolved (:func:`~arm5_pin.hardware.ports.resolve_port`; ``sim`` as it is).

    Raises:
        InputError: No port (field ``--port``).
        PortError: ``auto`` finds no board or bus, or several.
    """
    if params.bus_kind == "feetech":
        return bus_port(params, port)
    if not port:
        raise InputError("--port", "give the board's serial port, 'auto' or 'sim'")
    from .ports import resolve_port

    return resolve_port(port)


def check_angles(params: ArmParams, q: object) -> np.ndarray:
    """Joint angles ``q`` (rad, ``(..., n)``) checked against the limits the arm's driver
    enforces (a bus arm's calibrated ranges, the Mega2560 servo map's pulse limits), without
    opening a port; ``q`` as floats.

    Raises:
        ServoRangeError: Names the first joint outside its limits (or not finite).
        ParamsError: A bus arm whose servos are not calibrated.
    """
    if params.bus_kind == "feetech":
        from .feetech.ticks import TickMap

        return TickMap.of(params).check(q)
    from .servo import ServoMap

    return ServoMap(params).check_angles(q)


def open_driver(params: ArmParams, port: str | None, **kwargs: Any) -> ServoDriver:
    """The open driver of the arm described by ``params`` on ``port``.

    A bus arm (``params.bus_kind == "feetech"``) gets a
    :class:`~arm5_pin.hardware.feetech.driver.FeetechDriver` on ``port`` (default: ``[bus] port``);
    any other arm the Mega2560 bridge (:func:`~arm5_pin.hardware.ports.open_bridge`: ``sim``
    starts the emulated board, ``auto`` finds the one arm board). ``kwargs`` go to the driver.

    Raises:
        InputError: No port for a bus arm.
        ParamsError: A bus arm whose servos are not calibrated.
    """
    if params.bus_kind == "feetech":
        from .feetech.driver import FeetechDriver

        return FeetechDriver(bus_port(params, port), params, **kwargs)
    from .ports import open_bridge

    if not port:
        raise InputError("--port", "give the board's serial port, 'auto' or 'sim'")
    return open_bridge(port, params, **kwargs)  # type: ignore[return-value]


__all__ = ["bus_port", "check_angles", "driver_port", "open_driver"]
