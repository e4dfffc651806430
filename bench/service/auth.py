"""Who may do what: the bearer token ``bench serve`` was started with, checked as FastAPI dependencies.

* :func:`require_operator` - everything that can move a motor or a servo, change the vehicle's
  parameters, make a calibration current, cancel or delete: always ``Authorization: Bearer TOKEN``;
* :func:`require_reader` - the read routes: open on loopback, the token beyond it;
* :func:`require_live_reader` - the live WebSocket: as a reader, the token in the header or in
  ``?token=`` (a browser's WebSocket cannot set headers).

A refused request is a 401 naming the field ``authorization``, with ``WWW-Authenticate: Bearer``; a
refused WebSocket is closed with 1008 before it is accepted. Every check is the one constant-time
comparison :func:`token_matches`. The e-stop has no check: stopping must never wait for a token.
"""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, Query, WebSocketException, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from bench.service.config import ServiceConfig
from bench.service.dependencies import ConfigDep
from bench.service.problems import HTTPProblem

#: the ``Authorization: Bearer`` scheme; it answers None (not a 403) when the header is missing or not Bearer
bearer = HTTPBearer(auto_error=False, description="the token `bench serve` was started with (or printed)")
Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]

NEEDS_TOKEN = "needs Authorization: Bearer TOKEN (the token bench serve printed or was given)"
LIVE_NEEDS_TOKEN = "needs the bearer token"


def token_matches(given: str, config: ServiceConfig) -> bool:
    """Whether ``given`` is the service's token, in time that does not depend on where they differ.

    A service configured without a token matches nothing.
    """
    return bool(config.token) and secrets.compare_digest(given.encode(), config.token.encode())


def check_bearer(credentials: HTTPAuthorizationCredentials | None, config: ServiceConfig) -> None:
    """:class:`HTTPProblem` 401 unless ``credentials`` carry the service's token."""
    if credentials is None or not token_matches(credentials.credentials, config):
        raise HTTPProblem(401, NEEDS_TOKEN, "authorization", {"WWW-Authenticate": "Bearer"})


def require_operator(credentials: Credentials, config: ConfigDep) -> None:
    """The token, wherever the service listens."""
    check_bearer(credentials, config)


def require_reader(credentials: Credentials, config: ConfigDep) -> None:
    """The token when the service listens beyond loopback; nothing on loopback."""
    if not config.loopback:
        check_bearer(credentials, config)


def require_live_reader(
    credentials: Credentials,
    config: ConfigDep,
    token: Annotated[str | None, Query(description="the bearer token, for a client that cannot set headers")] = None,
) -> None:
    """As :func:`require_reader` for the live WebSocket: the header's bearer token, else ``?token=``;
    refused, the socket is closed with 1008 (policy violation) before it is accepted."""
    if config.loopback:
        return
    given = credentials.credentials if credentials is not None else (token or "")
    if not token_matches(given, config):
        raise WebSocketException(code=status.WS_1008_POLICY_VIOLATION, reason=LIVE_NEEDS_TOKEN)


#: for a route's ``dependencies=[...]``
Operator = Depends(require_operator)
Reader = Depends(require_reader)
LiveReader = Depends(require_live_reader)
