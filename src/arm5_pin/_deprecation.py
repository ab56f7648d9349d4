"""Old names kept for one release: renamed keyword arguments and renamed attributes.

:func:`renamed` lets a function still take a keyword argument under its old name: the value
goes to the new name and a :class:`DeprecationWarning` names both (pointing at the caller's
line). Giving both names is a :class:`TypeError`, as giving one argument twice is. Its wrapper
costs a few hundred nanoseconds a call; a function timed in microseconds declares the old name
itself instead, as a keyword-only parameter defaulting to :data:`UNSET`, and hands it to
:func:`renamed_value` (the same warning and error, no wrapper)::

    def solve(self, p, q0=None, *, q_ref=UNSET):
        if q_ref is not UNSET:
            q0 = renamed_value("AnalyticIK.solve", "q_ref", "q0", q_ref, q0 is not None)

:func:`renamed_attribute` is a read-only property that returns another attribute and warns.

Example:
    >>> import warnings
    >>> @renamed(fps="rate_hz")
    ... def frames(duration, *, rate_hz=30.0):
    ...     return round(duration * rate_hz)
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     frames(2.0, fps=10.0)
    20
    >>> str(caught[0].message)
    'frames(fps=...) is deprecated: use rate_hz=...'
"""

from __future__ import annotations

import functools
import importlib
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

__all__ = ["UNSET", "moved_names", "renamed", "renamed_attribute", "renamed_function", "renamed_value", "warn"]


class _Unset:
    def __repr__(self) -> str:
        return "<deprecated, unset>"


#: Default of an old keyword a function declares itself (see :func:`renamed_value`).
UNSET: Any = _Unset()


def warn(message: str, stacklevel: int = 3) -> None:
    """Issue a :class:`DeprecationWarning` pointing ``stacklevel`` frames up (default: the caller's caller)."""
    warnings.warn(message, DeprecationWarning, stacklevel=stacklevel)


def renamed_value(name: str, old: str, new: str, value: Any, new_given: bool, stacklevel: int = 4) -> Any:
    """The value of the old keyword ``old`` of ``name()``, with the warning of :func:`renamed`.

    Raises:
        TypeError: ``new_given``: both names were given.
    """
    if new_given:
        raise TypeError(f"{name}() got both {old}= (deprecated) and {new}=: give {new}= only")
    warn(f"{name}({old}=...) is deprecated: use {new}=...", stacklevel=stacklevel)
    return value


def renamed(**old_to_new: str) -> Callable[[F], F]:
    """Decorator: keyword arguments renamed from ``old`` to ``new`` (``@renamed(tol="tolerance")``).

    The wrapped function keeps its signature and docstring (``inspect.signature`` shows the new
    names only).
    """
    old_names = frozenset(old_to_new)
    for old, new in old_to_new.items():
        if not (old.isidentifier() and new.isidentifier()) or old == new:
            raise ValueError(f"renamed: {old!r} -> {new!r} is no renaming")

    def decorate(func: F) -> F:
        name = func.__qualname__

        @functools.wraps(func)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            if kwargs and not old_names.isdisjoint(kwargs):
                for old in old_names.intersection(kwargs):
                    new = old_to_new[old]
                    kwargs[new] = renamed_value(name, old, new, kwargs.pop(old), new in kwargs)
            return func(*args, **kwargs)

        wrapper.__deprecated_kwargs__ = dict(old_to_new)  # type: ignore[attr-defined]
        return wrapper  # type: ignore[return-value]

    return decorate


def renamed_function(new: F, old: str) -> F:
    """The function ``new`` under its old name ``old``: the same call, with a :class:`DeprecationWarning`."""

    @functools.wraps(new)
    def old_function(*args: Any, **kwargs: Any) -> Any:
        warn(f"{old} is deprecated: use {new.__name__}")
        return new(*args, **kwargs)

    old_function.__name__ = old_function.__qualname__ = old
    old_function.__doc__ = f"Deprecated: the old name of :func:`{new.__name__}`."
    old_function.__deprecated__ = True  # type: ignore[attr-defined]
    return old_function  # type: ignore[return-value]


class _RenamedAttribute(property):
    """A property that reads another attribute and warns (see :func:`renamed_attribute`)."""

    def __init__(self, new: str, old: str | None) -> None:
        super().__init__(self._get, doc=f"Deprecated: the same as :attr:`{new}`.")
        self.new, self.old = new, old

    def __set_name__(self, owner: type, name: str) -> None:
        self.old = self.old or name

    def _get(self, obj: Any) -> Any:
        warn(f"{type(obj).__name__}.{self.old} is deprecated: use .{self.new}", stacklevel=3)
        return getattr(obj, self.new)


def renamed_attribute(new: str, old: str | None = None) -> property:
    """A read-only property that returns ``self.<new>`` with a :class:`DeprecationWarning`.

    Args:
        new: The attribute's current name.
        old: The old name, for the message (default: the name it is assigned to in the class).
    """
    return _RenamedAttribute(new, old)


def moved_names(module: str, moved: dict[str, str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A module's ``__getattr__`` and ``__dir__`` for names that moved to other modules.

    ``moved`` maps each name to the module it lives in now. Reading a moved name from ``module``
    imports it from there and issues a :class:`DeprecationWarning` naming both places, pointing at
    the reader's line; any other name is an :class:`AttributeError`. Use::

        __getattr__, __dir__ = moved_names(__name__, MOVED)
    """

    def __getattr__(name: str) -> Any:
        where = moved.get(name)
        if where is None:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        warnings.warn(f"{module}.{name} moved to {where}.{name}", DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(where), name)

    def __dir__() -> list[str]:
        return sorted(moved)

    return __getattr__, __dir__
