"""The token checks of :mod:`bench.service.auth`, through a real client: first on a tiny app that uses
nothing but the dependencies (so each case is the check alone), then on the service itself (every
operator route refuses without the token on loopback; beyond loopback every documented route does,
the e-stop excepted; the live WebSocket takes the header or the token subprotocol, never ``?token=``)."""

from __future__ import annotations

import base64
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi import FastAPI, WebSocket
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from bench.service.api import create_app
from bench.service.auth import LiveReader, Operator, Reader, token_matches
from bench.service.config import ServiceConfig
from bench.service.problems import add_problem_handlers
from tests.service.conftest import TOKEN
from tests.service.test_edges_browser import ws_token_protocol

RIGHT = {"Authorization": f"Bearer {TOKEN}"}
#: headers that must not pass: none, a wrong token, the token cut or extended, another scheme, no scheme
REFUSED_HEADERS: dict[str, dict[str, str]] = {
    "missing": {},
    "wrong token": {"Authorization": "Bearer wrong-token-000"},
    "token cut short": {"Authorization": f"Bearer {TOKEN[:-1]}"},
    "token with more after it": {"Authorization": f"Bearer {TOKEN}x"},
    "empty bearer": {"Authorization": "Bearer "},
    "basic scheme": {"Authorization": "Basic " + base64.b64encode(f"operator:{TOKEN}".encode()).decode()},
    "basic scheme, bare token": {"Authorization": f"Basic {TOKEN}"},
    "no scheme": {"Authorization": TOKEN},
    "token as another header": {"X-Token": TOKEN},
}
LOOPBACK = ("127.0.0.1", "localhost", "::1", "127.0.0.2")
BEYOND = ("0.0.0.0", "192.168.1.20", "::", "bench.lab")


def tiny_app(host: str) -> FastAPI:
    """Three endpoints, each behind one of the checks, and the service's Problem answers."""
    app = FastAPI()
    app.state.config = ServiceConfig(data=Path("/nonexistent"), host=host, token=TOKEN)
    add_problem_handlers(app)

    @app.post("/operate", dependencies=[Operator])
    def operate() -> dict[str, bool]:
        return {"done": True}

    @app.get("/read", dependencies=[Reader])
    def read() -> dict[str, bool]:
        return {"read": True}

    @app.websocket("/live", dependencies=[LiveReader])
    async def live(ws: WebSocket) -> None:
        await ws.accept()
        await ws.send_text("hello")
        await ws.close()

    return app


@pytest.fixture(scope="module", params=["127.0.0.1", "0.0.0.0"])
def operator_client(request: pytest.FixtureRequest) -> Iterator[TestClient]:
    with TestClient(tiny_app(request.param)) as client:
        yield client


def assert_refused(response, why: str) -> None:  # type: ignore[no-untyped-def]
    assert response.status_code == 401, (why, response.text)
    assert response.headers["www-authenticate"] == "Bearer", why
    body = response.json()
    assert body["field"] == "authorization" and "Bearer TOKEN" in body["detail"], why


# --- the operator check: always the token ----------------------------------------------------
@pytest.mark.parametrize("why", list(REFUSED_HEADERS))
def test_the_operator_check_refuses_anything_but_the_token(operator_client: TestClient, why: str) -> None:
    assert_refused(operator_client.post("/operate", headers=REFUSED_HEADERS[why]), why)


def test_the_operator_check_passes_the_token(operator_client: TestClient) -> None:
    r = operator_client.post("/operate", headers=RIGHT)
    assert r.status_code == 200 and r.json() == {"done": True}
    # the scheme's name is case-insensitive (RFC 7235), the token is not
    assert operator_client.post("/operate", headers={"Authorization": f"bearer {TOKEN}"}).status_code == 200
    assert_refused(operator_client.post("/operate", headers={"Authorization": f"Bearer {TOKEN.upper()}"}), "case")


def test_a_token_in_the_query_is_not_taken_for_http(operator_client: TestClient) -> None:
    assert_refused(operator_client.post("/operate", params={"token": TOKEN}), "query")
    assert_refused(operator_client.post("/operate", params={"access_token": TOKEN}), "query")


def test_a_token_that_is_not_ascii_is_refused_not_a_server_error(operator_client: TestClient) -> None:
    # compare_digest on str raises for non-ASCII text: the check compares bytes, so this is a 401, not a 500
    r = operator_client.post("/operate", headers=[(b"authorization", b"Bearer test-token-123\xe9")])
    assert_refused(r, "latin-1 byte")


# --- the reader check: the token only beyond loopback ----------------------------------------
@pytest.mark.parametrize("host", LOOPBACK)
def test_on_loopback_reading_needs_no_token(host: str) -> None:
    with TestClient(tiny_app(host)) as client:
        assert client.get("/read").json() == {"read": True}
        assert client.get("/read", headers={"Authorization": "Bearer wrong-token-000"}).status_code == 200
        assert_refused(client.post("/operate"), "loopback still needs the token to operate")


@pytest.mark.parametrize("host", BEYOND)
def test_beyond_loopback_reading_needs_the_token(host: str) -> None:
    with TestClient(tiny_app(host)) as client:
        for why, headers in REFUSED_HEADERS.items():
            assert_refused(client.get("/read", headers=headers), f"{host}: {why}")
        assert_refused(client.get("/read", params={"token": TOKEN}), f"{host}: query")
        assert client.get("/read", headers=RIGHT).json() == {"read": True}


# --- the WebSocket: the header or the token subprotocol, the same comparison ---------------------
def ws_refused(
    client: TestClient, url: str, headers: dict[str, str] | None = None, subprotocols: list[str] | None = None
) -> int:
    """The close code of a refused WebSocket (it is closed before it is accepted)."""
    with (
        pytest.raises(WebSocketDisconnect) as closed,
        client.websocket_connect(url, headers=dict(headers or {}), subprotocols=subprotocols) as ws,
    ):
        ws.receive_text()
    return closed.value.code


def test_beyond_loopback_the_websocket_takes_the_header_or_the_token_subprotocol() -> None:
    with TestClient(tiny_app("0.0.0.0")) as client:
        assert ws_refused(client, "/live") == 1008
        assert ws_refused(client, "/live", subprotocols=[ws_token_protocol("wrong-token-000")]) == 1008
        assert ws_refused(client, "/live", subprotocols=[ws_token_protocol(TOKEN[:-1])]) == 1008
        assert ws_refused(client, "/live", subprotocols=["base64url.bearer.bench.%%%"]) == 1008  # not base64url
        assert ws_refused(client, "/live", headers={"Authorization": "Bearer wrong-token-000"}) == 1008
        # a wrong bearer header is not rescued by a right subprotocol: the header is the client's word
        right_protocol = [ws_token_protocol(TOKEN)]
        wrong_header = {"Authorization": "Bearer wrong-token-000"}
        assert ws_refused(client, "/live", headers=wrong_header, subprotocols=right_protocol) == 1008
        # never in the URL (it ends up in logs and the browser's history)
        assert ws_refused(client, f"/live?token={TOKEN}") == 1008
        # a bare token (no scheme) is refused as on HTTP, and the scheme's name is case-insensitive as on HTTP
        assert ws_refused(client, "/live", headers={"Authorization": TOKEN}) == 1008
        for scheme in ("Bearer", "bearer", "BEARER"):
            with client.websocket_connect("/live", headers={"Authorization": f"{scheme} {TOKEN}"}) as ws:
                assert ws.receive_text() == "hello"
        with client.websocket_connect("/live", subprotocols=["bench.live.v1", *right_protocol]) as ws:
            assert ws.receive_text() == "hello"


def test_on_loopback_the_websocket_needs_no_token() -> None:
    with TestClient(tiny_app("127.0.0.1")) as client, client.websocket_connect("/live") as ws:
        assert ws.receive_text() == "hello"


def test_the_comparison_matches_only_the_whole_token() -> None:
    config = ServiceConfig(data=Path("/nonexistent"), token=TOKEN)
    assert token_matches(TOKEN, config)
    assert not token_matches(TOKEN[:-1], config) and not token_matches(TOKEN + " ", config)
    assert not token_matches("", config)
    # a service configured without a token (only possible by building ServiceConfig by hand) opens nothing
    assert not token_matches("", ServiceConfig(data=Path("/nonexistent")))


# --- the service itself ---------------------------------------------------------------------
#: every route that can move, change or delete something, with a path that names a valid thing
OPERATOR_ROUTES = [
    ("POST", "/api/trials"),
    ("POST", "/api/sweeps"),
    ("POST", "/api/calibrations"),
    ("POST", "/api/calibrations/paper-eq23/current"),
    ("POST", "/api/jobs/1/cancel"),
    ("POST", "/api/params/push"),
    ("POST", "/api/params/pull"),
    ("DELETE", "/api/recordings/stand_sweep.mcap"),
]


def documented_operations(app: FastAPI) -> list[tuple[str, str, bool]]:
    """(method, path with valid parameters, whether it declares the bearer scheme) of every operation."""
    out = []
    for path, ops in app.openapi()["paths"].items():
        name = "stand_sweep.mcap" if "recordings" in path else "paper-eq23"
        concrete = path.replace("{job_id}", "1").replace("{name}", name)
        out += [(method.upper(), concrete, "security" in op) for method, op in ops.items()]
    return out


def test_the_service_on_loopback_refuses_every_operator_route_without_the_token(tmp_path: Path) -> None:
    app = create_app(ServiceConfig(data=tmp_path, token=TOKEN, backend="replay"))
    with TestClient(app, base_url="http://127.0.0.1") as client:
        for method, path in OPERATOR_ROUTES:
            assert_refused(client.request(method, path, json={}), f"{method} {path}")
            assert_refused(client.request(method, path, json={}, headers={"Authorization": "Basic x"}), path)
        readable = [(m, p) for m, p, _ in documented_operations(app) if (m, p) not in OPERATOR_ROUTES]
        assert ("GET", "/api/jobs") in readable and ("GET", "/api/recordings/stand_sweep.mcap") in readable
        for method, path in readable:
            assert client.request(method, path).status_code != 401, (method, path)
        assert client.get("/api/jobs").json() == []  # nothing was started


def test_the_service_beyond_loopback_refuses_every_documented_route_but_the_estop(tmp_path: Path) -> None:
    app = create_app(ServiceConfig(data=tmp_path, host="0.0.0.0", token=TOKEN, backend="replay"))
    operations = documented_operations(app)
    assert len(operations) == 22 - 3  # of the 22 routes, /, /static/{name} and /api/live are not in the schema
    with TestClient(app, base_url="http://192.168.1.20") as client:
        for method, path, secured in operations:
            if (method, path) == ("POST", "/api/estop"):
                assert not secured
                assert client.post("/api/estop").status_code == 200  # stopping never waits for a token
                continue
            assert secured, (method, path)
            assert_refused(client.request(method, path, params={"token": TOKEN}), f"{method} {path}")
        assert client.get("/api/jobs", headers=RIGHT).json() == []
        assert ws_refused(client, "ws://192.168.1.20/api/live") == 1008
        with client.websocket_connect("ws://192.168.1.20/api/live", headers=RIGHT) as ws:
            assert '"seq"' in ws.receive_text()
