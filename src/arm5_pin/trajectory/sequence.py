"""Motions one after the other: a pick-and-place cycle as one trajectory.

:func:`concatenate` joins trajectories end to start (the first runs from 0 to T1, the next
from T1 to T1 + T2, ...). Consecutive parts must meet: same configuration and same velocity
at the junction (a step in velocity would need an infinite acceleration). :func:`hold`
(from :mod:`.piecewise`) adds a pause.

Example:
    >>> import numpy as np
    >>> from arm5_pin.trajectory import hold, plan_move
    >>> home, pick = np.full(5, 1.0), np.array([1.4, 0.6, 0.2, -0.3, 1.0])
    >>> cycle = concatenate(plan_move(home, pick, duration=1.0), hold(pick, 0.5),
    ...                     plan_move(pick, home, duration=1.0))
    >>> cycle.duration
    2.5
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Samples, Trajectory
from .errors import TrajectoryError, check_choice, check_nonnegative, check_sample_times
from .metrics import AccelerationJump, jumps_from_one_sided


class TrajectorySequence(Trajectory):
    """Trajectories run one after the other (see :func:`concatenate`).

    At a junction time, :meth:`sample` returns the start of the next part.
    """

    def __init__(self, parts: list[Any], tol: float = 1e-9) -> None:
        if not parts:
            raise TrajectoryError("parts", "need at least one trajectory")
        for i, p in enumerate(parts):
            if not isinstance(p, Trajectory):
                raise TrajectoryError("parts", f"part {i} is a {type(p).__name__}, not a trajectory")
        tol = check_nonnegative(tol, "tol")
        n = parts[0].n_joints
        for i, p in enumerate(parts):
            if p.n_joints != n:
                raise TrajectoryError("parts", f"part {i} has {p.n_joints} joints, part 0 has {n}")
        for i in range(1, len(parts)):
            end, start = parts[i - 1].sample(parts[i - 1].duration), parts[i].sample(0.0)
            dq = np.abs(end.q - start.q).max()
            if dq > tol:
                raise TrajectoryError("parts", f"part {i} starts {dq:.3g} rad away from where part {i - 1} ends")
            dv = np.abs(end.qd - start.qd).max()
            if dv > tol:
                raise TrajectoryError(
                    "parts",
                    f"part {i} starts with a velocity {dv:.3g} rad/s different from the end of part {i - 1}",
                )
        self.parts = list(parts)
        """The trajectories, in order."""
        self.offsets = np.concatenate([[0.0], np.cumsum([p.duration for p in parts])])
        """Start time of every part, and the total duration last (s)."""

    @property
    def duration(self) -> float:
        return float(self.offsets[-1])

    @property
    def n_joints(self) -> int:
        return int(self.parts[0].n_joints)

    def breakpoints(self) -> np.ndarray:
        tb = [self.offsets]
        for off, p in zip(self.offsets[:-1], self.parts, strict=True):
            tb.append(off + np.asarray(p.breakpoints(), dtype=float))
        return np.unique(np.concatenate(tb))

    def _gather(self, t: np.ndarray, side: str, one_sided: bool) -> Samples:
        tt = np.clip(t.reshape(-1), 0.0, self.duration)
        k = np.searchsorted(self.offsets[1:-1], tt, side)
        out = [np.empty((tt.size, self.n_joints)) for _ in range(4)]
        for i, part in enumerate(self.parts):
            sel = np.flatnonzero(k == i)
            if sel.size == 0:
                continue
            local = tt[sel] - self.offsets[i]
            if one_sided and hasattr(part, "sample_one_sided"):
                s = part.sample_one_sided(local, side)
            else:
                s = part.sample(local)
            for o, v in zip(out, (s.q, s.qd, s.qdd, s.qddd), strict=True):
                o[sel] = v
        return Samples(t, *out)

    def sample(self, t: float | np.ndarray) -> Samples:
        t_arr = check_sample_times(t)
        s = self._gather(t_arr, "right", one_sided=False)
        shape = t_arr.shape + (self.n_joints,)
        return Samples(t_arr, *(x.reshape(shape) for x in s[1:]))

    def sample_one_sided(self, t: float | np.ndarray, side: str) -> Samples:
        """The limit from the ``"left"`` or ``"right"`` at every time (a junction included)."""
        check_choice(side, "side", ("left", "right"))
        return self._gather(np.atleast_1d(check_sample_times(t)), side, one_sided=True)

    def acceleration_jumps(self, tol: float = 1e-9) -> list[AccelerationJump]:
        """Every step in a joint's acceleration larger than ``tol`` (rad/s^2), junctions included."""
        return jumps_from_one_sided(self, check_nonnegative(tol, "tol", "rad/s^2"))


def concatenate(*parts: Any, tol: float = 1e-9) -> TrajectorySequence:
    """The trajectories ``parts`` one after the other (they must meet within ``tol``, rad and rad/s)."""
    return TrajectorySequence(list(parts), tol)
