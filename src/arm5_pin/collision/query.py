"""The collision query interface (:class:`CollisionQuery`) and the values its answers are made of.

:class:`CollisionQuery` is what the IK (``checker=``), the trajectory planners, the Cartesian
motions, the jog, the serial bridge and the control panel take: ``in_collision``, ``check``,
``distance``, ``check_motion``, ``require_free`` (rad, m, s). :class:`~arm5_pin.collision.CollisionChecker`
implements it; a caller's own checker may too. Free has one meaning everywhere: :func:`is_free`,
not ``in_collision``; :func:`free_rows` keeps the free rows of a batch; :func:`as_query` turns a
wrong object into a typed error that names the missing methods.

Example:
    >>> import numpy as np
    >>> from arm5_pin import Arm
    >>> from arm5_pin.collision import CollisionChecker, Scene
    >>> checker = CollisionChecker(Arm.default(), Scene.paper())
    >>> isinstance(checker, CollisionQuery)
    True
    >>> is_free(checker, np.radians([90, 90, 0, 0, 90]))
    True
    >>> try:
    ...     as_query("table")
    ... except ValueError as exc:  # an InputError naming the field and what is missing
    ...     print(str(exc).split(", got ")[1])
    a str without in_collision, check, distance, check_motion, require_free
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

from .._query import QUERY_METHODS, CollisionQuery, as_query, free_rows, is_free

__all__ = [
    "QUERY_METHODS",
    "CollisionQuery",
    "CollisionReport",
    "CollisionStatus",
    "Contact",
    "DistanceReport",
    "as_query",
    "free_rows",
    "is_free",
]


@dataclass
class Contact:
    """One colliding (or closest) pair.

    Attributes:
        a, b: Names of the two things: a link (``link3``) or a scene object (``table``).
        geometry_a, geometry_b: The geometry objects (``link3_1``, ``table``).
        distance: Their distance (m), negative for penetration where coal tells it; NaN if unknown.
    """

    a: str
    b: str
    geometry_a: str
    geometry_b: str
    distance: float = float("nan")

    def __str__(self) -> str:
        return f"{self.a} / {self.b}"


class CollisionStatus(StrEnum):
    """What a collision check found (a ``str``): ``FREE`` (no checked pair touches) or ``COLLISION``."""

    FREE = "free"
    COLLISION = "collision"


@dataclass(kw_only=True)
class CollisionReport:
    """What :meth:`CollisionChecker.check` found at one configuration (built by keyword).

    Attributes:
        in_collision: Any pair in collision.
        contacts: The colliding pairs.
        status: :class:`CollisionStatus` (derived). success: free (derived).
    """

    in_collision: bool
    contacts: list[Contact] = field(default_factory=list)

    @property
    def status(self) -> CollisionStatus:
        """``collision`` when any pair collides, else ``free``."""
        return CollisionStatus.COLLISION if self.in_collision else CollisionStatus.FREE

    @property
    def success(self) -> bool:
        """No pair collides (``status`` is ``free``)."""
        return not self.in_collision

    @property
    def links(self) -> list[tuple[str, str]]:
        """The colliding pairs as (link or object, link or object) names."""
        return [(c.a, c.b) for c in self.contacts]

    def __str__(self) -> str:
        if not self.in_collision:
            return "free"
        return "in collision: " + ", ".join(sorted({str(c) for c in self.contacts}))


@dataclass(kw_only=True)
class DistanceReport:
    """What :meth:`CollisionChecker.distance` found: the minimum distance (m) and its pair (built by
    keyword; a measurement, with no status: compare ``distance`` with what you need)."""

    distance: float
    closest: Contact | None
