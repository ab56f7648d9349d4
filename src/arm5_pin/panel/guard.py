"""The panel's door: every request checked before it reaches the page, and the token kept out of
the logs.

Every request, the websocket included, passes :class:`Guard` first, which answers 403 unless

* the ``token`` query parameter equals the random token of this start (``secrets``, compared
  in constant time): the URL the command prints is the only way in;
* the ``Host`` header names this server (``127.0.0.1:PORT`` or ``localhost:PORT``): a page of
  another site that rebinds its DNS name to 127.0.0.1 is refused;
* an ``Origin`` header, where the browser sends one, is this server's: another web page
  open in the same browser cannot drive the arm (browsers send ``Origin`` with every
  websocket handshake and every cross-site request).

:class:`RedactToken` replaces the token in every record of the loggers it is attached to (the
web stack's, :data:`WEB_LOGGERS`, and the panel's own), so that a request path with its query
never writes the token to a log.
"""

from __future__ import annotations

import hmac
import logging
from typing import Any
from urllib.parse import parse_qs

from starlette.responses import PlainTextResponse

__all__ = ["HOST", "SECURITY_HEADERS", "WEB_LOGGERS", "Guard", "RedactToken"]

log = logging.getLogger("arm5_pin.panel.server")  # the server's log

HOST = "127.0.0.1"
#: Headers of every answer: nothing cached, no referrer, never in a frame, no type sniffing.
SECURITY_HEADERS = {
    "Cache-Control": "no-store",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Content-Security-Policy": "frame-ancestors 'none'",
}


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


class RedactToken(logging.Filter):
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
