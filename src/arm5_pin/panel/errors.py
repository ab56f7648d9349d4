"""Errors of the control panel."""

from __future__ import annotations

from ..exceptions import Arm5Error, InputError


class PanelError(Arm5Error):
    """The panel cannot do what was asked (wrong state, no control, a refused motion)."""


class PanelInputError(PanelError, InputError):
    """A value sent by the page (or a caller) is malformed or out of range; names the field
    (a :class:`PanelError` and an :class:`~arm5_pin.exceptions.InputError`)."""
