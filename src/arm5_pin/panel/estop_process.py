"""The panel's E-STOP socket as a process of its own, which writes the ESTOP frame itself.

Run by :class:`arm5_pin.panel.server.EStopListener` as a script (``python -P estop_process.py``):
it imports nothing of ``arm5_pin`` (nor numpy, Pinocchio), only the standard library and
``websockets``, so it starts in a fraction of a second and shares nothing with the panel's
process but the file descriptors it inherits:

* the listening socket, bound to 127.0.0.1 by the panel;
* a duplicate of the serial port's descriptor, and a shared byte in which the bridge keeps the
  seq to write the ESTOP frame with (:meth:`arm5_pin.hardware.bridge.ServoBridge.estop_line`);
  without them, the panel writes the frame;
* a shared counter of the E-STOPs it has taken (8 bytes, little-endian), which the panel
  compares with the ones it has heard of, so that no queued command of a page starts in between.

Its first line on stdin is its configuration (JSON: the token, the Host and Origin values
allowed, the descriptors, the 256 ESTOP frames as hex); stdin then stays open, and the process
ends when it closes (the panel stopped, or died). It answers on stdout, one JSON object a line:
``{"ready": true}`` once it serves, ``{"estop": MSG, "received": T, "write": T, "written": T,
"tries": N}`` for every E-STOP (``perf_counter`` times, s: the message taken off the socket, the
write begun, the frame written, or ``written: null`` and ``error`` when it could not be written;
the writes it took), ``{"refused": WHY}`` for every
refused handshake, and ``{"failed": WHY}`` when it cannot serve. The token never appears in
its arguments (they show in the process list) nor in what it writes.

An E-STOP on the socket is acted on here, in this order: the frame is written (one ``write``
of ``0x00`` + the frame, so that a frame of the bridge's that a partial write left unfinished
is ended, not merged with it), the counter is incremented, then the panel is told. Messages
are at most the configured size (a larger one closes that connection, code 1009); anything
but a JSON object with ``"type": "estop"`` is ignored.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import hmac
import json
import mmap
import os
import select
import socket
import struct
import sys
import time
from http import HTTPStatus
from typing import Any
from urllib.parse import parse_qs

from websockets.asyncio.server import serve
from websockets.exceptions import ConnectionClosed

#: How long a write of the ESTOP frame waits for room in the port's output buffer (s).
WRITE_WAIT_S = 0.5


class EStopProcess:
    """The E-STOP socket's server (this process's one event loop)."""

    def __init__(self, config: dict[str, Any], out: Any) -> None:
        self.token: str = config["token"]
        self.hosts: set[str] = set(config["hosts"])
        self.origins: set[str] = set(config["origins"])
        self.max_bytes: int = int(config["max_bytes"])
        self.sock = socket.socket(fileno=int(config["listen_fd"]))
        self.port_fd: int | None = config.get("port_fd")
        self.frames = [bytes.fromhex(f) for f in config.get("frames", [])]
        seq_fd = config.get("seq_fd")
        self.seq = None if seq_fd is None else mmap.mmap(int(seq_fd), 1, access=mmap.ACCESS_READ)
        self.count = mmap.mmap(int(config["count_fd"]), 8)
        self.out = out

    def tell(self, obj: dict[str, Any]) -> None:
        self.out.write(json.dumps(obj) + "\n")
        self.out.flush()

    def reason(self, request: Any) -> str | None:
        """Why a handshake is refused (None: it is not); the panel's checks."""
        hosts = request.headers.get_all("Host")
        if len(hosts) != 1 or hosts[0] not in self.hosts:
            return f"Host {', '.join(hosts)!r} is not this server"
        origins = request.headers.get_all("Origin")
        if len(origins) > 1 or (origins and origins[0] not in self.origins):
            return f"Origin {', '.join(origins)!r} is not this server"
        path, _, query = request.path.partition("?")
        if path != "/estop":
            return f"no websocket at {path!r}"
        token = (parse_qs(query).get("token") or [""])[0]
        if not hmac.compare_digest(token.encode(), self.token.encode()):
            return "missing or wrong token"
        return None

    def check(self, connection: Any, request: Any) -> Any:
        why = self.reason(request)
        if why is None:
            return None
        self.tell({"refused": why})
        return connection.respond(HTTPStatus.FORBIDDEN, f"403 Forbidden: {why}\n")

    def write_frame(self) -> int:
        """The ESTOP frame with the bridge's shared seq, in one write (the port is non-blocking:
        wait for room, at most :data:`WRITE_WAIT_S`); the number of writes it took."""
        assert self.port_fd is not None and self.seq is not None
        data = self.frames[self.seq[0]]
        end = time.monotonic() + WRITE_WAIT_S
        tries = 0
        while data:
            tries += 1
            try:
                data = data[os.write(self.port_fd, data) :]
            except BlockingIOError:
                left = end - time.monotonic()
                if left <= 0:
                    raise OSError(errno.EAGAIN, "the port's output buffer stayed full") from None
                select.select([], [self.port_fd], [], left)
        return tries

    async def handle(self, connection: Any) -> None:
        with contextlib.suppress(ConnectionClosed):
            async for data in connection:
                t = time.perf_counter()
                if not isinstance(data, str) or "estop" not in data:
                    continue
                try:
                    msg = json.loads(data)
                except (ValueError, RecursionError):
                    continue
                if not isinstance(msg, dict) or msg.get("type") != "estop":
                    continue
                written, error, tries = None, None, 0
                t_write = time.perf_counter()
                if self.port_fd is not None:
                    try:
                        tries = self.write_frame()
                        written = time.perf_counter()
                    except OSError as exc:
                        error = f"{type(exc).__name__}: {exc}"
                n = struct.unpack_from("<Q", self.count, 0)[0]
                struct.pack_into("<Q", self.count, 0, n + 1)
                client = msg.get("client")
                tell = {"estop": {"type": "estop", "client": client if type(client) is int else None}}
                times = {"received": t, "write": t_write, "written": written, "tries": tries}
                self.tell({**tell, **times, "error": error})

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        done = asyncio.Event()

        def on_stdin() -> None:
            if not os.read(0, 4096):  # the panel closed it (or ended)
                loop.remove_reader(0)
                done.set()

        loop.add_reader(0, on_stdin)
        async with serve(
            self.handle,
            sock=self.sock,
            process_request=self.check,
            max_size=self.max_bytes,
            max_queue=4,
            server_header=None,
            close_timeout=1.0,
        ):
            self.tell({"ready": True})
            await done.wait()


def main() -> None:
    out = sys.stdout
    sys.stdout = sys.stderr  # nothing else may write to the panel's pipe
    line = b""
    while not line.endswith(b"\n"):  # unbuffered: what follows on stdin is for the event loop
        chunk = os.read(0, 65536)
        if not chunk:
            raise SystemExit(0)
        line += chunk
    try:
        process = EStopProcess(json.loads(line), out)
    except (ValueError, KeyError, TypeError, OSError) as exc:
        out.write(json.dumps({"failed": f"{type(exc).__name__}: {exc}"}) + "\n")
        out.flush()
        raise SystemExit(2) from None
    try:
        asyncio.run(process.run())
    except OSError as exc:
        process.tell({"failed": f"{type(exc).__name__}: {exc}"})
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
