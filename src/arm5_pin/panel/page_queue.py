"""Each page's messages, in order: the reader that takes them off the socket, the queue, and the
worker that runs them.

:class:`PageQueue` is the part of :class:`~arm5_pin.panel.server.PanelServer` behind every
page's websocket. The reader (:meth:`PageQueue._receive`, on the event loop) acts on an
``estop`` at once and counts a heartbeat, and queues everything else with the E-STOP epoch it
came in; the worker (:meth:`PageQueue._work`) takes the queue in order, drops what an E-STOP
came after, holds while an E-STOP of the E-STOP socket waits for its twin on this socket, skips
a slider value a newer one replaces (:data:`SUPERSEDED`), and runs each message's entry in the
command table (:data:`~arm5_pin.panel.page_commands.COMMANDS`) in the panel's command thread
(:meth:`PageQueue._execute`), replying with what it returns or an error naming the field.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import itertools
import json
import logging
import math
import time
from typing import Any

from starlette.websockets import WebSocket, WebSocketDisconnect

from ..exceptions import Arm5Error
from .errors import PanelError, PanelInputError
from .page_commands import COMMANDS, MAX_MESSAGE_CHARS, parse_message

__all__ = ["SUPERSEDED", "PageQueue"]

log = logging.getLogger("arm5_pin.panel.server")  # the server's log

#: Slider messages a newer one of the same kind (and joint) replaces: only the newest is run.
SUPERSEDED = {"joint": "index", "joints": None, "speed": None}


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


class PageQueue:
    """The pages' queues of :class:`~arm5_pin.panel.server.PanelServer` (see the module
    docstring)."""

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
