"""The protocol every trajectory of this package follows.

A trajectory is a motion of ``n_joints`` joints over ``t`` in ``[0, duration]`` (s). It
answers:

* :meth:`Trajectory.sample` ``(t)`` -> :class:`Samples` ``(t, q, qd, qdd, qddd)``: position
  (rad), velocity (rad/s), acceleration (rad/s^2) and jerk (rad/s^3); each ``(N, n_joints)``
  for an array ``t`` of shape ``(N,)``, ``(n_joints,)`` for a scalar ``t``. Times outside
  ``[0, duration]`` are clamped to it. Where a derivative jumps (the cubic's acceleration at
  t = 0, the trapezoid's at its switching times) the value on the right is returned, except at
  ``duration``, where the value on the left (the last instant of the motion) is returned.
* :meth:`Trajectory.resample` ``(rate_hz)`` -> ``(times (N,), q (N, n_joints))`` at a servo's
  update rate, the end point included exactly: what the serial bridge streams and the viewer
  animates.
* :meth:`Trajectory.to_csv`, :meth:`Trajectory.to_json`, :meth:`Trajectory.metrics`,
  :meth:`Trajectory.plot`.

A subclass implements ``duration``, ``n_joints`` and ``sample``; the rest comes from here.

:class:`Resampleable` is the part of the protocol that the consumers of trajectories (the
viewer's animations, the serial bridge's streams) use: ``duration`` and ``resample``. Every
:class:`Trajectory` is one, and so is any object with these two members.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from . import io, metrics

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure


class Samples(NamedTuple):
    """A trajectory sampled at times ``t`` (s).

    ``q`` (rad), ``qd`` (rad/s), ``qdd`` (rad/s^2), ``qddd`` (rad/s^3) are ``(N, n_joints)``
    for ``t`` of shape ``(N,)`` and ``(n_joints,)`` for a scalar ``t``.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    qddd: np.ndarray


@runtime_checkable
class Resampleable(Protocol):
    """What the viewer and the serial bridge need from a trajectory: its length and its samples.

    ``duration`` (s) and ``resample(rate_hz) -> (times (N,), q (N, n_joints))`` (s, rad), the
    end point included. Every :class:`Trajectory` follows it; ``isinstance(x, Resampleable)``
    also accepts any other object with these two members.
    """

    @property
    def duration(self) -> float: ...

    def resample(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray]: ...


class Trajectory(ABC):
    """Base class of every joint trajectory (see the module docstring for the protocol)."""

    @property
    @abstractmethod
    def duration(self) -> float:
        """Length of the motion (s)."""

    @property
    @abstractmethod
    def n_joints(self) -> int:
        """Number of joints."""

    @abstractmethod
    def sample(self, t: float | np.ndarray) -> Samples:
        """Position, velocity, acceleration and jerk at time(s) ``t`` (s)."""

    # -- derived from sample() ------------------------------------------------------------
    @property
    def q_start(self) -> np.ndarray:
        """Configuration at t = 0 (rad)."""
        return self.sample(0.0).q

    @property
    def q_end(self) -> np.ndarray:
        """Configuration at t = duration (rad)."""
        return self.sample(self.duration).q

    def breakpoints(self) -> np.ndarray:
        """Times (s) where a derivative may jump: at least ``0`` and ``duration``."""
        return np.array([0.0, self.duration])

    def times(self, rate_hz: float) -> np.ndarray:
        """Sample times at ``rate_hz`` (Hz): ``0, 1/rate, 2/rate, ...`` and ``duration`` exactly."""
        return io.resample_times(self.duration, rate_hz)

    def resample(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
        """``(times (N,), q (N, n_joints))`` at ``rate_hz`` (Hz), the end point included exactly.

        The last interval is shorter than ``1/rate_hz`` when the duration is not a multiple of
        it. Positions in rad.
        """
        t = self.times(rate_hz)
        return t, self.sample(t).q

    def to_csv(
        self,
        path: str | Path,
        rate_hz: float = 50.0,
        joint_names: Sequence[str] | None = None,
        derivatives: bool = False,
    ) -> Path:
        """Write the samples at ``rate_hz`` as CSV: header ``t,joint1,...`` (s, rad).

        With ``derivatives``, columns ``<joint>_qd`` (rad/s) and ``<joint>_qdd`` (rad/s^2) follow.
        Returns the path written.
        """
        return io.write_csv(self, path, rate_hz, joint_names, derivatives)

    def to_json(
        self, path: str | Path | None = None, rate_hz: float = 50.0, joint_names: Sequence[str] | None = None
    ) -> dict[str, Any]:
        """The samples at ``rate_hz`` as a JSON-ready dict (written to ``path`` if given).

        Keys: ``units`` ({"t": "s", "q": "rad"}), ``rate_hz``, ``duration_s``, ``joint_names``,
        ``t`` (list of N floats) and ``q`` (N lists of n_joints floats).
        """
        return io.to_json(self, path, rate_hz, joint_names)

    def metrics(self, samples_per_segment: int = 256) -> metrics.Metrics:
        """Peak velocity, acceleration, jerk and acceleration jumps per joint (see :class:`Metrics`)."""
        return metrics.compute_metrics(self, samples_per_segment)

    def plot(
        self,
        path: str | Path | None = None,
        deg: bool = False,
        rate_hz: float = 500.0,
        joint_names: Sequence[str] | None = None,
        title: str | None = None,
    ) -> Figure:
        """Angle, velocity and acceleration against time for every joint (see :func:`plot_trajectory`)."""
        from .plot import plot_trajectory

        return plot_trajectory(self, path=path, deg=deg, rate_hz=rate_hz, joint_names=joint_names, title=title)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_joints={self.n_joints}, duration={self.duration:.6g} s)"
