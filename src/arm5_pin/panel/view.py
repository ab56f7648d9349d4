"""The page's view model: what the panel's page shows, as plain data (angles in rad, lengths in
m, times in s), built from the controller's state.

Example:
    >>> import numpy as np
    >>> from arm5_pin.hardware.driver import DriverLimits
    >>> lim = DriverLimits(names=("a", "b"), lower=np.zeros(2), upper=np.ones(2), velocity=np.ones(2))
    >>> joints_info(lim)
    [{'name': 'a', 'lower': 0.0, 'upper': 1.0}, {'name': 'b', 'lower': 0.0, 'upper': 1.0}]
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..hardware.driver import DriverLimits, JointState
from ..hardware.twin import TwinSample

#: The hardware's counters the page lists, where the hardware reports them
#: (:attr:`~arm5_pin.hardware.driver.JointState.detail`: the Mega2560's STATUS).
BOARD_COUNTERS = (
    "rx_frames",
    "crc_errors",
    "length_errors",
    "framing_errors",
    "unknown_commands",
    "range_errors",
    "state_errors",
    "duplicates",
    "stream_setpoints",
    "stream_gaps",
    "watchdog_trips",
)


def joints_info(limits: DriverLimits) -> list[dict[str, Any]]:
    """Name and limits (rad) of each joint."""
    return [
        {"name": name, "lower": float(lo), "upper": float(hi)}
        for name, lo, hi in zip(limits.names, limits.lower, limits.upper, strict=True)
    ]


def board_view(st: JointState | None) -> dict[str, Any] | None:
    """The hardware's state for the page: its own name of the state, whether the outputs run,
    its raw positions (``pulse_us`` on the Mega2560), counters, last error and clock, and what
    servos with feedback measure per joint (``feedback``: load as a fraction of the rated torque,
    temperature in deg C, voltage in V, current in A, each ``None`` where not measured; the
    faults by joint)."""
    if st is None:
        return None
    d = st.detail

    def per_joint(values: Any) -> list[float] | None:
        return None if values is None else [float(v) for v in values]

    return {
        "state": str(d.get("state", st.state.name)),
        "outputs_on": st.q_command is not None,
        "pulse_us": list(d.get("pulse_us", ())),
        "counters": {k: d[k] for k in BOARD_COUNTERS if k in d},
        "last_error": str(d.get("last_error", "")),
        "uptime_s": float(d.get("uptime", st.time)),
        "feedback": {
            "load": per_joint(st.load),
            "temperature": per_joint(st.temperature),
            "voltage": per_joint(st.voltage),
            "current": per_joint(st.current),
            "faults": [{"joint": f.joint, "kind": f.kind} for f in st.faults],
        },
    }


def twin_view(sample: TwinSample | None, error_history: Sequence[float]) -> dict[str, Any] | None:
    """The live twin's tracking error: now, and the largest of the recent samples (rad)."""
    if sample is None:
        return None
    return {
        "source": "servo model" if sample.servo is not None else "reported",
        "error": None if sample.error is None else sample.error.tolist(),
        "max_error": None if sample.error is None else float(np.max(np.abs(sample.error))),
        "recent_max_error": max(error_history) if error_history else None,
    }


def preview_view(preview: dict[str, Any] | None) -> dict[str, Any] | None:
    """The previewed IK move: its target, approach, joint angles, duration and position error."""
    if preview is None:
        return None
    return {k: preview[k] for k in ("position", "approach", "q", "duration", "position_error")}


def scene_preview(preview: dict[str, Any] | None) -> dict[str, Any] | None:
    """The previewed move as the 3-D scene draws it: its joint angles, target and tool path."""
    if preview is None:
        return None
    return {k: preview[k] for k in ("q", "position", "path")}
