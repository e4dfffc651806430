"""What a browser may not do to the service: the ``Host`` and ``Origin`` checks (an ASGI middleware).

A page on any web site can make its visitor's browser send requests to the bench (on loopback too).
It cannot read the answers (same-origin policy), but a request can act. So, before any route runs:

* **Host** (DNS rebinding: a name of the attacker's that resolves to 127.0.0.1 makes its page
  same-origin with the service): the ``Host`` header must be an IP address, ``localhost``, the
  host the service was started on, or - beyond loopback - this machine's own name
  (``socket.gethostname()``, ``socket.getfqdn()``). Otherwise a 400 naming ``host`` (a WebSocket:
  closed with 1008 before it is accepted).
* **Origin** (cross-site requests): a request a browser marks as coming from another site
  (``Sec-Fetch-Site: cross-site`` or ``same-site``, other than following a link to a page) or whose
  ``Origin`` is not the service's own (``null`` included) is refused: a 403 naming ``origin``, a
  WebSocket closed with 1008. The live stream's handshake always carries ``Origin`` from a browser.
* **Content type** (the CSRF "simple request": a cross-site ``fetch`` or ``<form>`` may POST
  ``text/plain``, a form or multipart without asking first): a POST, PUT, PATCH or DELETE with one of
  those content types is a 415 naming ``content-type``; a body is JSON, and the e-stop needs none.

Clients that are not browsers (curl, httpx, scripts) send no ``Origin`` and no ``Sec-Fetch-*`` and
are not affected; the e-stop stays token-free for them and for the operator page.
"""

from __future__ import annotations

import ipaddress
import socket
from urllib.parse import urlsplit

from starlette.datastructures import Headers
from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Receive, Scope, Send
from starlette.websockets import WebSocketClose

from bench.service.config import ServiceConfig

UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
#: the content types a browser sends cross-site without a CORS preflight (Fetch standard, CORS-safelisted)
SIMPLE_CONTENT_TYPES = frozenset({"text/plain", "application/x-www-form-urlencoded", "multipart/form-data"})


def split_host(value: str) -> str:
    """The host of a ``Host`` header value (``[::1]:8000`` -> ``::1``, ``Bench.lab:80`` -> ``bench.lab``)."""
    value = value.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


def is_ip(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


def known_names(config: ServiceConfig) -> frozenset[str]:
    """The names (not addresses) a ``Host`` header may carry for this service."""
    names = {"localhost", config.host.lower()}
    if not config.loopback:
        names |= {socket.gethostname().lower(), socket.getfqdn().lower()}
    return frozenset(n for n in names if n and not is_ip(n))


class BrowserGuard:
    """The checks of the module docstring, in front of the whole app (HTTP and WebSocket)."""

    def __init__(self, app: ASGIApp, config: ServiceConfig) -> None:
        self.app = app
        self.names = known_names(config)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        refusal = self.refusal(scope, Headers(scope=scope))
        if refusal is None:
            await self.app(scope, receive, send)
            return
        status, detail, field = refusal
        if scope["type"] == "websocket":
            await WebSocketClose(code=1008, reason=detail[:120])(scope, receive, send)
            return
        await JSONResponse({"detail": detail, "field": field}, status_code=status)(scope, receive, send)

    def refusal(self, scope: Scope, headers: Headers) -> tuple[int, str, str] | None:
        """(status, one line, field) of why the request may not reach the app, or None."""
        host_header = headers.get("host")
        if host_header is not None:
            host = split_host(host_header)
            if not is_ip(host) and host not in self.names:
                return (
                    400,
                    f"Host {host_header!r} is not this service's (use its address or this machine's name)",
                    "host",
                )
        method = scope.get("method", "GET")
        site = headers.get("sec-fetch-site")
        navigating = method in ("GET", "HEAD") and headers.get("sec-fetch-mode") == "navigate"
        if site in ("cross-site", "same-site") and not navigating:
            return 403, f"a request from another site ({site}) is refused", "origin"
        origin = headers.get("origin")
        websocket = scope["type"] == "websocket"
        if origin is not None and (websocket or method in UNSAFE_METHODS) and not same_origin(origin, host_header):
            return 403, f"Origin {origin!r} is not this service's", "origin"
        if method in UNSAFE_METHODS:
            content_type = headers.get("content-type", "").split(";")[0].strip().lower()
            if content_type in SIMPLE_CONTENT_TYPES:
                return (
                    415,
                    f"content-type {content_type} is refused: send JSON (application/json) or no body",
                    "content-type",
                )
        return None


def same_origin(origin: str, host_header: str | None) -> bool:
    """Whether ``Origin`` names the host and port the request was sent to (its ``Host`` header)."""
    if host_header is None:
        return False
    parts = urlsplit(origin)
    return parts.scheme in ("http", "https") and parts.netloc.lower() == host_header.strip().lower()
