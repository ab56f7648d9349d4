"""The panel's web server: one page, its websocket and an E-STOP socket, on 127.0.0.1 only.

Built on Starlette (routing, requests, websockets) served by uvicorn with the ``websockets``
protocol implementation: small, typed, well maintained libraries; no HTTP or websocket code
of our own. The server binds a socket on ``127.0.0.1`` itself and hands it to uvicorn, so that
it can never listen elsewhere.

Every request, the websocket included, passes :class:`~arm5_pin.panel.guard.Guard` first
(the token of this start, a ``Host`` naming this server, an ``Origin``, where one is sent, of
this server: :mod:`arm5_pin.panel.guard`).

One page controls at a time: a page that connects while no page controls gets control, the
others are view-only (their E-STOP works too) until they send ``take_control``. When the
controlling page closes its websocket, or stops sending heartbeats, the motion stops (see
:class:`~arm5_pin.panel.controller.PanelController`), and no page controls until one takes
control (or a new page connects): control never passes to another open page by itself.

Messages from the page are JSON objects with a ``type``; the server answers with JSON state
(``type: state``, about 20 per second) and the scene as binary meshcat commands.

Each page also opens a second websocket, the E-STOP socket
(:class:`~arm5_pin.panel.estop_socket.EStopListener`, :mod:`arm5_pin.panel.estop_socket`): a
server of its own on another port of ``127.0.0.1``, in a *process* of its own, on which nothing
but E-STOPs travel. An E-STOP on it names the page (``client``, from its hello): that page's
queue holds (nothing of it runs) until the same E-STOP arrives in order on the page's own socket,
which drops what was sent before it (or, should it not come within :data:`ESTOP_HOLD_S`, the
queue is dropped as it is).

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

A message is parsed and bounded by :func:`~arm5_pin.panel.page_commands.parse_message`; the
page's files are served from memory (:mod:`arm5_pin.panel.assets`).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import secrets
import socket
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import uvicorn
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import PlainTextResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..kinematics.model import Arm
from .assets import ASSETS, PageAssets, meshcat_js
from .controller import PanelController
from .errors import PanelError, PanelInputError
from .estop_socket import ESTOP_MAX_BYTES, EStopListener
from .guard import HOST, SECURITY_HEADERS, WEB_LOGGERS, Guard, RedactToken
from .page_commands import COMMANDS, MAX_DEPTH, MAX_MESSAGE_CHARS, PageCommand, Reply, parse_message
from .page_queue import SUPERSEDED, PageQueue, _Client
from .scene import PanelScene

#: What this module held before its parts had modules of their own, kept importable from here.
__all__ = [
    "ASSETS",
    "COMMANDS",
    "ESTOP_HOLD_S",
    "ESTOP_MAX_BYTES",
    "HOST",
    "MAX_DEPTH",
    "MAX_MESSAGE_CHARS",
    "SECURITY_HEADERS",
    "SUPERSEDED",
    "WEB_LOGGERS",
    "WS_MAX_BYTES",
    "EStopListener",
    "Guard",
    "PageCommand",
    "PanelServer",
    "Reply",
    "meshcat_js",
    "parse_message",
]

log = logging.getLogger(__name__)

#: Largest websocket message the protocol takes at all (bytes); a larger one closes the socket
#: (code 1009). Up to this size an oversize message is answered, not dropped.
WS_MAX_BYTES = 1 << 20
#: After an E-STOP on ``/estop``, the page's queue holds at most this long (s) for the same
#: E-STOP on its own socket; then what is queued is dropped.
ESTOP_HOLD_S = 2.0


class PanelServer(PageQueue):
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
        self._redact = RedactToken(self.token)
        self._confirming: Any = None  # the last E-STOP's confirmation (a Future of the E-STOP thread)
        self._broadcaster: asyncio.Task[None] | None = None
        self._assets = PageAssets()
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
        html = self._assets.index(self.token, self.estop_port)
        return Response(html, media_type="text/html", headers=SECURITY_HEADERS)

    async def _static(self, request: Request) -> Response:
        found = self._assets.file(request.path_params["name"])
        if found is None:
            return PlainTextResponse("404 Not Found\n", status_code=404, headers=SECURITY_HEADERS)
        data, media_type = found
        return Response(data, media_type=media_type, headers=SECURITY_HEADERS)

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
