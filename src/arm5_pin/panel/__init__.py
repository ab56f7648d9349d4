"""A control panel in the browser: see the arm, move it, stop it (``arm5 panel``).

:class:`PanelController` checks and streams every motion the page asks for; :class:`PanelServer`
serves the page and its websocket on 127.0.0.1 with a per-start token (see ``docs/panel.md``).
"""

from .controller import PanelController, Program
from .errors import PanelError, PanelInputError
from .server import PanelServer

__all__ = ["PanelController", "PanelError", "PanelInputError", "PanelServer", "Program"]
