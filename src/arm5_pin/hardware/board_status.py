"""The Mega2560 board's STATUS reply in the driver interface's terms: the
:class:`~arm5_pin.hardware.driver.DriverState` of the controller's state and flags, the board's
clock in seconds, and the STATUS as plain data (:attr:`JointState.detail`) and back."""

from __future__ import annotations

from .bridge_errors import BridgeInputError
from .driver import DriverState, JointState
from .protocol import ErrorCode, Flag, State, Status


def driver_state(st: Status) -> DriverState:
    """What the board does: ``ESTOP`` and ``DISABLED`` as they are; ARMED and ACTIVE are
    ``STREAMING`` or ``MOVING`` while a stream or a ramp runs, else ``HOLDING``."""
    if st.state == State.ESTOP:
        return DriverState.ESTOP
    if st.state == State.DISABLED:
        return DriverState.DISABLED
    if st.flags & Flag.STREAMING:
        return DriverState.STREAMING
    if st.flags & Flag.MOVING:
        return DriverState.MOVING
    return DriverState.HOLDING


def status_detail(st: Status) -> dict[str, object]:
    """A STATUS as plain data: every field by its name (``state`` and ``last_error`` by their
    names, ``flags`` as the integer, ``pulse_us`` as a list), and ``flag_names`` (``"A|B"`` or
    ``"-"``)."""
    d: dict[str, object] = {k: getattr(st, k) for k in st.__dataclass_fields__}
    d["state"], d["flags"], d["last_error"] = st.state.name, int(st.flags), st.last_error.name
    d["pulse_us"] = list(st.pulse_us)
    d["flag_names"] = "|".join(f.name for f in Flag if f in st.flags) or "-"
    return d


def board_status(state: JointState) -> Status:
    """The raw STATUS a :class:`~arm5_pin.hardware.driver.JointState` of a bridge carries (the
    inverse of :func:`status_detail`).

    Raises:
        BridgeInputError: ``state`` did not come from a bridge (no STATUS in its detail).
    """
    d = state.detail
    try:
        values = {k: d[k] for k in Status.__dataclass_fields__}
        values["state"] = State[d["state"]]
        values["flags"] = Flag(d["flags"])
        values["last_error"] = ErrorCode[d["last_error"]]
        values["pulse_us"] = tuple(d["pulse_us"])
    except (KeyError, TypeError) as exc:
        raise BridgeInputError("state", f"carries no board STATUS (missing {exc})") from exc
    return Status(**values)


def board_seconds(st: Status) -> float:
    """The board's uptime (s) at microsecond resolution: the microsecond clock (which wraps
    after 71.6 minutes) unwrapped by the millisecond one."""
    wraps = round((st.uptime * 1e6 - st.uptime_us) / 2**32)
    return (st.uptime_us + wraps * 2**32) / 1e6


__all__ = ["board_seconds", "board_status", "driver_state", "status_detail"]
