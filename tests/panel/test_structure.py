"""The panel's modules each hold one part: none grows past the size of one concern, the controller
offers every method the docs list, and the names the server module held stay importable from it."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import arm5_pin.panel
from arm5_pin.panel import PanelController, server

PANEL = Path(arm5_pin.panel.__file__).resolve().parent
DOC = Path(__file__).resolve().parents[2] / "docs" / "panel.md"


def test_no_panel_module_holds_more_than_one_concern() -> None:
    sizes = {f.name: len(f.read_text().splitlines()) for f in PANEL.glob("*.py")}
    assert len(sizes) > 10, sizes  # the walk found the parts
    assert {name: n for name, n in sizes.items() if n > 450} == {}


def test_the_controller_offers_every_method_the_docs_list() -> None:
    text = DOC.read_text()
    part = text[text.index("`PanelController` is usable without the page") :]
    part = part[: part.index("\n\n")]
    listed = set(re.findall(r"`([a-z_]+)\(", part))
    assert {"enable", "estop", "move_joints", "jog", "run_program", "heartbeat"} <= listed
    missing = sorted(m for m in listed if not callable(getattr(PanelController, m, None)))
    assert missing == []


def test_the_servers_old_names_are_the_parts_own_objects() -> None:
    homes = {
        "Guard": "guard",
        "HOST": "guard",
        "SECURITY_HEADERS": "guard",
        "WEB_LOGGERS": "guard",
        "EStopListener": "estop_socket",
        "ESTOP_MAX_BYTES": "estop_socket",
        "COMMANDS": "page_commands",
        "PageCommand": "page_commands",
        "parse_message": "page_commands",
        "MAX_DEPTH": "page_commands",
        "MAX_MESSAGE_CHARS": "page_commands",
        "SUPERSEDED": "page_queue",
        "ASSETS": "assets",
        "meshcat_js": "assets",
    }
    for name, home in homes.items():
        part = importlib.import_module(f"arm5_pin.panel.{home}")
        assert getattr(server, name) is getattr(part, name), name
        assert name in server.__all__, name
