"""Start and stop the 127.0.0.1-only meshcat server (:mod:`arm5_pin.viz.server`).

:class:`MeshcatServer` runs the server as a child process whose standard input is a pipe
from this process: closing the pipe (:meth:`MeshcatServer.close`, garbage collection, normal
exit, or this process dying) makes the server stop, so no server outlives its owner.
"""

from __future__ import annotations

import atexit
import logging
import queue
import subprocess
import sys
import tempfile
import threading
import weakref
from pathlib import Path
from urllib.parse import urlparse

from .errors import PortInUseError, ServerError, ViewerInputError

log = logging.getLogger(__name__)

_SERVER_SCRIPT = Path(__file__).with_name("server.py")
_EXIT_PORT_IN_USE = 3
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")


def check_loopback_url(url: str, field: str = "zmq_url") -> str:
    """``url`` unchanged if it is ``tcp://`` to a loopback address, else :class:`ViewerInputError`.

    The viewer only talks to servers on this machine.
    """
    parsed = urlparse(url)
    if parsed.scheme != "tcp" or parsed.hostname not in LOOPBACK_HOSTS or parsed.port is None:
        raise ViewerInputError(field, f"expected tcp://127.0.0.1:PORT (a server on this machine), got {url!r}")
    return url


def _stop(proc: subprocess.Popen, timeout: float = 5.0) -> None:
    if proc.poll() is not None:
        return
    try:
        if proc.stdin is not None:
            proc.stdin.close()
    except OSError:
        pass
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=timeout)


class MeshcatServer:
    """A meshcat server on 127.0.0.1, in a child process.

    Args:
        port: Web port; ``None`` picks the first free port from 7000. A given port that is
            taken raises :class:`PortInUseError`.
        timeout: Seconds to wait for the server to report its URLs.

    Attributes:
        zmq_url: ``tcp://127.0.0.1:<port>`` for :class:`meshcat.Visualizer`.
        web_url: ``http://127.0.0.1:<port>/static/`` to open in a browser.
        pid: Process id of the server.
    """

    def __init__(self, port: int | None = None, timeout: float = 20.0) -> None:
        if port is not None and (not isinstance(port, int) or not 1 <= port <= 65535):
            raise ViewerInputError("port", f"expected an integer in 1..65535, got {port!r}")
        args = [sys.executable, "-u", str(_SERVER_SCRIPT)]
        if port is not None:
            args += ["--port", str(port)]
        self._stderr = tempfile.TemporaryFile()
        self._proc = subprocess.Popen(
            args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr, close_fds=True
        )
        self.pid: int = self._proc.pid
        self._finalizer = weakref.finalize(self, _stop, self._proc)
        atexit.register(self._finalizer)
        lines: queue.Queue[str | None] = queue.Queue()

        def reader() -> None:
            assert self._proc.stdout is not None
            try:
                for raw in self._proc.stdout:
                    lines.put(raw.decode("utf-8", "replace").strip())
            except (OSError, ValueError):  # the pipe was closed by close()
                pass
            lines.put(None)

        threading.Thread(target=reader, daemon=True).start()
        urls: dict[str, str] = {}
        while len(urls) < 2:
            try:
                line = lines.get(timeout=timeout)
            except queue.Empty:
                self.close()
                raise ServerError(f"the meshcat server did not start within {timeout:g} s") from None
            if line is None:
                code = self._proc.wait()
                self.close()
                if code == _EXIT_PORT_IN_USE:
                    raise PortInUseError(int(port or 0))
                raise ServerError(f"the meshcat server exited with code {code}: {self._stderr_tail()}")
            key, sep, value = line.partition("=")
            if sep and key in ("zmq_url", "web_url"):
                urls[key] = value
        self.zmq_url: str = urls["zmq_url"]
        self.web_url: str = urls["web_url"]
        log.info("meshcat server (pid %d) at %s", self.pid, self.web_url)

    def _stderr_tail(self, n: int = 2000) -> str:
        try:
            self._stderr.seek(0)
            text = self._stderr.read().decode("utf-8", "replace").strip()
        except (OSError, ValueError):
            return ""
        return text[-n:] or "(no output)"

    @property
    def running(self) -> bool:
        """Whether the server process is alive."""
        return self._proc.poll() is None

    def close(self) -> None:
        """Stop the server (closes its stdin, then kills it if it has not left within 5 s)."""
        self._finalizer()
        try:
            atexit.unregister(self._finalizer)
        except Exception:  # pragma: no cover - atexit.unregister does not raise in practice
            pass
        for stream in (self._proc.stdout,):
            if stream is not None:
                stream.close()
        self._stderr.close()

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "running" if self.running else "stopped"
        return f"MeshcatServer(pid={self.pid}, web_url={self.web_url!r}, {state})"
