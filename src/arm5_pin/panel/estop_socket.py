"""The E-STOP socket: a websocket server of its own, in a process of its own, that takes nothing
but E-STOPs off the wire.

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
frame and takes no lock). No queued message of any page starts between the two (the server's
queues: :mod:`arm5_pin.panel.page_queue`).
"""

from __future__ import annotations

import contextlib
import json
import logging
import mmap
import socket
import struct
import subprocess
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..exceptions import Arm5Error
from .errors import PanelError
from .guard import HOST

__all__ = ["ESTOP_MAX_BYTES", "EStopListener"]

log = logging.getLogger("arm5_pin.panel.server")  # the server's log

#: Largest message the E-STOP socket takes (bytes); a larger one closes that socket (code 1009).
ESTOP_MAX_BYTES = 4096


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

    The same checks as :class:`~arm5_pin.panel.guard.Guard`: the ``token`` query parameter, a ``Host`` naming this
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
