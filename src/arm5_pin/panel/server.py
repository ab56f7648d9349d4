"""The panel's web server: one page, its websocket and an E-STOP socket, on 127.0.0.1 only.

Built on Starlette (routing, requests, websockets) served by uvicorn with the ``websockets``
protocol implementation: small, typed, well maintained libraries; no HTTP or websocket code
of our own. The server binds a socket on ``127.0.0.1`` itself and hands it to uvicorn, so that
it can never listen elsewhere.

Every request, the websocket included, passes :class:`Guard` first, which answers 403 unless

* the ``token`` query parameter equals the random token of this start (``secrets``, compared
  in constant time): the URL the command prints is the only way in;
* the ``Host`` header names this server (``127.0.0.1:PORT`` or ``localhost:PORT``): a page of
  another site that rebinds its DNS name to 127.0.0.1 is refused;
* an ``Origin`` header, where the browser sends one, is this server's: another web page
  open in the same browser cannot drive the arm (browsers send ``Origin`` with every
  websocket handshake and every cross-site request).

One page controls at a time: a page that connects while no page controls gets control, the
others are view-only (their E-STOP works too) until they send ``take_control``. When the
controlling page closes its websocket, or stops sending heartbeats, the motion stops (see
:class:`~arm5_pin.panel.controller.PanelController`), and no page controls until one takes
control (or a new page connects): control never passes to another open page by itself.

Messages from the page are JSON objects with a ``type``; the server answers with JSON state
(``type: state``, about 20 per second) and the scene as binary meshcat commands.

Each page also opens a second websocket, the E-STOP socket (:class:`EStopListener`): a server of
its own on another port of ``127.0.0.1`` (the page learns it from the page it is served), in a
*process* of its own (:mod:`arm5_pin.panel.estop_process`), behind the same token, ``Host`` and
``Origin`` checks (the panel's page is the one Origin allowed). Nothing but E-STOPs travel on it,
and nothing of the panel's process runs in that process (not the page's socket, not the control
loop, not the checks, not the interpreter lock they share), so an E-STOP never waits behind the
page's other messages, on the wire, in the web stack or for the interpreter: the page sends every
E-STOP on both sockets. That process writes the ESTOP frame itself, to a duplicate of the serial
port's descriptor, with the seq the bridge keeps for it
(:meth:`~arm5_pin.hardware.bridge.ServoBridge.estop_line`: one the board obeys and that moves
nothing of its sequence window); then the panel is told, and acts on it as on any E-STOP
(:meth:`~arm5_pin.panel.controller.PanelController.estop_now`, which writes the bridge's own ESTOP
frame and takes no lock). No queued message of any page starts between the two. An E-STOP on it
names the page (``client``, from its hello): that page's queue holds (nothing of it runs) until
the same E-STOP arrives in order on the page's own socket, which drops what was sent before it
(or, should it not come within :data:`ESTOP_HOLD_S`, the queue is dropped as it is).

Each websocket has its own reader task, which does nothing but take the messages off the socket
as they arrive: an ``estop`` (from any page) is acted on right there, before any message queued
ahead of it (the ESTOP frame is written by
:meth:`~arm5_pin.panel.controller.PanelController.estop_now`, and every message that arrived
before it and is not done yet is dropped, so that an ``enable`` queued before an E-STOP cannot
undo it); a heartbeat is counted at once; everything else goes into the page's queue. A worker
task takes the queue in order and runs each command (its entry in the command table,
:data:`COMMANDS`: message type -> handler) in the panel's command thread, so that the
checks (servo ranges, collisions, IK, plans) never hold up the event loop; a slider message
that a newer one of the same slider already replaces in the queue is skipped. The scene and the
state are computed in a thread as well.

A message is at most :data:`MAX_MESSAGE_CHARS` characters and :data:`MAX_DEPTH` levels of
nesting; a longer or deeper one gets an error reply naming the bound (the socket stays open).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import hmac
import itertools
import json
import logging
import math
import mmap
import secrets
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs

import uvicorn
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import PlainTextResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..exceptions import Arm5Error
from ..kinematics.model import Arm
from .controller import PanelController
from .errors import PanelError, PanelInputError
from .scene import PanelScene

log = logging.getLogger(__name__)

HOST = "127.0.0.1"
#: Longest message the page may send (characters); a longer one gets an error reply.
MAX_MESSAGE_CHARS = 65536
#: Deepest nesting of a message (levels of objects and lists); a deeper one gets an error reply.
MAX_DEPTH = 8
#: Largest websocket message the protocol takes at all (bytes); a larger one closes the socket
#: (code 1009). Up to this size an oversize message is answered, not dropped.
WS_MAX_BYTES = 1 << 20
#: After an E-STOP on ``/estop``, the page's queue holds at most this long (s) for the same
#: E-STOP on its own socket; then what is queued is dropped.
ESTOP_HOLD_S = 2.0
#: Largest message the E-STOP socket takes (bytes); a larger one closes that socket (code 1009).
ESTOP_MAX_BYTES = 4096
#: Slider messages a newer one of the same kind (and joint) replaces: only the newest is run.
SUPERSEDED = {"joint": "index", "joints": None, "speed": None}
#: Files of the page (package data of arm5_pin.panel) and their content types.
ASSETS = {"panel.js": "text/javascript", "link.js": "text/javascript", "panel.css": "text/css"}
SECURITY_HEADERS = {
    "Cache-Control": "no-store",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Content-Security-Policy": "frame-ancestors 'none'",
}


def meshcat_js() -> Path:
    """meshcat's own bundled viewer (three.js and msgpack included), from the meshcat package."""
    import meshcat

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise PanelError(f"meshcat's viewer bundle is missing at {path}")
    return path


class Guard:
    """ASGI middleware: token, ``Host`` and ``Origin`` checks on every request and websocket."""

    def __init__(self, app: Any, token: str, port: int) -> None:
        self.app = app
        self.token = token
        self.hosts = {f"{HOST}:{port}", f"localhost:{port}"}
        self.origins = {f"http://{h}" for h in self.hosts}
        self.refused = 0

    def reason(self, scope: dict[str, Any]) -> str | None:
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        if headers.get("host") not in self.hosts:
            return f"Host {headers.get('host')!r} is not this server"
        origin = headers.get("origin")
        if origin is not None and origin not in self.origins:
            return f"Origin {origin!r} is not this server"
        query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        token = (query.get("token") or [""])[0]
        if not hmac.compare_digest(token.encode(), self.token.encode()):
            return "missing or wrong token"
        return None

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] in ("http", "websocket"):
            why = self.reason(scope)
            if why is not None:
                self.refused += 1
                log.warning("refused %s %s: %s", scope["type"], scope.get("path"), why)
                if scope["type"] == "websocket":
                    await send({"type": "websocket.close", "code": 1008})  # before accept: HTTP 403
                    return
                response = PlainTextResponse(f"403 Forbidden: {why}\n", status_code=403, headers=SECURITY_HEADERS)
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)


class EStopListener:
    """The E-STOP socket: a websocket server of its own on ``127.0.0.1``, in a process of its own
    (:mod:`arm5_pin.panel.estop_process`) that writes the ESTOP frame to the serial port itself.

    Nothing of the panel's process (the web stack parsing a large read of the page's socket, the
    control loop, a collision check, the interpreter lock they share) runs in that process, so an
    E-STOP taken off this socket is on the port as soon as that process gets a core. The process
    inherits the listening socket (bound here, to 127.0.0.1), a duplicate of the port's
    descriptor and the bridge's shared seq (``estop_line``: :meth:`ServoBridge.estop_line
    <arm5_pin.hardware.bridge.ServoBridge.estop_line>`; without one, ``on_estop`` writes the
    frame), and a shared counter of the E-STOPs it took; it runs in a session of its own (the
    scheduler's autogroups then give it a share of its own). Then it tells this process, whose
    thread (``arm5-panel-estop-socket``) calls ``on_estop``; :meth:`pending` says whether an
    E-STOP was taken that ``on_estop`` has not been called for yet.

    The same checks as :class:`Guard`: the ``token`` query parameter, a ``Host`` naming this
    listener, and an ``Origin``, where one is sent, of the panel's page (``origins``). Messages
    are at most :data:`ESTOP_MAX_BYTES`; anything but an ``estop`` is ignored. The process ends
    with :meth:`stop`, and by itself when this process ends (its stdin closes).

    Args:
        token: The panel's token.
        origins: The Origins allowed (the panel's own page).
        on_estop: Called in this listener's thread with the message (``type`` and ``client``),
            the ``perf_counter`` time it was taken off the socket and the one its frame was
            written at (s; None: it was not).
        port: TCP port on 127.0.0.1 (0: a free one).
        estop_line: Gives the bridge's :class:`~arm5_pin.hardware.bridge.EStopLine` when the
            process starts (None, or a callable that returns None: ``on_estop`` writes the frame).

    Raises:
        OSError: The port cannot be bound on 127.0.0.1.
    """

    def __init__(
        self,
        token: str,
        origins: set[str],
        on_estop: Callable[[dict[str, Any], float, float | None], None],
        port: int = 0,
        estop_line: Callable[[], Any] | None = None,
    ) -> None:
        self.token = token
        self.origins = set(origins)
        self.on_estop = on_estop
        self.estop_line = estop_line
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((HOST, int(port)))
        self.port: int = self._sock.getsockname()[1]
        self.hosts = {f"{HOST}:{self.port}", f"localhost:{self.port}"}
        #: Handshakes refused (a wrong token, Host, Origin or path).
        self.refused = 0
        #: E-STOPs heard of (``on_estop`` called).
        self.heard = 0
        #: The E-STOP process's reports of the last E-STOPs (see :mod:`~arm5_pin.panel.estop_process`):
        #: ``received``, ``write``, ``written`` (perf_counter s), ``tries`` (writes it took).
        self.reports: list[dict[str, Any]] = []
        #: The E-STOP process's id (None before :meth:`start` and after :meth:`stop`).
        self.pid: int | None = None
        #: Whether that process writes the ESTOP frame itself (it has the port's line).
        self.writes_frame = False
        self._proc: subprocess.Popen[bytes] | None = None
        self._thread: threading.Thread | None = None
        self._count_file: Any = None
        self._count: mmap.mmap | None = None

    def pending(self) -> bool:
        """Whether the E-STOP process took an E-STOP that ``on_estop`` was not called for yet."""
        count = self._count
        return count is not None and struct.unpack_from("<Q", count, 0)[0] > self.heard

    def start(self, timeout: float = 60.0) -> None:
        """Start the E-STOP process and the thread that hears from it; return once it serves.

        Raises:
            PanelError: The process did not start serving within ``timeout`` s.
        """
        self._count_file = tempfile.TemporaryFile(prefix="arm5-estops-")
        self._count_file.write(bytes(8))
        self._count_file.flush()
        self._count = mmap.mmap(self._count_file.fileno(), 8)
        line = None
        if self.estop_line is not None:
            try:
                line = self.estop_line()
            except Arm5Error as exc:
                log.warning("the E-STOP process cannot write to the port (%s): the panel writes the frame", exc)
        config: dict[str, Any] = {
            "token": self.token,
            "hosts": sorted(self.hosts),
            "origins": sorted(self.origins),
            "max_bytes": ESTOP_MAX_BYTES,
            "listen_fd": self._sock.fileno(),
            "count_fd": self._count_file.fileno(),
        }
        fds = [self._sock.fileno(), self._count_file.fileno()]
        if line is not None:
            config.update(port_fd=line.fd, seq_fd=line.seq_fd, frames=[f.hex() for f in line.frames])
            fds += [line.fd, line.seq_fd]
        script = Path(__file__).with_name("estop_process.py")
        self._proc = subprocess.Popen(
            [sys.executable, "-P", str(script)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            pass_fds=fds,
            close_fds=True,
            start_new_session=True,  # its own session: a group of its own for the scheduler (autogroup)
        )
        self.pid = self._proc.pid
        assert self._proc.stdin is not None and self._proc.stdout is not None
        ready = threading.Event()
        failed: list[str] = []
        self._thread = threading.Thread(
            target=self._hear, args=(self._proc.stdout, ready, failed), name="arm5-panel-estop-socket", daemon=True
        )
        self._thread.start()
        self._proc.stdin.write(json.dumps(config).encode() + b"\n")  # the token: never in argv
        self._proc.stdin.flush()
        if not ready.wait(timeout) or failed:
            self.stop()
            raise PanelError(f"the E-STOP socket did not start: {failed[0] if failed else 'timeout'}")
        self.writes_frame = line is not None

    def _hear(self, out: Any, ready: threading.Event, failed: list[str]) -> None:
        """What the E-STOP process says, line by line, until it ends (this listener's thread)."""
        for raw in out:
            try:
                said = json.loads(raw)
            except ValueError:
                said = None
            if not isinstance(said, dict):
                log.warning("E-STOP process: %s", raw.decode(errors="replace").rstrip())
                continue
            if "estop" in said:
                self.reports.append(said)
                del self.reports[:-20]
                if said.get("error"):
                    log.error("E-STOP process: the frame was not written: %s", said["error"])
                try:
                    self.on_estop(said["estop"], said["received"], said.get("written"))
                except Exception:  # noqa: BLE001 - the socket stays for the next E-STOP
                    log.exception("E-STOP socket: acting on an E-STOP failed")
                finally:
                    self.heard += 1
            elif "refused" in said:
                self.refused += 1
                log.warning("refused the E-STOP socket: %s", said["refused"])
            elif "ready" in said:
                ready.set()
            elif "failed" in said:
                failed.append(str(said["failed"]))
                ready.set()
        ready.set()
        if not failed and self._proc is not None and self._proc.poll() not in (None, 0):
            log.error("the E-STOP process ended (exit %s)", self._proc.returncode)

    def stop(self) -> None:
        """End the E-STOP process (its connections close), its thread, and close the socket."""
        proc, self._proc = self._proc, None
        if proc is not None:
            with contextlib.suppress(OSError):
                assert proc.stdin is not None
                proc.stdin.close()  # the process ends when its stdin closes
            try:
                proc.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10.0)
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            if self._thread.is_alive():
                raise PanelError("the E-STOP socket's thread did not end")
            self._thread = None
        if proc is not None and proc.stdout is not None:
            proc.stdout.close()
        self.pid = None
        self.writes_frame = False
        with contextlib.suppress(OSError):
            self._sock.close()
        if self._count is not None:
            self._count.close()
            self._count_file.close()
            self._count = self._count_file = None


class _RedactToken(logging.Filter):
    """Replaces the panel's token in every record of the loggers it is attached to."""

    def __init__(self, token: str) -> None:
        super().__init__()
        self.token = token

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        if self.token in text:
            record.msg = text.replace(self.token, "<token>")
            record.args = None
        return True


#: Loggers of the web stack (uvicorn names the request path with its query, which holds the token).
WEB_LOGGERS = ("uvicorn", "uvicorn.error", "uvicorn.access", "uvicorn.asgi", "websockets", "websockets.server")


class _Client:
    ids = itertools.count(1)

    def __init__(self, ws: WebSocket) -> None:
        self.id = next(self.ids)
        self.ws = ws
        self.send_lock = asyncio.Lock()
        #: Messages waiting for the worker: ``[epoch, text, parsed or None]``.
        self.queue: collections.deque[list[Any]] = collections.deque()
        self.ready = asyncio.Event()
        self.worker: asyncio.Task[None] | None = None
        #: monotonic time until which the queue holds (an E-STOP came on /estop), 0: none.
        self.hold_until = 0.0
        self.last_estop = -math.inf  # monotonic time of its last E-STOP on this socket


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


class PanelServer:
    """The panel on ``http://127.0.0.1:PORT/?token=...``.

    Args:
        controller: The :class:`PanelController` to drive (started by :meth:`start`).
        port: TCP port on 127.0.0.1 (0: a free one).
        scene: Optional :class:`arm5_pin.collision.Scene` whose objects are drawn (the
            controller's checker is what checks the motions against it).
        programs_dir: Optional folder of program files (``*.toml``,
            :mod:`arm5_pin.hardware.program`): they are loaded at the start, and the page's
            *Save* writes ``<name>.toml`` there (the page never names a path).
        token: The access token (default: 32 random bytes, URL-safe).
        estop_port: TCP port on 127.0.0.1 of the E-STOP socket (:class:`EStopListener`; 0: a
            free one). The page learns it from the page the server serves.
        state_rate_hz: How often the pages get the state and the scene.

    Raises:
        OSError: The port cannot be bound on 127.0.0.1.
    """

    def __init__(
        self,
        controller: PanelController,
        *,
        port: int = 0,
        scene: Any = None,
        programs_dir: str | Path | None = None,
        token: str | None = None,
        state_rate_hz: float = 20.0,
        estop_port: int = 0,
    ) -> None:
        self.controller = controller
        self.token = token or secrets.token_urlsafe(32)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((HOST, int(port)))
        self.port: int = self._sock.getsockname()[1]
        self.url = f"http://{HOST}:{self.port}/?token={self.token}"
        self.scene = PanelScene(Arm(controller.params), scene)
        self.programs_dir = None if programs_dir is None else Path(programs_dir)
        if self.programs_dir is not None:
            if not self.programs_dir.is_dir():
                raise PanelInputError("programs_dir", f"no folder at {str(self.programs_dir)!r}")
            for path in sorted(self.programs_dir.glob("*.toml")):
                controller.load_program(path)
        self.period = 1.0 / state_rate_hz
        self.clients: dict[int, _Client] = {}
        self.controlling: int | None = None
        #: perf_counter time at which the last message from a page arrived.
        self.last_receipt = 0.0
        #: Messages from the pages: received (off the sockets), run, skipped (a newer message
        #: of the same slider was queued), dropped (queued before an E-STOP), refused (an
        #: error reply).
        self.counts = dict.fromkeys(("received", "run", "skipped", "dropped", "refused"), 0)
        #: The last E-STOP as the server saw it: ``received`` (perf_counter s, the message
        #: taken off the socket), ``written`` (its first ESTOP frame on the port), the socket it
        #: came on (``channel``), who wrote that frame (``writer``: ``estop process`` or
        #: ``panel``), the panel's thread that acted on it (``thread``), and the ``counts`` and
        #: queued messages at that moment.
        self.last_estop: dict[str, Any] = {}
        #: The last E-STOPs (as :attr:`last_estop`), ``channel``: ``/estop`` or ``/ws``.
        self.estops: list[dict[str, Any]] = []
        #: Bumped by every E-STOP: a queued message of an older epoch is dropped.
        self._epoch = 0
        self._commands = ThreadPoolExecutor(1, thread_name_prefix="arm5-panel-commands")
        self._estops = ThreadPoolExecutor(1, thread_name_prefix="arm5-panel-estop")
        self._frames = ThreadPoolExecutor(1, thread_name_prefix="arm5-panel-frames")
        self._redact = _RedactToken(self.token)
        self._confirming: Any = None  # the last E-STOP's confirmation (a Future of the E-STOP thread)
        self._broadcaster: asyncio.Task[None] | None = None
        self._page = resources.files("arm5_pin.panel").joinpath("static/index.html").read_text("utf-8")
        self._assets = {
            name: resources.files("arm5_pin.panel").joinpath(f"static/{name}").read_bytes() for name in ASSETS
        }
        self._meshcat = meshcat_js().read_bytes()
        app = Starlette(
            routes=[
                Route("/", self._index),
                Route("/static/{name}", self._static),
                WebSocketRoute("/ws", self._websocket),
            ]
        )
        self.guard = Guard(app, self.token, self.port)
        #: The E-STOP socket (its own thread and event loop), for the panel's page only.
        line = getattr(controller.bridge, "estop_line", None)  # a driver that offers the port's line
        self.estop_socket = EStopListener(
            self.token, self.guard.origins, self._estop_from_socket, estop_port, estop_line=line
        )
        self.estop_port: int = self.estop_socket.port
        #: The E-STOP socket's websocket URL (the token included).
        self.estop_url = f"ws://{HOST}:{self.estop_port}/estop?token={self.token}"
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None
        self.loop: asyncio.AbstractEventLoop | None = None

    # -- http ------------------------------------------------------------------------------
    async def _index(self, request: Request) -> Response:
        html = self._page.replace("{{TOKEN}}", self.token).replace("{{ESTOP_PORT}}", str(self.estop_port))
        return Response(html, media_type="text/html", headers=SECURITY_HEADERS)

    async def _static(self, request: Request) -> Response:
        name = request.path_params["name"]
        if name == "meshcat.js":
            return Response(self._meshcat, media_type="text/javascript", headers=SECURITY_HEADERS)
        if name not in ASSETS:
            return PlainTextResponse("404 Not Found\n", status_code=404, headers=SECURITY_HEADERS)
        return Response(self._assets[name], media_type=ASSETS[name], headers=SECURITY_HEADERS)

    # -- websocket -------------------------------------------------------------------------
    async def _send(self, client: _Client, data: str | bytes) -> None:
        async with client.send_lock:
            if isinstance(data, bytes):
                await asyncio.wait_for(client.ws.send_bytes(data), 2.0)
            else:
                await asyncio.wait_for(client.ws.send_text(data), 2.0)

    async def _websocket(self, ws: WebSocket) -> None:
        await ws.accept()
        client = _Client(ws)
        self.clients[client.id] = client
        if self.controlling is None:
            self.controlling = client.id
            self.controller.heartbeat()
        if self._broadcaster is None:
            self._broadcaster = asyncio.create_task(self._broadcast())
        client.worker = asyncio.create_task(self._work(client))
        try:
            while True:  # the reader: nothing here waits for a command, a check or a send
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    break
                self._receive(client, message.get("text", message.get("bytes")))
        except (TimeoutError, WebSocketDisconnect, RuntimeError):
            pass
        finally:
            client.worker.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await client.worker
            self.clients.pop(client.id, None)
            if self.controlling == client.id:
                self.controlling = None  # no page controls until one takes control
                self.controller.halt("the controlling page closed")

    def _receive(self, client: _Client, data: str | bytes | None) -> None:
        """One message off the socket (event loop): E-STOP and heartbeats now, the rest queued."""
        self.last_receipt = time.perf_counter()
        self.counts["received"] += 1
        if self.controlling == client.id:
            self.controller.heartbeat()  # every message of the controlling page shows it is alive
        msg = None
        if isinstance(data, str) and len(data) <= MAX_MESSAGE_CHARS and ("estop" in data or "heartbeat" in data):
            with contextlib.suppress(PanelInputError):
                msg = parse_message(data)
            kind = msg.get("type") if msg is not None else None
            if kind == "estop":
                self._estop()
                client.last_estop = time.monotonic()
                if client.hold_until:  # the E-STOP that came first on /estop: the queue goes on
                    client.hold_until = 0.0
                    client.ready.set()
                return
            if kind == "heartbeat":  # counted above for the controlling page, nothing to do for another
                return
        client.queue.append([self._epoch, data, msg])
        client.ready.set()

    def _estop_from_socket(self, msg: dict[str, Any], received: float, written: float | None = None) -> None:
        """An E-STOP off the E-STOP socket (the listener's thread; ``written``: the E-STOP process
        wrote the frame then): the controller's E-STOP, then the page's queue holds until the
        same E-STOP arrives in order on the page's own socket."""
        page = msg.get("client")
        client = self.clients.get(page) if type(page) is int else None
        self._estop(received, write_only=True, channel="/estop", hold=client, written=written)
        if client is not None and client.hold_until and self.loop is not None:
            with contextlib.suppress(RuntimeError):  # a worker waiting for the queue sees the hold
                self.loop.call_soon_threadsafe(client.ready.set)

    def _estop(
        self,
        received: float | None = None,
        write_only: bool = False,
        channel: str = "/ws",
        hold: _Client | None = None,
        written: float | None = None,
    ) -> None:
        """The E-STOP path (any thread): the frame is written before anything else happens.
        ``received``: when the message was taken off its socket (perf_counter s, default now).
        ``write_only``: the frame and its confirmation, the queues stay (the E-STOP socket's).
        ``hold``: the page whose queue then holds for the same E-STOP on its own socket (unless
        that one came already). ``written``: the E-STOP process wrote a frame already then
        (perf_counter s); the controller's E-STOP follows it all the same."""
        t = time.perf_counter() if received is None else received
        own = self.controller.estop_now()
        writer = "panel" if written is None else "estop process"
        written = own if written is None else written
        if hold is not None and time.monotonic() - hold.last_estop > ESTOP_HOLD_S:
            hold.hold_until = time.monotonic() + ESTOP_HOLD_S  # until the same E-STOP arrives in order
        if not write_only:
            self._epoch += 1  # whatever was queued before it is dropped, not run
        self.last_estop = {
            "received": t,
            "written": written,
            "channel": channel,
            "thread": threading.current_thread().name,
            "writer": writer,
            "counts": dict(self.counts),
            "queued": sum(len(c.queue) for c in list(self.clients.values())),
        }
        self.estops.append(self.last_estop)
        del self.estops[:-20]
        with contextlib.suppress(RuntimeError):  # the server is stopping: no confirmation
            self._confirming = self._estops.submit(self._estop_confirm)

    def _estop_confirm(self) -> None:
        try:
            self.controller.estop_confirm()
        except Exception:  # noqa: BLE001 - the frame went out; the state shows what the board says
            log.exception("E-STOP: confirming the board's state failed")

    async def _work(self, client: _Client) -> None:
        """The page's queue, in order: each command runs in the command thread."""
        loop = asyncio.get_running_loop()
        try:
            await self._send(
                client,
                json.dumps(
                    {
                        "type": "hello",
                        "client": client.id,
                        "joints": self.controller.joints_info(),
                        "rate_hz": self.controller.rate_hz,
                        "heartbeat_timeout": self.controller.heartbeat_timeout,
                        "page_timeout": self.controller.page_timeout,
                        "estop_port": self.estop_port,
                    }
                ),
            )
            for packed in self.scene.recorder.snapshot():
                await self._send(client, packed)
            await self._send(client, self._state_json(client))
            dropped = 0
            while True:
                if not client.queue:
                    if dropped:  # (a message may arrive meanwhile: look at the queue again after it)
                        n, dropped = dropped, 0
                        await self._reply_error(client, f"E-STOP: {n} message(s) sent before it were not run")
                        continue
                    client.ready.clear()  # nothing awaited between the look at the queue and the wait
                    await client.ready.wait()
                    continue
                if self.estop_socket.pending():  # the E-STOP process took one: act on it first
                    await asyncio.sleep(0.001)
                    continue
                if client.hold_until:  # an E-STOP came on /estop: wait for it on this socket
                    wait = client.hold_until - time.monotonic()
                    if wait > 0:
                        client.ready.clear()
                        with contextlib.suppress(TimeoutError):
                            await asyncio.wait_for(client.ready.wait(), wait)
                        continue
                    client.hold_until = 0.0  # it did not come: drop what is queued
                    self._epoch += 1
                item = client.queue.popleft()
                if client.hold_until:  # set meanwhile by the E-STOP socket's thread: not run now
                    client.queue.appendleft(item)
                    continue
                epoch, data, msg = item
                if epoch != self._epoch:
                    self.counts["dropped"] += 1
                    dropped += 1
                    continue
                try:
                    msg = msg if msg is not None else parse_message(data)
                    if self._superseded(msg, client.queue):
                        self.counts["skipped"] += 1
                        continue
                    if msg["type"] == "estop":  # spelt so that the reader did not see it (\u escapes):
                        self.controller.estop_now()  # what was before it is done, what is after it stays
                        self._confirming = self._estops.submit(self._estop_confirm)
                        continue
                    reply = await loop.run_in_executor(self._commands, self._execute, client.id, msg)
                    self.counts["run"] += 1
                except (Arm5Error, ValueError, KeyError, TypeError) as exc:
                    self.counts["refused"] += 1
                    await self._reply_error(client, exc)
                    continue
                except Exception as exc:  # noqa: BLE001 - one failed command must not end the page's queue
                    log.exception("panel: %s failed", msg.get("type") if isinstance(msg, dict) else "a message")
                    self.counts["refused"] += 1
                    await self._reply_error(client, f"internal error: {type(exc).__name__}: {exc}")
                    continue
                if reply is not None:
                    await self._send(client, json.dumps(reply))
        except (TimeoutError, WebSocketDisconnect, RuntimeError):
            with contextlib.suppress(Exception):
                await client.ws.close(1011)

    async def _reply_error(self, client: _Client, exc: Exception | str) -> None:
        reply: dict[str, Any] = {"type": "error", "message": str(exc)}
        field = getattr(exc, "field", None)
        if field is not None:
            reply["field"] = field
        with contextlib.suppress(Exception):
            await self._send(client, json.dumps(reply))

    def _superseded(self, msg: dict[str, Any], queue: collections.deque[list[Any]]) -> bool:
        """Whether the next queued message is a newer value of the same slider."""
        kind = msg["type"]
        if kind not in SUPERSEDED or not queue or queue[0][0] != self._epoch:
            return False
        nxt = queue[0]
        if nxt[2] is None:
            try:
                nxt[2] = parse_message(nxt[1])
            except PanelInputError:
                return False
        key = SUPERSEDED[kind]
        same = nxt[2]["type"] == kind and (key is None or (key in msg and nxt[2].get(key) == msg[key]))
        return same and (key is None or type(msg[key]) is int)

    def _execute(self, client_id: int, msg: dict[str, Any]) -> dict[str, Any] | None:
        """Run one message of a page (command thread), after the last E-STOP's confirmation: its
        entry in :data:`COMMANDS`, if the page may send it."""
        confirming = self._confirming
        if confirming is not None:
            with contextlib.suppress(Exception):
                confirming.result(timeout=30.0)
        kind = msg["type"]
        command = COMMANDS.get(kind)
        if (command is None or command.control) and self.controlling != client_id:
            raise PanelError("this page is view-only: take control first")
        if command is None:
            raise PanelInputError("type", f"unknown message type {kind!r}")
        return command.run(self, client_id, msg)

    def _state_json(self, client: _Client, snap: dict[str, Any] | None = None) -> str:
        snap = dict(snap or self.controller.snapshot())
        snap["type"] = "state"
        snap["role"] = "control" if self.controlling == client.id else "view"
        snap["controlled"] = self.controlling is not None  # False: no page controls (take control)
        snap["clients"] = len(self.clients)
        return json.dumps(snap, allow_nan=False, default=lambda o: None if isinstance(o, float) else str(o))

    def _frame(self) -> tuple[list[bytes], dict[str, Any]]:
        """The scene's changes and the state (a thread: FK and the snapshot stay off the loop)."""
        return self.scene.update(self.controller.scene_view()), _finite(self.controller.snapshot())

    async def _broadcast(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            t0 = time.monotonic()
            try:
                packed, snap = await loop.run_in_executor(self._frames, self._frame)
                for client in list(self.clients.values()):
                    try:
                        for p in packed:
                            await self._send(client, p)
                        await self._send(client, self._state_json(client, snap))
                    except Exception:  # noqa: BLE001 - a page that went away is dropped by its handler
                        log.debug("could not update client %d", client.id)
            except Exception:  # noqa: BLE001 - keep broadcasting
                log.exception("panel broadcast failed")
            await asyncio.sleep(max(0.0, self.period - (time.monotonic() - t0)))

    # -- life cycle ------------------------------------------------------------------------
    def start(self) -> str:
        """Start the controller and serve in a background thread; returns the URL."""
        self.controller.start()
        for name in (*WEB_LOGGERS, __name__, "arm5_pin.panel.controller"):
            logging.getLogger(name).addFilter(self._redact)  # the token never reaches a log
        self.estop_socket.start()
        config = uvicorn.Config(
            self.guard,
            log_level="warning",
            log_config=None,  # the caller's logging, not uvicorn's own set-up
            ws="websockets-sansio",
            ws_max_size=WS_MAX_BYTES,
            lifespan="off",
            access_log=False,
        )
        self._server = uvicorn.Server(config)
        started = threading.Event()

        def run() -> None:
            loop = asyncio.new_event_loop()
            self.loop = loop
            asyncio.set_event_loop(loop)
            loop.call_soon(started.set)
            try:
                loop.run_until_complete(self._server.serve(sockets=[self._sock]))
                if self._broadcaster is not None:
                    self._broadcaster.cancel()
                    with contextlib.suppress(asyncio.CancelledError):
                        loop.run_until_complete(self._broadcaster)
            finally:
                loop.close()

        self._thread = threading.Thread(target=run, name="arm5-panel-server", daemon=True)
        self._thread.start()
        started.wait(10.0)
        end = time.monotonic() + 10.0
        while not self._server.started and time.monotonic() < end and self._thread.is_alive():
            time.sleep(0.02)
        if not self._server.started:
            self.estop_socket.stop()
            raise PanelError("the panel's web server did not start")
        log.info("panel at http://%s:%d/ (the token is in the URL start() returns)", HOST, self.port)
        return self.url

    def wait(self, timeout: float | None = None) -> None:
        """Block until the server stops, or ``timeout`` seconds (None: until Ctrl-C)."""
        end = math.inf if timeout is None else time.monotonic() + timeout
        while self._thread is not None and self._thread.is_alive() and time.monotonic() < end:
            time.sleep(0.1)

    def stop(self) -> None:
        """Stop serving (pages are disconnected), then the controller (the board holds its pose).
        No thread of the server is left running."""
        self.estop_socket.stop()
        if self.loop is not None and self._broadcaster is not None and not self.loop.is_closed():
            with contextlib.suppress(RuntimeError):
                self.loop.call_soon_threadsafe(self._broadcaster.cancel)
        if self._server is not None:
            self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=10.0)
            self._thread = None
        with contextlib.suppress(OSError):
            self._sock.close()
        for pool in (self._commands, self._estops, self._frames):
            pool.shutdown(wait=True, cancel_futures=True)
        self.controller.close()
        for name in (*WEB_LOGGERS, __name__, "arm5_pin.panel.controller"):
            logging.getLogger(name).removeFilter(self._redact)

    def __enter__(self) -> PanelServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _finite(obj: Any) -> Any:
    """NaN and infinities -> None, recursively (JSON has neither)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj
