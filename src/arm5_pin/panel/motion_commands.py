"""The panel's motion commands: joints to a target, one joint, a jog of the tool, the speed.

:class:`MotionCommands` is the part of :class:`~arm5_pin.panel.controller.PanelController`
that checks what the page asks and starts the motion (:mod:`arm5_pin.panel.motions`):
:meth:`MotionCommands.move_joints` and :meth:`MotionCommands.set_joint` (a
:class:`~arm5_pin.panel.motions.TargetMotion`, its whole way checked before it starts),
:meth:`MotionCommands.jog` (a :class:`~arm5_pin.panel.motions.JogMotion`: held, with a
deadman, or one step) and :meth:`MotionCommands.set_speed`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import _validate
from ..motion.jog import JogController
from .errors import PanelInputError
from .motions import JogMotion, TargetMotion

__all__ = ["FRAMES", "JOG_MODES", "MAX_JOG_SPEED", "MAX_JOG_STEP", "MotionCommands", "direction"]

#: Directions of a jog, in the base frame or in the tool frame.
FRAMES = ("base", "tool")
#: Jog modes: move while held, or one step of a given length.
JOG_MODES = ("hold", "step")
#: Longest jog step (m).
MAX_JOG_STEP = 0.05
#: Fastest tool speed of a jog (m/s).
MAX_JOG_SPEED = 0.2


def direction(value: object, field_name: str) -> np.ndarray:
    """``value`` as a unit 3-vector (a direction of the tool).

    Raises:
        PanelInputError: Not a 3-vector of numbers, or zero (``field_name`` is named).
    """
    v = _validate.vector(value, field_name, 3, error=PanelInputError)
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        raise PanelInputError(field_name, f"must be a nonzero vector, got {v.tolist()}")
    return v / n


_direction = direction


class MotionCommands:
    """The motion commands of :class:`~arm5_pin.panel.controller.PanelController` (see the
    module docstring)."""

    # -- checks ----------------------------------------------------------------------------
    @staticmethod
    def _check_speed(value: object) -> float:
        v = _validate.real(value, "speed", error=PanelInputError)
        if not 0.01 <= v <= 1.0:
            raise PanelInputError("speed", f"must be 0.01..1 (a fraction of the joint limits), got {v!r}")
        return v

    @staticmethod
    def _check_jog_speed(value: object) -> float:
        v = _validate.positive(value, "jog_speed", error=PanelInputError, unit="m/s")
        if v > MAX_JOG_SPEED:
            raise PanelInputError("jog_speed", f"must be at most {MAX_JOG_SPEED} m/s, got {v!r}")
        return v

    def set_speed(self, value: object) -> None:
        """The fraction (0.01..1) of the joint speed limits the panel's motions use."""
        v = self._check_speed(value)
        with self._lock:
            self.speed = v

    # -- motions ---------------------------------------------------------------------------
    def set_joint(self, index: object, value: object) -> np.ndarray:
        """Move one joint to ``value`` (rad), the others to where they are going. Returns the target."""
        j = _validate.integer(index, "index", error=PanelInputError)
        if not 0 <= j < self.n:
            raise PanelInputError("index", f"expected a joint index 0..{self.n - 1}, got {j}")
        v = _validate.real(value, "value", error=PanelInputError, unit="rad")
        with self._lock:
            heading = self._motion.heading() if self._motion is not None else None
            q = (heading if heading is not None else self.q_cmd).copy()
        q[j] = v
        return self.move_joints(q, label=f"{self.limits.names[j]}")

    def move_joints(self, q: object, label: str = "joints") -> np.ndarray:
        """Go to the joint angles ``q`` (rad) at the panel's speed. Returns the checked target."""
        target = self.check_q(q, "q")
        self._require_enabled()
        if self.is_free is not None:  # the whole way there, setpoint by setpoint, before it starts
            with self._lock:
                q0 = self.q_cmd.copy()
            for k, qk in enumerate(self._target_path(q0, target)):
                if not self.is_free(qk):
                    self._refuse(qk, f"{label}: the move collides {k * self.dt:.2f} s after its start")
        with self._lock:
            self._start(TargetMotion(label=label, target=target, pace=self._pace))
            self.preview = None
            self.collision = None
        self._wake.set()
        return target

    def jog(
        self,
        direction: object,
        frame: str = "base",
        mode: str = "hold",
        step: float = 0.005,
        speed: float | None = None,
    ) -> None:
        """Move the tool along ``direction`` of the ``base`` or ``tool`` frame (position task).

        ``direction`` is an axis or a sum of axes of the frame (``[0, 0, 1]``, ``[1, -1, 0]``:
        the keys of a jog held together). ``mode="hold"``: until no repeat of the same request
        arrives within ``jog_hold`` s (the page repeats it while the button is held).
        ``mode="step"``: ``step`` m, then stop.
        """
        d = _direction(direction, "direction")
        nonzero = np.abs(d) > 1e-9
        if not np.allclose(np.abs(d[nonzero]), np.abs(d[nonzero]).max(), atol=1e-6):
            raise PanelInputError(
                "direction",
                f"a jog moves along the frame's axes (e.g. [0, 0, 1] or [1, -1, 0]), got {d.round(3).tolist()}",
            )
        keys = {("+" if x > 0 else "-") + axis for x, axis in zip(d, "xyz", strict=True) if abs(x) > 1e-9}
        if frame not in FRAMES:
            raise PanelInputError("frame", f"expected one of {', '.join(FRAMES)}, got {frame!r}")
        if mode not in JOG_MODES:
            raise PanelInputError("mode", f"expected one of {', '.join(JOG_MODES)}, got {mode!r}")
        length = _validate.positive(step, "step", error=PanelInputError, unit="m")
        if length > MAX_JOG_STEP:
            raise PanelInputError("step", f"must be at most {MAX_JOG_STEP} m, got {length!r}")
        v = self.jog_speed if speed is None else self._check_jog_speed(speed)
        self._require_enabled()
        with self._lock:
            m = self._motion
            now = time.monotonic()
            if mode == "hold" and m is not None and m.repeat(frame, d, now + self.jog_hold):
                return  # a repeat: keep going
            jogger = JogController(
                self._loop_arm,
                self.q_cmd,
                rate_hz=self.rate_hz,
                linear_speed=v,
                frame=frame,
                scene=self._jog_scene,
            )
            jogger.held = keys
            self._start(
                JogMotion(
                    label=f"jog {frame} {np.round(d, 3).tolist()}",
                    jogger=jogger,
                    arm=self._loop_arm,
                    direction=d,
                    frame=frame,
                    jog_speed=v,
                    dt=self.dt,
                    deadline=now + self.jog_hold if mode == "hold" else math.inf,
                    remaining=math.inf if mode == "hold" else length,
                )
            )
            self.preview = None
            self.collision = None
        self._wake.set()

    def jog_release(self) -> None:
        """End a held jog now."""
        with self._lock:
            if self._motion is not None and self._motion.release():
                self._motion = None
                if self._streaming:
                    self._stop_pending = True
