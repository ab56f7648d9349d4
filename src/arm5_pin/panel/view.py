"""The page's view model: what the panel's page shows, as plain data (angles in rad, lengths in
m, times in s), built from the controller's state.

Per joint, where the hardware and the description allow it:

* the torque margin of the servo holding the commanded pose against gravity with the arm's
  payload (:func:`~arm5_pin.dynamics.check.check_pose`), when the description gives the joint
  a servo model (``[servos.<joint>] model = ...``):
  :class:`~arm5_pin.hands_on.twin.MarginMonitor`, recomputed at most every ``interval`` s and
  only when the pose changed, flagged ``low`` under 20 % and ``stall`` under 0
  (:func:`~arm5_pin.hands_on.twin.margin_flag`);
* the servo's feedback (:func:`feedback_view`): measured angle, load, temperature, voltage and
  current, each only when :class:`~arm5_pin.hardware.driver.DriverCapabilities` says the
  hardware reports it (bus servos do, hobby servos on the Mega2560 report none of them);
* the faults the servos report (:func:`faults_view`, :func:`fault_reason`): a fault stops the
  motion and its reason names the joint and the fault.

:class:`PageView` is the part of :class:`~arm5_pin.panel.controller.PanelController` that
builds the page's state (:meth:`PageView.snapshot`) and the 3-D scene's
(:meth:`PageView.scene_view`) from these.

Example:
    >>> import numpy as np
    >>> from arm5_pin.hardware.driver import DriverLimits
    >>> lim = DriverLimits(names=("a", "b"), lower=np.zeros(2), upper=np.ones(2), velocity=np.ones(2))
    >>> joints_info(lim)
    [{'name': 'a', 'lower': 0.0, 'upper': 1.0}, {'name': 'b', 'lower': 0.0, 'upper': 1.0}]
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..hands_on.twin import TwinSample
from ..hardware.driver import DriverCapabilities, DriverLimits, JointFault, JointState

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


def feedback_view(st: JointState | None, caps: DriverCapabilities) -> dict[str, Any] | None:
    """The servos' feedback for the page, per joint in SI units: ``measured`` (rad), ``load``
    (signed fraction of the rated torque), ``temperature`` (deg C), ``voltage`` (V) and
    ``current`` (A), each present only when ``caps`` says the hardware reports it (its value
    ``None`` while the state lacks it); ``None`` when the hardware reports none of them."""
    shown = {
        "measured": (caps.position_feedback, None if st is None else st.q_measured),
        "load": (caps.load_feedback, None if st is None else st.load),
        "temperature": (caps.temperature_feedback, None if st is None else st.temperature),
        "voltage": (caps.voltage_feedback, None if st is None else st.voltage),
        "current": (caps.current_feedback, None if st is None else st.current),
    }
    out = {k: (None if v is None else np.asarray(v, dtype=float).tolist()) for k, (has, v) in shown.items() if has}
    return out or None


def faults_view(st: JointState | None) -> list[dict[str, str]]:
    """The faults the servos report now: ``joint``, ``kind``, ``detail`` each."""
    if st is None:
        return []
    return [{"joint": f.joint, "kind": f.kind, "detail": f.detail} for f in st.faults]


def fault_reason(faults: Sequence[JointFault]) -> str:
    """One sentence naming each faulty joint and its fault, for a stop's reason.

    Example:
        >>> fault_reason([JointFault(joint="elbow", kind="overload", detail="servo ID 3 reports overload")])
        'servo fault: elbow: overload (servo ID 3 reports overload)'
    """
    parts = [f"{f.joint}: {f.kind}" + (f" ({f.detail})" if f.detail else "") for f in faults]
    return "servo fault: " + "; ".join(parts)


def twin_view(
    sample: TwinSample | None, error_history: Sequence[float], source: str | None = None
) -> dict[str, Any] | None:
    """The live twin's tracking error: now, and the largest of the recent samples (rad);
    ``source`` names what the actual arm is (:attr:`~arm5_pin.hands_on.twin.LiveTwin.source`)."""
    if sample is None:
        return None
    if source is None:
        source = "servo model" if sample.servo is not None else "reported"
    return {
        "source": source,
        "error": None if sample.error is None else sample.error.tolist(),
        "max_error": None if sample.error is None else float(np.max(np.abs(sample.error))),
        "recent_max_error": max(error_history) if error_history else None,
        "worst_margin": sample.worst_margin,
        "worst_joint": sample.worst_joint,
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


class PageView:
    """What the page of :class:`~arm5_pin.panel.controller.PanelController` shows."""

    def snapshot(self) -> dict[str, Any]:
        """Everything the page shows, as plain data (angles in rad, lengths in m, times in s)."""
        q_cmd = self.q_cmd  # replaced, never changed in place
        margin = None if self.margins is None else self.margins.update(q_cmd)  # outside the lock
        caps = self.driver.capabilities
        with self._lock:
            st = self.status
            q_board = self.board_q()
            return {
                "stop": None if self.stop is None else dict(self.stop),
                "margin": margin,
                "feedback": feedback_view(st, caps),
                "faults": faults_view(st),
                "q_cmd": self.q_cmd.tolist(),
                "q_board": None if q_board is None else q_board.tolist(),
                "motion": None if self._motion is None else self._motion.view(),
                "speed": self.speed,
                "programs": {k: len(p.steps) for k, p in self.programs.items()},
                "collision": None if self.collision is None else dict(self.collision),
                "twin": twin_view(self.twin_sample, self.error_history, self.twin.source),
                "preview": preview_view(self.preview),
                "events": [e[1] for e in self.events[-8:]],
                "link": {
                    "rtt_ms": self.rtt * 1e3,
                    "retries": int(st.detail.get("retries", 0)) if st is not None else 0,
                    "naks": self.naks,
                    "errors": self.errors,
                    "status_age_s": time.monotonic() - self.status_time if st is not None else None,
                },
                "board": board_view(st),
            }

    def joints_info(self) -> list[dict[str, Any]]:
        """Name and limits (rad) of each joint."""
        return joints_info(self.limits)

    def scene_view(self) -> dict[str, Any]:
        """What the 3-D scene shows: the commanded and reported poses, the tool trace, the preview."""
        with self._lock:
            q_board = self.board_q()
            prev = self.preview
            return {
                "q_cmd": self.q_cmd.tolist(),
                "q_board": None if q_board is None else q_board.tolist(),
                "trace": list(self.trace),
                "preview_full": scene_preview(prev),
                "collision": None if self.collision is None else dict(self.collision),
            }
