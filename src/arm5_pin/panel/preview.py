"""The panel's IK preview: a tool position (and approach axis) solved, planned from the commanded
pose, checked and shown before it runs.

:class:`Preview` is the part of :class:`~arm5_pin.panel.controller.PanelController` behind the
page's Preview and Run buttons: :meth:`Preview.preview_target` solves the IK
(:func:`arm5_pin.ik.solve_ik`, position or position and approach axis), plans a rest-to-rest
S-curve (:func:`arm5_pin.trajectory.plan_move`) at the panel's speed, checks every sample and
keeps the move as ``preview`` (the page draws its tool path); :meth:`Preview.run_preview` streams
it, refused when the arm moved since.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import _validate
from ..ik import solve_ik
from ..trajectory import plan_move
from .errors import PanelError, PanelInputError
from .motion_commands import direction as _direction
from .motions import TrajectoryMotion

__all__ = ["Preview"]


class Preview:
    """The IK preview of :class:`~arm5_pin.panel.controller.PanelController` (see the module
    docstring)."""

    def _plan(self, q0: np.ndarray, q1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A rest-to-rest S-curve from q0 to q1 at the panel's speed, sampled and checked."""
        if np.allclose(q0, q1, atol=1e-9):
            return np.array([0.0]), q1[None, :].copy()
        with self._plan_lock:
            traj = plan_move(
                q0,
                q1,
                profile="scurve",
                arm=self.arm,
                velocity_limit=self.arm.velocity_limit * self.speed,
                acceleration_limit=self.arm.acceleration_limit * self.speed,
            )
        times, Q = traj.resample(self.rate_hz)
        Q = self.limits.check(Q, field="trajectory")
        if self.is_free is not None:
            for k, q in enumerate(Q):
                if not self.is_free(q):
                    self._refuse(q, f"the move collides at t = {times[k]:.2f} s")
        return times, Q

    def preview_target(self, position: object, approach: object | None = None) -> dict[str, Any]:
        """Solve the IK for a tool ``position`` (m, base frame) and optional ``approach`` axis, plan
        the move from the commanded pose and keep it as the preview. Returns its summary."""
        p = _validate.vector(position, "position", 3, error=PanelInputError)
        a = None if approach is None else _direction(approach, "approach")
        with self._lock:
            q0 = self.q_cmd.copy()
        with self._plan_lock:
            if a is None:
                r = solve_ik(self.arm, p, mode="position", q0=q0)
            else:
                r = solve_ik(self.arm, p, mode="position+axis", q0=q0, approach=a)
        if not r.success:
            with self._lock:
                self.preview = None
            raise PanelError(f"IK: {r.status.value if hasattr(r.status, 'value') else r.status}: {r.message}")
        q1 = self.check_q(r.q, "ik.q")
        times, Q = self._plan(q0, q1)
        with self._plan_lock:
            tool = self.arm.fk(Q)[:, :3, 3]
        prev = {
            "position": p.tolist(),
            "approach": None if a is None else a.tolist(),
            "q": q1.tolist(),
            "q_start": q0.tolist(),
            "duration": float(times[-1]),
            "path": tool.tolist(),
            "times": times,
            "Q": Q,
            "position_error": float(r.position_error),
        }
        with self._lock:
            self.preview = prev
        self._event(f"preview: {times[-1]:.2f} s to {np.round(p * 1e3, 1).tolist()} mm")
        return prev

    def run_preview(self) -> None:
        """Run the previewed move (refused if the arm moved since the preview)."""
        self._require_enabled()
        with self._lock:
            prev = self.preview
            if prev is None:
                raise PanelError("nothing previewed: preview a target first")
            if not np.allclose(prev["q_start"], self.q_cmd, atol=1e-6):
                self.preview = None
                raise PanelError("the arm moved since the preview: preview again")
            self._start(TrajectoryMotion(label="IK move", times=prev["times"], Q=prev["Q"], dt=self.dt))
            self.collision = None
            self.preview = None
