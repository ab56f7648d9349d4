"""The page's messages: parsed and bounded, and the command table that runs each type.

A message is at most :data:`MAX_MESSAGE_CHARS` characters and :data:`MAX_DEPTH` levels of
nesting; a longer or deeper one gets an error reply naming the bound (the socket stays open).

:data:`COMMANDS` maps each message type (``type``) to its :class:`PageCommand`, as the
firmware's command table does: what it runs on the controller, what it replies, and whether
only the controlling page may send it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .errors import PanelError, PanelInputError

if TYPE_CHECKING:
    from .controller import PanelController
    from .server import PanelServer

__all__ = ["COMMANDS", "MAX_DEPTH", "MAX_MESSAGE_CHARS", "PageCommand", "Reply", "parse_message"]

#: Longest message the page may send (characters); a longer one gets an error reply.
MAX_MESSAGE_CHARS = 65536
#: Deepest nesting of a message (levels of objects and lists); a deeper one gets an error reply.
MAX_DEPTH = 8


def _depth(obj: Any) -> int:
    """Levels of nesting of a parsed JSON value (0 for a scalar), without recursion."""
    depth, level = 0, [(obj, 1)]
    while level:
        value, d = level.pop()
        if isinstance(value, dict | list):
            depth = max(depth, d)
            if d > MAX_DEPTH:
                return d
            level.extend((v, d + 1) for v in (value.values() if isinstance(value, dict) else value))
    return depth


def parse_message(text: object) -> dict[str, Any]:
    """A page's message: a JSON object with a string ``type``, within :data:`MAX_MESSAGE_CHARS`
    and :data:`MAX_DEPTH`.

    Raises:
        PanelInputError: Names ``message`` and what is wrong with it.
    """
    if not isinstance(text, str):
        raise PanelInputError("message", "expected a text message (JSON), got binary data")
    if len(text) > MAX_MESSAGE_CHARS:
        raise PanelInputError("message", f"longer than {MAX_MESSAGE_CHARS} characters ({len(text)})")
    try:
        msg = json.loads(text)
    except RecursionError:
        raise PanelInputError("message", f"nested deeper than {MAX_DEPTH} levels") from None
    except ValueError as exc:
        raise PanelInputError("message", f"not JSON: {exc}") from None
    if _depth(msg) > MAX_DEPTH:
        raise PanelInputError("message", f"nested deeper than {MAX_DEPTH} levels")
    if not isinstance(msg, dict) or not isinstance(msg.get("type"), str):
        raise PanelInputError("message", "expected a JSON object with a 'type'")
    return msg


def _field(msg: dict[str, Any], name: str) -> Any:
    """``msg[name]``, or an error naming the missing field."""
    if name not in msg:
        raise PanelInputError(name, f"missing from the {msg.get('type')!r} message")
    return msg[name]


Reply = dict[str, Any] | None


@dataclass(frozen=True)
class PageCommand:
    """One message type of the page (:data:`COMMANDS`).

    Attributes:
        run: Runs it in the panel's command thread: ``run(server, page, message)`` (``page``: the
            sending page's id) -> the reply to send that page, or None.
        control: Only the controlling page may send it (a view-only page gets an error reply).
    """

    run: Callable[[PanelServer, int, dict[str, Any]], Reply]
    control: bool = True


def _take_control(server: PanelServer, page: int, msg: dict[str, Any]) -> Reply:
    if server.controlling != page:
        server.controller.halt("another page took control")
        server.controlling = page
        server.controller.heartbeat()
    return None


def _jog(server: PanelServer, page: int, msg: dict[str, Any]) -> Reply:
    frame, mode, step = msg.get("frame", "base"), msg.get("mode", "hold"), msg.get("step", 0.005)
    server.controller.jog(_field(msg, "direction"), frame=frame, mode=mode, step=step)
    return None


def _preview(server: PanelServer, page: int, msg: dict[str, Any]) -> Reply:
    prev = server.controller.preview_target(_field(msg, "position"), msg.get("approach"))
    return {"type": "preview", "duration": prev["duration"], "q": prev["q"]}


def _teach(server: PanelServer, page: int, msg: dict[str, Any]) -> Reply:
    n = server.controller.teach(_field(msg, "program"), msg.get("move", "joint"))
    return {"type": "taught", "program": msg["program"], "steps": n}


def _save_program(server: PanelServer, page: int, msg: dict[str, Any]) -> Reply:
    if server.programs_dir is None:
        raise PanelError("no program folder: start the panel with --programs DIR")
    c = server.controller
    name = c._program_name(_field(msg, "name"), "name")  # PROGRAM_NAME: also a file name
    path = c.save_program(name, server.programs_dir / f"{name}.toml")
    return {"type": "saved", "program": name, "file": path.name}


def _do(action: Callable[[PanelController, dict[str, Any]], object], control: bool = True) -> PageCommand:
    """A command that calls the controller and replies nothing."""

    def run(server: PanelServer, page: int, msg: dict[str, Any]) -> Reply:
        action(server.controller, msg)
        return None

    return PageCommand(run, control)


#: The page's message types (``type``) and what each does, as the firmware's command table has
#: them: a type not in it gets an error reply naming ``type``. ``estop`` and ``take_control``
#: come from any page, the others from the controlling page only; a ``heartbeat`` that reaches
#: the queue (the reader counts the plain ones) does nothing more.
COMMANDS: dict[str, PageCommand] = {
    "estop": _do(lambda c, m: c.estop(), control=False),
    "take_control": PageCommand(_take_control, control=False),
    "heartbeat": _do(lambda c, m: None),
    "enable": _do(lambda c, m: c.enable()),
    "disable": _do(lambda c, m: c.disable()),
    "stop": _do(lambda c, m: c.halt("the Stop button")),
    "speed": _do(lambda c, m: c.set_speed(_field(m, "value"))),
    "joint": _do(lambda c, m: c.set_joint(_field(m, "index"), _field(m, "value"))),
    "joints": _do(lambda c, m: c.move_joints(_field(m, "q"))),
    "jog": PageCommand(_jog),
    "jog_release": _do(lambda c, m: c.jog_release()),
    "preview": PageCommand(_preview),
    "run_preview": _do(lambda c, m: c.run_preview()),
    "teach": PageCommand(_teach),
    "save_program": PageCommand(_save_program),
    "run_program": _do(lambda c, m: c.run_program(_field(m, "name"), m.get("loop", False))),
    "pause": _do(lambda c, m: c.pause()),
    "resume": _do(lambda c, m: c.resume()),
}
