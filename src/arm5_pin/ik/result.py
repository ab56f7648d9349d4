"""What an IK call returns, and the vocabulary of its tasks: :class:`Mode`, :class:`IKStatus`,
:class:`IKResult` and the typed error of bad IK arguments.

Example:
    >>> Mode("position+axis") is Mode.AXIS, MODES
    (True, ('position', 'position+axis', 'pose'))
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from ..exceptions import InputError


class IKInputError(InputError):
    """A bad argument to the IK (non-finite target, non-unit approach, unknown mode, ...).

    Attributes:
        field: Name of the argument, e.g. ``target`` or ``approach``.
    """


class Mode(StrEnum):
    """The task an IK call solves (a ``str``: ``Mode.POSE == "pose"``).

    ``POSITION``: the tool position (3 residual rows). ``AXIS`` (``"position+axis"``): position
    and the approach axis, z of ``tool0`` (6 rows). ``POSE``: position and orientation (6 rows).
    """

    POSITION = "position"
    AXIS = "position+axis"
    POSE = "pose"

    @classmethod
    def parse(cls, mode: object, field: str = "mode") -> Mode:
        """``mode`` (a :class:`Mode` or its string) as a :class:`Mode`; :class:`IKInputError` otherwise."""
        try:
            m = _BY_NAME.get(mode)  # a dict look-up: Mode(...) costs a microsecond
        except TypeError:  # unhashable
            m = None
        if m is None:
            raise IKInputError(field, f"expected one of {', '.join(MODES)}, got {mode!r}")
        return m


#: The mode names, in order of growing task size.
MODES: tuple[str, ...] = tuple(m.value for m in Mode)
_BY_NAME: dict[str, Mode] = {m.value: m for m in Mode}


class IKStatus(StrEnum):
    """Why an IK run ended; each failure backed by what was measured.

    ``CONVERGED``: within the tolerances and the limits. ``UNREACHABLE``: the position is out of
    reach (outside the reach sphere, or no run meets it with or without the limits).
    ``ORIENTATION_UNREACHABLE``: a configuration within the limits meets the position, none the
    orientation too. ``JOINT_LIMITS``: an answer outside the limits meets the target (the message
    names the joints by the arm's names). ``MAX_ITERATIONS``: the budget ended the nearest run
    while it was still improving. ``COLLISION``: every answer found collides (with a checker).
    ``TORQUE_LIMIT``: the target is reachable, but the servos (the description's servo models)
    cannot hold any answer found against gravity: the pose is reachable, not holdable.
    """

    CONVERGED = "converged"
    UNREACHABLE = "unreachable"
    ORIENTATION_UNREACHABLE = "orientation_unreachable"
    JOINT_LIMITS = "joint_limits"
    MAX_ITERATIONS = "max_iterations"
    COLLISION = "collision"
    TORQUE_LIMIT = "torque_limit"


@dataclass(kw_only=True)
class IKResult:
    """The answer of :func:`~arm5_pin.ik.solve_ik` (built by keyword).

    Attributes:
        q: Joint angles (rad), always within the joint limits.
        status: :class:`IKStatus`.
        success: ``status`` is ``converged``: errors within the caller's tolerances and ``q``
            within limits (derived from ``status``).
        iterations: Damped-least-squares iterations over all runs (0: the closed form was exact).
        restarts: Runs started after the first one.
        position_error: |p* - p| (m).
        orientation_error: Orientation error (rad): angle of R* R^T (pose), angle between the
            approach axes (position+axis), 0 in position mode.
        message: A sentence for a person.
        mode: The task that was solved (a :class:`Mode`, which is a ``str``).
        axis_error: For the paper's geometry, how far (rad) the wanted approach axis is from the
            nearest one the arm can have at that position (0 when reachable); NaN if unknown.
        contact: With a collision checker: for status ``collision``, the colliding pair of the
            nearest answer (a ``Contact``: ``a``, ``b`` names of links or scene objects); else None.
    """

    q: np.ndarray
    status: IKStatus
    iterations: int
    restarts: int
    position_error: float
    orientation_error: float
    message: str
    mode: str
    axis_error: float = math.nan
    contact: object = None

    @property
    def success(self) -> bool:
        """The target is met: ``status`` is :attr:`IKStatus.CONVERGED`."""
        return self.status is IKStatus.CONVERGED

    def as_dict(self) -> dict:
        """Plain data for JSON."""
        return {
            "q_rad": self.q.tolist(),
            "success": self.success,
            "status": self.status.value,
            "iterations": self.iterations,
            "restarts": self.restarts,
            "position_error_m": self.position_error,
            "orientation_error_rad": self.orientation_error,
            "axis_error_rad": None if math.isnan(self.axis_error) else self.axis_error,
            "mode": str(self.mode),
            "message": self.message,
            "contact": None if self.contact is None else [self.contact.a, self.contact.b],
        }


__all__ = ["MODES", "IKInputError", "IKResult", "IKStatus", "Mode"]
