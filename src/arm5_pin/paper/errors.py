"""Errors of the paper's reproduction."""

from __future__ import annotations

from ..exceptions import Arm5Error


class PickAndPlaceError(Arm5Error):
    """A target of the pick and place cannot be reached (the message says which)."""


__all__ = ["PickAndPlaceError"]
