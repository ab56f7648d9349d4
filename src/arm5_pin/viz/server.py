"""A meshcat server that listens on 127.0.0.1 only, run as a child process of the viewer.

meshcat's own server (``meshcat.servers.zmqserver``) binds its web server to every
interface. This module runs the same ZeroMQ <-> WebSocket bridge with the web server bound to
``127.0.0.1`` and the ZeroMQ socket on ``tcp://127.0.0.1``. It is started by
:class:`arm5_pin.viz.MeshcatServer` as ``python server.py [--port P]`` (it imports nothing
from arm5_pin, so it starts fast) and prints two lines on stdout::

    zmq_url=tcp://127.0.0.1:6000
    web_url=http://127.0.0.1:7000/static/

It stops by itself when its standard input closes, i.e. when the process that started it
closes the pipe or dies, so no server outlives its viewer.

Exit codes: 0 after stdin closed, 3 when the requested web port is already in use.
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import threading
import warnings

HOST = "127.0.0.1"
EXIT_PORT_IN_USE = 3


def _watch_stdin(stop) -> None:
    """Block until stdin reaches end of file (the parent closed it or died), then stop."""
    try:
        while sys.stdin.buffer.read(4096):
            pass
    except (OSError, ValueError):
        pass
    stop()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="meshcat server bound to 127.0.0.1")
    parser.add_argument("--port", type=int, default=None, help="web port (default: first free from 7000)")
    parser.add_argument("--zmq-port", type=int, default=None, help="ZeroMQ port (default: first free from 6000)")
    args = parser.parse_args(argv)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        import meshcat.servers.zmqserver as zmqserver

    class LocalBridge(zmqserver.ZMQWebSocketBridge):
        """The meshcat bridge with its tornado application bound to 127.0.0.1."""

        def make_app(self):
            app = super().make_app()
            listen = app.listen

            def listen_local(port, **kwargs):
                kwargs["address"] = HOST
                return listen(port, **kwargs)

            app.listen = listen_local
            return app

    zmq_url = None if args.zmq_port is None else f"tcp://{HOST}:{args.zmq_port}"
    try:
        bridge = LocalBridge(zmq_url=zmq_url, host=HOST, port=args.port)
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE or "in use" in str(exc).lower():
            print(f"error: port {args.port} on {HOST} is already in use", file=sys.stderr, flush=True)
            return EXIT_PORT_IN_USE
        raise

    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)

    def stop() -> None:
        bridge.ioloop.add_callback(bridge.ioloop.stop)
        # If the loop does not stop within 2 s, leave anyway.
        timer = threading.Timer(2.0, lambda: os._exit(0))
        timer.daemon = True
        timer.start()

    threading.Thread(target=_watch_stdin, args=(stop,), daemon=True).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
