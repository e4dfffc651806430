"""Who may do what: the bearer token ``bench serve`` was started with, checked as FastAPI dependencies.

* :func:`require_operator` - everything that can move a motor or a servo, change the vehicle's
  parameters, make a calibration current, cancel or delete: always the token;
* :func:`require_reader` - the read routes (and ``/docs``, ``/openapi.json``): open on loopback, the
  token beyond it;
* :func:`require_live_reader` - the live WebSocket: as a reader.

One rule for HTTP and the WebSocket (:func:`given_token`): the token comes in
``Authorization: Bearer TOKEN`` (the scheme's name in any case, RFC 7235 §2.1; nothing else, no bare
token), or - for a WebSocket from a browser, which cannot set that header - in the subprotocol
``base64url.bearer.bench.`` + the token in unpadded base64url (:data:`WS_TOKEN_PREFIX`, the way
Kubernetes' API server takes a bearer token over a WebSocket), offered beside :data:`WS_PROTOCOL`.
Never in the URL: a query ``?token=`` is not read (URLs end up in logs and browser history).

A refused request is a 401 naming the field ``authorization``, with ``WWW-Authenticate: Bearer``; a
refused WebSocket is closed with 1008 before it is accepted. Every check is the one constant-time
comparison :func:`token_matches`. The e-stop has no check: stopping must never wait for a token.
The checks are ``async``: they run on the event loop, never waiting for a thread of the pool.
"""

from __future__ import annotations

import base64
import binascii
import secrets
from typing import Annotated

from fastapi import Depends, WebSocket, WebSocketException, status
from fastapi.requests import HTTPConnection
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from bench.service.config import ServiceConfig
from bench.service.dependencies import ConfigDep
from bench.service.problems import HTTPProblem

#: the ``Authorization: Bearer`` scheme, for the OpenAPI document (the check is :func:`given_token`)
bearer = HTTPBearer(auto_error=False, description="the token `bench serve` was started with (or printed)")
Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]

NEEDS_TOKEN = "needs Authorization: Bearer TOKEN (the token bench serve printed or was given)"
LIVE_NEEDS_TOKEN = "needs the bearer token (Authorization: Bearer, or the base64url.bearer.bench. subprotocol)"
#: the live stream's subprotocol: the service selects it when the client offers it
WS_PROTOCOL = "bench.live.v1"
#: a WebSocket subprotocol carrying the token: this prefix and the token, base64url without padding
WS_TOKEN_PREFIX = "base64url.bearer.bench."


def token_matches(given: str, config: ServiceConfig) -> bool:
    """Whether ``given`` is the service's token, in time that does not depend on where they differ.

    A service configured without a token matches nothing.
    """
    return bool(config.token) and secrets.compare_digest(given.encode(), config.token.encode())


def bearer_of(authorization: str) -> str | None:
    """The token of an ``Authorization`` header value ``Bearer TOKEN`` (scheme in any case), else None."""
    scheme, _, token = authorization.strip().partition(" ")
    token = token.strip()
    return token if scheme.lower() == "bearer" and token else None


def ws_protocol_token(value: str) -> str | None:
    """The token of a ``base64url.bearer.bench.`` subprotocol, None if ``value`` is not one (or not base64url)."""
    if not value.startswith(WS_TOKEN_PREFIX):
        return None
    data = value[len(WS_TOKEN_PREFIX) :]
    try:
        return base64.urlsafe_b64decode(data + "=" * (-len(data) % 4)).decode()
    except (binascii.Error, ValueError):
        return None


def ws_token_protocol(token: str) -> str:
    """The subprotocol that carries ``token`` (what a client offers, beside :data:`WS_PROTOCOL`)."""
    return WS_TOKEN_PREFIX + base64.urlsafe_b64encode(token.encode()).decode().rstrip("=")


def offered_protocols(conn: HTTPConnection) -> list[str]:
    """The subprotocols a WebSocket client offered (``Sec-WebSocket-Protocol``, comma-separated)."""
    return [
        p.strip() for value in conn.headers.getlist("sec-websocket-protocol") for p in value.split(",") if p.strip()
    ]


def given_token(conn: HTTPConnection) -> str | None:
    """The token a request or a WebSocket carries, by the one rule of the module docstring.

    An ``Authorization`` header is the client's word: if it is there, it alone counts (a wrong one is
    not rescued by a subprotocol). The subprotocol is read only for a WebSocket.
    """
    authorization = conn.headers.get("authorization")
    if authorization is not None:
        return bearer_of(authorization)
    if conn.scope["type"] != "websocket":
        return None
    for protocol in offered_protocols(conn):
        token = ws_protocol_token(protocol)
        if token is not None:
            return token
    return None


def check_token(conn: HTTPConnection, config: ServiceConfig) -> None:
    """:class:`HTTPProblem` 401 unless the request carries the service's token."""
    token = given_token(conn)
    if token is None or not token_matches(token, config):
        raise HTTPProblem(401, NEEDS_TOKEN, "authorization", {"WWW-Authenticate": "Bearer"})


async def require_operator(conn: HTTPConnection, config: ConfigDep, _documented: Credentials) -> None:
    """The token, wherever the service listens."""
    check_token(conn, config)


async def require_reader(conn: HTTPConnection, config: ConfigDep, _documented: Credentials) -> None:
    """The token when the service listens beyond loopback; nothing on loopback."""
    if not config.loopback:
        check_token(conn, config)


async def require_live_reader(ws: WebSocket, config: ConfigDep) -> None:
    """As :func:`require_reader` for the live WebSocket; refused, the socket is closed with 1008
    (policy violation) before it is accepted."""
    if config.loopback:
        return
    token = given_token(ws)
    if token is None or not token_matches(token, config):
        raise WebSocketException(code=status.WS_1008_POLICY_VIOLATION, reason=LIVE_NEEDS_TOKEN)


def live_subprotocol(ws: WebSocket) -> str | None:
    """The subprotocol to accept ``ws`` with: :data:`WS_PROTOCOL` if offered (never the token's)."""
    return WS_PROTOCOL if WS_PROTOCOL in offered_protocols(ws) else None


#: for a route's ``dependencies=[...]``
Operator = Depends(require_operator)
Reader = Depends(require_reader)
LiveReader = Depends(require_live_reader)
