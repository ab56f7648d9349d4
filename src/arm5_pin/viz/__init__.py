"""meshcat previews of the arm: a live viewer on 127.0.0.1, animations, static HTML, PNGs."""

from .browser import browser_args, find_chromium, screenshot_html
from .errors import BrowserError, ExportError, PortInUseError, ServerError, ViewerInputError, VizError
from .process import MeshcatServer
from .render import render_png
from .viewer import ArmViewer, trajectory_samples

__all__ = [
    "ArmViewer",
    "BrowserError",
    "ExportError",
    "MeshcatServer",
    "PortInUseError",
    "ServerError",
    "ViewerInputError",
    "VizError",
    "browser_args",
    "find_chromium",
    "render_png",
    "screenshot_html",
    "trajectory_samples",
]
