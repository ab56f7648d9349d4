"""Exceptions raised by arm5_pin.

Every error the library raises on purpose derives from :class:`Arm5Error`. Errors about bad
input also derive from :class:`ValueError`, so ``except ValueError`` keeps working for callers
that do not know this package.
"""

from __future__ import annotations


class Arm5Error(Exception):
    """Base class of every error raised on purpose by arm5_pin."""


class ParamsError(Arm5Error, ValueError):
    """An arm description (TOML) is invalid.

    Attributes:
        field: Dotted path of the offending field, e.g. ``joints[2].lower_deg``.
        source: File the description came from, or ``None`` for in-memory data.
    """

    def __init__(self, field: str, message: str, source: str | None = None) -> None:
        self.field = field
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field}: {message}")


class InputError(Arm5Error, ValueError):
    """A bad argument: the message starts with the argument's name.

    The modules' input errors (bad joint values, trajectories, IK targets, viewer input,
    protocol frames, ...) derive from it.

    Attributes:
        field: Name of the offending argument, e.g. ``q``, ``duration`` or ``approach``.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


class ConfigurationError(InputError):
    """A joint configuration (or joint velocity) has the wrong shape or non-finite entries."""


class FrameNotFoundError(Arm5Error, KeyError):
    """A frame name is not part of the model."""

    def __init__(self, name: str, available: list[str]) -> None:
        self.name = name
        self.available = list(available)
        super().__init__(f"frame {name!r} not found; available: {', '.join(self.available)}")

    def __str__(self) -> str:  # KeyError would quote the whole message
        return str(self.args[0])


class CollisionError(Arm5Error):
    """A motion or configuration was refused because it collides (see :mod:`arm5_pin.collision`).

    Attributes:
        report: What the collision check found (a ``MotionReport``: ``time``, ``q``, ``contact``).
    """

    def __init__(self, message: str, report: object = None) -> None:
        self.report = report
        super().__init__(message)
