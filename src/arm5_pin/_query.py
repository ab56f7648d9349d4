"""The collision query interface every layer takes: :class:`CollisionQuery` and the one meaning of "free".

Its public home is :mod:`arm5_pin.collision.query` (``arm5_pin.collision.CollisionQuery``); it is
defined here, beside the package's other shared definitions, so that the layers the collision
package itself builds on (``ik``, ``trajectory``) can take it without importing that package.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from .exceptions import InputError

if TYPE_CHECKING:  # the types of the answers (typing only: no import at run time)
    from .collision.motion import MotionReport
    from .collision.query import CollisionReport, DistanceReport

#: The methods of :class:`CollisionQuery`, in the order its docstring gives them.
QUERY_METHODS = ("in_collision", "check", "distance", "check_motion", "require_free")


@runtime_checkable
class CollisionQuery(Protocol):
    """What the IK, the trajectory planners, the Cartesian motions, the jog, the bridge and the panel
    ask of a collision checker (:class:`arm5_pin.collision.CollisionChecker` is one).

    Configurations are joint values in rad, ``(n,)`` for one or ``(..., n)`` for many; distances
    are in m; a motion is a timed trajectory (``duration`` in s and ``sample(t)``) or a joint path
    ``(K, n)`` (rad) joined by straight joint-space segments.

    *Free* means :meth:`in_collision` is False: no checked pair of shapes touches. A checker must
    never call a configuration free where its shapes touch.
    """

    def in_collision(self, q: object) -> bool | np.ndarray:
        """Whether ``q`` collides: ``(n,)`` rad -> bool, ``(..., n)`` -> bool array of shape ``(...)``."""
        ...

    def check(self, q: object) -> CollisionReport | np.ndarray:
        """Every colliding pair at ``q`` ``(n,)`` rad: a report with ``in_collision`` and ``contacts``
        (each naming a link or an object as ``a`` and ``b``); ``(..., n)`` -> an object array of them."""
        ...

    def distance(self, q: object) -> DistanceReport | tuple[np.ndarray, np.ndarray]:
        """The smallest distance (m, negative for overlap) over the checked pairs and its pair.

        ``(n,)`` rad -> a report with ``distance`` (m) and ``closest`` (the pair, with ``a`` and
        ``b`` naming a link or an object); ``(..., n)`` -> ``(distances (...) m, pair indices (...))``.
        """
        ...

    def check_motion(self, motion: object, tol: float | None = None) -> MotionReport:
        """A motion checked continuously: a report with ``status`` and ``success`` (free), ``time``
        (s, or the path parameter of a joint path) and ``contact`` of the first collision; a
        clearance up to ``tol`` (m) counts as contact."""
        ...

    def require_free(self, motion: object, what: str = "motion") -> MotionReport:
        """:meth:`check_motion`, raising :class:`~arm5_pin.exceptions.CollisionError` (the message
        names ``what``, the time and the pair) when the motion collides."""
        ...


def as_query(checker: object, field: str = "checker", error: type[InputError] = InputError) -> CollisionQuery:
    """``checker`` itself when it is a :class:`CollisionQuery`, else ``error(field, ...)`` naming what is missing.

    Raises:
        InputError: (or ``error``) ``checker`` lacks a method of the protocol; the message names
            the type and each missing method.
    """
    missing = [m for m in QUERY_METHODS if not callable(getattr(checker, m, None))]
    if missing:
        raise error(
            field,
            f"expected a CollisionQuery (e.g. arm5_pin.collision.CollisionChecker), got a "
            f"{type(checker).__name__} without {', '.join(missing)}",
        )
    return checker  # type: ignore[return-value]


def is_free(checker: CollisionQuery, q: object) -> bool | np.ndarray:
    """The one meaning of free: not :meth:`CollisionQuery.in_collision` (``(n,)`` -> bool, ``(..., n)`` -> array)."""
    hit = checker.in_collision(q)
    if isinstance(hit, bool | np.bool_):
        return not bool(hit)
    return ~np.asarray(hit, dtype=bool)


def free_rows(checker: CollisionQuery, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of ``Q`` ``(k, n)`` (rad) that are free, in their order, and the ``(k,)`` mask of those that collide."""
    Q = np.asarray(Q, dtype=float).reshape(len(Q), -1)
    if len(Q) == 0:
        return Q, np.zeros(0, dtype=bool)
    hit = np.atleast_1d(np.asarray(checker.in_collision(Q), dtype=bool))
    return Q[~hit], hit
