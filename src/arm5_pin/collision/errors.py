"""Errors of the collision package."""

from __future__ import annotations

from ..exceptions import Arm5Error, InputError


class CollisionInputError(InputError):
    """A bad argument of a scene, a checker or a motion check (the message names the field)."""


class CollisionDataError(Arm5Error, ValueError):
    """A stored collision file (spheres, pairs, scene) is malformed (the message says where)."""
