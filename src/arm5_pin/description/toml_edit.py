"""Edit a TOML file in place, keeping its comments and layout (on ``tomlkit``).

A description file is written by hand and read by people: an edit that sets a value (a
calibration, an identified DH length) must leave every comment, blank line and key order as
it was. :class:`TomlDocument` sets values at dotted key paths, keeps the comment that
followed the old value, and writes the file atomically (a temporary file next to it, then a
rename), after an optional check of the new text; when anything fails the file on disk is
the old one.

Key paths are dotted strings or sequences of segments:

- a name is a key of a table (``"controller.baud"``); missing tables on the way are created;
- a whole number indexes an array (``"joints.0.a_m"``, negative from the end);
- a name applied to an array of tables selects the table whose ``name`` key equals it
  (``"joints.joint2.servo.pulse_us"``), as the description names its joints.

Use a sequence (``("tool", "frame.name")``) for a key that itself contains a dot.

Example:
    >>> from arm5_pin.description.toml_edit import TomlDocument
    >>> doc = TomlDocument.parse('[[joints]]\\nname = "joint1"\\na_m = 0.1   # metres\\n')
    >>> doc.set("joints.joint1.a_m", 0.125)
    >>> print(doc.text(), end="")
    [[joints]]
    name = "joint1"
    a_m = 0.125   # metres
    >>> doc.get("joints.0.a_m")
    0.125
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import tomlkit
from tomlkit.items import AoT, Array, Item, Table

from ..exceptions import InputError

__all__ = ["TomlEditError", "TomlDocument", "edit_toml", "write_text_atomic"]

KeyPath = str | Sequence[str | int]
_MISSING = object()


class TomlEditError(InputError):
    """A key path that does not lead to a value, a value TOML cannot hold, or a text that is
    not TOML; ``field`` is the dotted key path (``"text"`` for the text, ``"path"`` for a
    missing path)."""


def _segments(key_path: KeyPath) -> list[str | int]:
    parts: list[str | int] = []
    dotted = isinstance(key_path, str)
    raw = key_path.split(".") if isinstance(key_path, str) else list(key_path)
    for part in raw:
        if isinstance(part, bool) or not isinstance(part, str | int):
            raise TomlEditError(str(key_path), f"segment {part!r} is neither a key nor an index")
        if isinstance(part, str):
            if part == "":
                raise TomlEditError(str(key_path), "empty segment")
            if dotted and part.lstrip("-").isdigit():
                part = int(part)
        parts.append(part)
    if not parts:
        raise TomlEditError(str(key_path), "empty key path")
    return parts


def _dotted(parts: Sequence[str | int]) -> str:
    return ".".join(str(p) for p in parts)


def _plain(value: Any) -> Any:
    """numpy scalars and arrays as Python numbers and lists (tomlkit knows only those)."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


class TomlDocument:
    """A parsed TOML file whose edits keep comments and layout.

    Args:
        text: The TOML text.
        source: Where it came from (a path, for messages and :meth:`write`), or ``None``.

    Raises:
        TomlEditError: ``text`` is not TOML.
    """

    def __init__(self, text: str, source: str | Path | None = None) -> None:
        self.source = Path(source) if source is not None else None
        try:
            self._doc = tomlkit.parse(text)
        except tomlkit.exceptions.ParseError as exc:
            raise TomlEditError("text", f"{self.source or '<text>'} is not TOML: {exc}") from exc

    @classmethod
    def parse(cls, text: str, source: str | Path | None = None) -> TomlDocument:
        """The document of a TOML text."""
        return cls(text, source)

    @classmethod
    def read(cls, path: str | Path) -> TomlDocument:
        """The document of a TOML file (UTF-8); :meth:`write` without a path writes it back there."""
        path = Path(path)
        return cls(path.read_text(encoding="utf-8"), path)

    @property
    def document(self) -> tomlkit.TOMLDocument:
        """The underlying ``tomlkit`` document, for edits this class does not offer."""
        return self._doc

    def _step(self, container: Any, part: str | int, parts: list[str | int], k: int, create: bool) -> Any:
        where = _dotted(parts[: k + 1])
        if isinstance(part, int):
            if not isinstance(container, AoT | Array | list):
                raise TomlEditError(where, f"{_dotted(parts[:k]) or 'the document'} is not an array")
            if not -len(container) <= part < len(container):
                raise TomlEditError(where, f"index {part} out of range (the array has {len(container)} entries)")
            return container[part]
        if isinstance(container, AoT | Array | list):
            named = [t for t in container if isinstance(t, dict) and t.get("name") == part]
            if len(named) != 1:
                found = "no" if not named else f"{len(named)}"
                raise TomlEditError(where, f"{found} entries of {_dotted(parts[:k])} with name = {part!r}")
            return named[0]
        if not isinstance(container, dict):
            raise TomlEditError(where, f"{_dotted(parts[:k])} is a value, not a table")
        if part not in container:
            if not create:
                raise TomlEditError(where, "no such key")
            container[part] = tomlkit.table()
        return container[part]

    def _parent(self, parts: list[str | int], create: bool) -> Any:
        container: Any = self._doc
        for k, part in enumerate(parts[:-1]):
            container = self._step(container, part, parts, k, create)
        return container

    def get(self, key_path: KeyPath, default: Any = _MISSING) -> Any:
        """The value at ``key_path`` as plain Python (``default`` when it is missing and given).

        Raises:
            TomlEditError: The path leads nowhere and no ``default`` is given.
        """
        parts = _segments(key_path)
        try:
            value = self._step(self._parent(parts, create=False), parts[-1], parts, len(parts) - 1, False)
        except TomlEditError:
            if default is _MISSING:
                raise
            return default
        return value.unwrap() if hasattr(value, "unwrap") else value

    def set(self, key_path: KeyPath, value: Any, *, comment: str | None = None) -> None:
        """Set the value at ``key_path``, keeping the comment after the old value (and its spacing).

        Missing tables on the way are created; arrays are not extended and entries of an array
        of tables are not created.

        Args:
            key_path: Where (see the module's description).
            value: A number, string, bool, list, dict or numpy array.
            comment: A comment for the value (without ``#``); ``None`` keeps the old one.

        Raises:
            TomlEditError: The path leads nowhere, or TOML cannot hold ``value``.
        """
        parts = _segments(key_path)
        parent = self._parent(parts, create=True)
        last = parts[-1]
        where = _dotted(parts)
        if isinstance(parent, Array) and isinstance(last, int):
            old = self._step(parent, last, parts, len(parts) - 1, False)  # checks the index
        elif isinstance(parent, dict) and isinstance(last, str):
            old = parent.get(last)
        elif isinstance(parent, AoT):
            raise TomlEditError(where, "a whole table of an array of tables cannot be set: set its keys")
        elif isinstance(parent, dict):
            raise TomlEditError(where, f"{_dotted(parts[:-1]) or 'the document'} is a table, not an array")
        else:
            raise TomlEditError(where, f"{_dotted(parts[:-1])} is a value, not a table or an array")
        try:
            new = tomlkit.item(_plain(value))
        except (TypeError, ValueError) as exc:
            raise TomlEditError(_dotted(parts), f"TOML cannot hold {value!r}: {exc}") from exc
        if isinstance(old, Item) and not isinstance(old, Table | AoT) and not isinstance(new, Table | AoT):
            new.trivia.indent = old.trivia.indent
            new.trivia.comment_ws = old.trivia.comment_ws
            new.trivia.comment = old.trivia.comment
            new.trivia.trail = old.trivia.trail
        if comment is not None:
            new.comment(comment.lstrip("#").strip())
        parent[last] = new

    def text(self) -> str:
        """The edited TOML text."""
        return tomlkit.dumps(self._doc)

    def write(self, path: str | Path | None = None, *, check: Callable[[str], object] | None = None) -> Path:
        """Write the text atomically to ``path`` (default: the file it was read from).

        Args:
            path: Where; ``None`` is :attr:`source`.
            check: Called with the new text before anything is written (e.g.
                ``ArmParams.from_toml``); an exception it raises propagates and leaves the
                file as it was.

        Returns:
            The path written.

        Raises:
            TomlEditError: No path (a parsed text with no source).
        """
        target = Path(path) if path is not None else self.source
        if target is None:
            raise TomlEditError("path", "the document was parsed from text: give the path to write")
        text = self.text()
        if check is not None:
            check(text)
        write_text_atomic(target, text)
        return target


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` so that readers see the old file or the whole new one.

    The text goes to a temporary file in the same directory, is flushed to disk, and replaces
    ``path`` by a rename; an existing file's permission bits are kept. On any error the
    temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    mode = path.stat().st_mode & 0o7777 if path.exists() else None
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        if mode is not None:
            os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


@contextlib.contextmanager
def edit_toml(path: str | Path, *, check: Callable[[str], object] | None = None) -> Iterator[TomlDocument]:
    """Edit a TOML file in a ``with`` block: written atomically when the block ends without error.

    An exception inside the block (or from ``check``) leaves the file as it was.

    Example:
        >>> import pathlib, tempfile
        >>> p = pathlib.Path(tempfile.mkdtemp()) / "bus.toml"
        >>> _ = p.write_text("[bus]\\nbaud = 115200  # bits/s\\n")
        >>> with edit_toml(p) as doc:
        ...     doc.set("bus.baud", 1000000)
        >>> print(p.read_text(), end="")
        [bus]
        baud = 1000000  # bits/s
    """
    doc = TomlDocument.read(path)
    yield doc
    doc.write(check=check)
