"""The panel's web server: one page, one websocket, on 127.0.0.1 only.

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

One page controls at a time (the first one; another takes over with ``take_control``); the
others are view-only, though their E-STOP button works too. When the controlling page closes
its websocket, or stops sending heartbeats, the motion stops (see
:class:`~arm5_pin.panel.controller.PanelController`).

Messages from the page are JSON objects with a ``type``; the server answers with JSON state
(``type: state``, about 20 per second) and the scene as binary meshcat commands.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import itertools
import json
import logging
import math
import re
import secrets
import socket
import threading
import time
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
#: Names of programs the page may save (a file name in the program folder, nothing else).
PROGRAM_FILE = re.compile(r"[A-Za-z0-9_-]{1,40}")
#: Files of the page (package data of arm5_pin.panel) and their content types.
ASSETS = {"panel.js": "text/javascript", "panel.css": "text/css"}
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


class _Client:
    ids = itertools.count(1)

    def __init__(self, ws: WebSocket) -> None:
        self.id = next(self.ids)
        self.ws = ws
        self.send_lock = asyncio.Lock()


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
        self._server: uvicorn.Server | None = None
        self._thread: threading.Thread | None = None
        self.loop: asyncio.AbstractEventLoop | None = None

    # -- http ------------------------------------------------------------------------------
    async def _index(self, request: Request) -> Response:
        html = self._page.replace("{{TOKEN}}", self.token)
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
        try:
            await self._send(
                client,
                json.dumps(
                    {
                        "type": "hello",
                        "client": client.id,
                        "joints": self.controller.joints_info(),
                        "rate_hz": self.controller.rate_hz,
                    }
                ),
            )
            for packed in self.scene.recorder.snapshot():
                await self._send(client, packed)
            await self._send(client, self._state_json(client))
            while True:
                text = await ws.receive_text()
                await self._handle(client, text)
        except (TimeoutError, WebSocketDisconnect, RuntimeError):
            pass
        finally:
            self.clients.pop(client.id, None)
            if self.controlling == client.id:
                self.controlling = None
                self.controller.halt("the controlling page closed")

    async def _handle(self, client: _Client, text: str) -> None:
        self.last_receipt = time.perf_counter()
        try:
            msg = json.loads(text)
            if not isinstance(msg, dict) or not isinstance(msg.get("type"), str):
                raise PanelInputError("message", "expected a JSON object with a 'type'")
            kind = msg["type"]
            if kind == "estop":  # from every page, controlling or not; at once, in this thread
                self.controller.estop()
                return
            if kind == "take_control":
                if self.controlling != client.id:
                    self.controller.halt("another page took control")
                    self.controlling = client.id
                    self.controller.heartbeat()
                return
            if self.controlling != client.id:
                raise PanelError("this page is view-only: take control first")
            self.controller.heartbeat()
            if kind == "heartbeat":
                return
            reply = await self._command(kind, msg)
            if reply is not None:
                await self._send(client, json.dumps(reply))
        except (Arm5Error, ValueError, KeyError, TypeError) as exc:
            with contextlib.suppress(Exception):
                await self._send(client, json.dumps({"type": "error", "message": str(exc)}))

    async def _command(self, kind: str, msg: dict[str, Any]) -> dict[str, Any] | None:
        c = self.controller
        if kind == "enable":
            await asyncio.to_thread(c.enable)
        elif kind == "disable":
            await asyncio.to_thread(c.disable)
        elif kind == "stop":
            c.halt("stop button")
        elif kind == "speed":
            c.set_speed(msg["value"])
        elif kind == "joint":
            c.set_joint(msg["index"], msg["value"])
        elif kind == "joints":
            c.move_joints(msg["q"])
        elif kind == "jog":
            c.jog(
                msg["direction"],
                frame=msg.get("frame", "base"),
                mode=msg.get("mode", "hold"),
                step=msg.get("step", 0.005),
            )
        elif kind == "jog_release":
            c.jog_release()
        elif kind == "preview":
            prev = await asyncio.to_thread(c.preview_target, msg["position"], msg.get("approach"))
            return {"type": "preview", "duration": prev["duration"], "q": prev["q"]}
        elif kind == "run_preview":
            c.run_preview()
        elif kind == "teach":
            n = c.teach(msg["program"], msg.get("move", "joint"))
            return {"type": "taught", "program": msg["program"], "steps": n}
        elif kind == "save_program":
            if self.programs_dir is None:
                raise PanelError("no program folder: start the panel with --programs DIR")
            name = c._program_name(msg["name"])
            if not PROGRAM_FILE.fullmatch(name):
                raise PanelInputError("name", f"a file name is letters, digits, '-' and '_', got {name!r}")
            path = await asyncio.to_thread(c.save_program, name, self.programs_dir / f"{name}.toml")
            return {"type": "saved", "program": name, "file": path.name}
        elif kind == "run_program":
            await asyncio.to_thread(c.run_program, msg["name"], bool(msg.get("loop", False)))
        elif kind == "pause":
            c.pause()
        elif kind == "resume":
            await asyncio.to_thread(c.resume)
        else:
            raise PanelInputError("type", f"unknown message type {kind!r}")
        return None

    def _state_json(self, client: _Client, snap: dict[str, Any] | None = None) -> str:
        snap = dict(snap or self.controller.snapshot())
        snap["type"] = "state"
        snap["role"] = "control" if self.controlling == client.id else "view"
        snap["clients"] = len(self.clients)
        return json.dumps(snap, allow_nan=False, default=lambda o: None if isinstance(o, float) else str(o))

    async def _broadcast(self) -> None:
        while True:
            t0 = time.monotonic()
            try:
                packed = self.scene.update(self.controller.scene_view())
                snap = _finite(self.controller.snapshot())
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
        config = uvicorn.Config(
            self.guard, log_level="warning", ws="websockets-sansio", lifespan="off", access_log=False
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
            raise PanelError("the panel's web server did not start")
        log.info("panel at %s", self.url)
        return self.url

    def wait(self, timeout: float | None = None) -> None:
        """Block until the server stops, or ``timeout`` seconds (None: until Ctrl-C)."""
        end = math.inf if timeout is None else time.monotonic() + timeout
        while self._thread is not None and self._thread.is_alive() and time.monotonic() < end:
            time.sleep(0.1)

    def stop(self) -> None:
        """Stop serving (pages are disconnected), then the controller (the board holds its pose)."""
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
        self.controller.close()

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
