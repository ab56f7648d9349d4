"""The page's files: the HTML page, its scripts and style sheet (package data of
:mod:`arm5_pin.panel`), and meshcat's own viewer bundle (from the meshcat package), read once and
served from memory.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from .errors import PanelError

__all__ = ["ASSETS", "PageAssets", "meshcat_js"]

#: Files of the page (package data of arm5_pin.panel) and their content types.
ASSETS = {"panel.js": "text/javascript", "link.js": "text/javascript", "panel.css": "text/css"}


def meshcat_js() -> Path:
    """meshcat's own bundled viewer (three.js and msgpack included), from the meshcat package."""
    import meshcat

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise PanelError(f"meshcat's viewer bundle is missing at {path}")
    return path


class PageAssets:
    """The page's files, read from the package (and meshcat's bundle) when made."""

    def __init__(self) -> None:
        self.page = resources.files("arm5_pin.panel").joinpath("static/index.html").read_text("utf-8")
        self.assets = {
            name: resources.files("arm5_pin.panel").joinpath(f"static/{name}").read_bytes() for name in ASSETS
        }
        self.meshcat = meshcat_js().read_bytes()

    def index(self, token: str, estop_port: int) -> str:
        """The page, with the token and the E-STOP socket's port filled in."""
        return self.page.replace("{{TOKEN}}", token).replace("{{ESTOP_PORT}}", str(estop_port))

    def file(self, name: str) -> tuple[bytes, str] | None:
        """A file of the page by name (``meshcat.js`` included) and its content type, or ``None``."""
        if name == "meshcat.js":
            return self.meshcat, "text/javascript"
        if name not in ASSETS:
            return None
        return self.assets[name], ASSETS[name]
