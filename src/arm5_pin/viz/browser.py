"""Headless chromium: PNG screenshots of the viewer's static pages.

Chromium is Debian's ``chromium`` (installed by ``scripts/setup-system.sh``); the
environment variable ``ARM5_CHROMIUM`` names another executable. It runs with software
WebGL (SwiftShader), no sandbox, no network services and a fresh, temporary profile.

This module knows pages, not arms: :func:`arm5_pin.viz.render.render_png` builds the arm's
scene with :class:`~arm5_pin.viz.viewer.ArmViewer` and hands its page to :func:`screenshot_html`.

Example:
    >>> browser_args()[:2]
    ['--no-sandbox', '--use-angle=swiftshader']
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from .errors import BrowserError, ExportError, ViewerInputError

#: Flags of every chromium started by the project (a fresh --user-data-dir is added per run).
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--disable-extensions",
    "--no-first-run",
    "--no-default-browser-check",
    "--hide-scrollbars",
    "--mute-audio",
)


def find_chromium() -> str:
    """Path of the chromium executable; :class:`BrowserError` says how to install it if missing."""
    env = os.environ.get("ARM5_CHROMIUM")
    if env:
        if shutil.which(env) is None:
            raise BrowserError(f"ARM5_CHROMIUM={env!r} is not an executable")
        return str(shutil.which(env))
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    raise BrowserError(
        "chromium not found: run `make setup` (scripts/setup-system.sh installs Debian's chromium) or set ARM5_CHROMIUM"
    )


def browser_args() -> list[str]:
    """The chromium flags used by the project, without ``--headless`` (Playwright adds its own)."""
    return [f for f in CHROMIUM_FLAGS if f != "--headless"]


def _check_size(value: int, field: str) -> int:
    if not isinstance(value, int) or not 16 <= value <= 4096:
        raise ViewerInputError(field, f"expected an integer number of pixels in 16..4096, got {value!r}")
    return value


def screenshot_html(
    html: str, path: str | Path, width: int = 800, height: int = 600, settle_ms: int = 3000, timeout: float = 90.0
) -> Path:
    """Render the page ``html`` in headless chromium and write a ``width`` x ``height`` PNG to ``path``.

    ``settle_ms`` of virtual time lets the page load and draw (and a playing animation run
    on). Missing parent folders of ``path`` are created. Raises :class:`BrowserError` when
    chromium fails, :class:`ExportError` when ``path`` cannot be written.
    """
    width, height = _check_size(width, "width"), _check_size(height, "height")
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ExportError(f"cannot write {str(path)!r}: cannot create the folder {str(path.parent)!r}") from exc
    exe = find_chromium()
    with tempfile.TemporaryDirectory(prefix="arm5-chromium-") as tmp:
        page = Path(tmp) / "scene.html"
        page.write_text(html, encoding="utf-8")
        png = Path(tmp) / "shot.png"
        args = [
            exe,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={Path(tmp) / 'profile'}",
            f"--window-size={width},{height}",
            f"--virtual-time-budget={int(settle_ms)}",
            f"--screenshot={png}",
            page.as_uri(),
        ]
        try:
            proc = subprocess.run(args, stdin=subprocess.DEVNULL, capture_output=True, timeout=timeout, check=False)
        except subprocess.TimeoutExpired:
            raise BrowserError(f"chromium did not finish the screenshot within {timeout:g} s") from None
        if proc.returncode != 0 or not png.exists():
            tail = proc.stderr.decode("utf-8", "replace").strip().splitlines()[-3:]
            raise BrowserError(f"chromium failed (exit code {proc.returncode}): {' | '.join(tail)}")
        try:
            shutil.copyfile(png, path)
        except OSError as exc:
            raise ExportError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from exc
    return path
