"""Exceptions of the viewer.

Input errors (a bad trajectory, a bad URL) derive from :class:`ValueError`; trouble with the
server or the file system derives from :class:`OSError`, so callers that do not know this
package can still catch them.
"""

from __future__ import annotations

from ..exceptions import Arm5Error, InputError


class VizError(Arm5Error):
    """Base class of the viewer's errors."""


class ViewerInputError(VizError, InputError):
    """A value given to the viewer is invalid (names the field and the value)."""


class ServerError(VizError, OSError):
    """The meshcat server could not be started, reached, or has stopped."""


class PortInUseError(ServerError):
    """The requested web port on 127.0.0.1 is taken by another program."""

    def __init__(self, port: int) -> None:
        self.port = port
        super().__init__(
            f"port {port} on 127.0.0.1 is already in use; choose another port or leave it unset to pick a free one"
        )


class ExportError(VizError, OSError):
    """A file (static HTML page, screenshot) could not be written."""


class BrowserError(VizError, OSError):
    """The headless browser is missing or failed."""
