"""What a web page in the operator's browser may not do to the service (issue 26), through the real app:
DNS rebinding (a ``Host`` that is not the service's), a WebSocket from another origin, a cross-site
``text/plain`` POST to the e-stop; one token rule for HTTP and the WebSocket, never in the URL; the
docs behind the token beyond loopback; and the operator page itself, in Chromium, beyond loopback."""

from __future__ import annotations

import base64
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from playwright.sync_api import sync_playwright
from starlette.websockets import WebSocketDisconnect

from bench.service.api import create_app
from bench.service.config import ServiceConfig
from tests.service.conftest import TOKEN, free_tcp_port
from tests.service.test_operator_page import CHROMIUM, FLAGS


def ws_token_protocol(token: str) -> str:
    """The WebSocket subprotocol that carries ``token`` as docs/service.md spells it: base64url, unpadded."""
    return "base64url.bearer.bench." + base64.urlsafe_b64encode(token.encode()).decode().rstrip("=")


RIGHT = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture
def loopback(tmp_path: Path) -> Iterator[TestClient]:
    app = create_app(ServiceConfig(data=tmp_path, token=TOKEN, backend="replay", port=8000))
    with TestClient(app, base_url="http://127.0.0.1:8000") as client:
        yield client


@pytest.fixture
def beyond(tmp_path: Path) -> Iterator[TestClient]:
    app = create_app(ServiceConfig(data=tmp_path, host="0.0.0.0", token=TOKEN, backend="replay", port=8000))
    with TestClient(app, base_url="http://192.168.1.20:8000") as client:
        yield client


def ws_close(client: TestClient, url: str, **kwargs) -> int:  # type: ignore[no-untyped-def]
    with pytest.raises(WebSocketDisconnect) as closed, client.websocket_connect(url, **kwargs) as ws:
        ws.receive_text()
    return closed.value.code


# --- Host: DNS rebinding ----------------------------------------------------------------------------
def test_a_host_that_is_not_the_services_is_refused_on_http_and_the_websocket(loopback: TestClient) -> None:
    for host in ("attacker.example:8000", "attacker.example", "127.0.0.1.nip.io:8000"):
        r = loopback.get("/api/jobs", headers={"Host": host})
        assert r.status_code == 400 and r.json()["field"] == "host", (host, r.text)
        assert loopback.post("/api/estop", headers={"Host": host}).status_code == 400
    assert ws_close(loopback, "ws://attacker.example:8000/api/live") == 1008
    # its own names and addresses pass
    for host in ("127.0.0.1:8000", "localhost:8000", "[::1]:8000", "LOCALHOST"):
        assert loopback.get("/api/jobs", headers={"Host": host}).status_code == 200, host


# --- Origin: a page of another site -------------------------------------------------------------------
def test_the_live_stream_refuses_another_origin(loopback: TestClient) -> None:
    live = "ws://127.0.0.1:8000/api/live"
    assert ws_close(loopback, live, headers={"Origin": "http://attacker.example"}) == 1008
    assert ws_close(loopback, live, headers={"Origin": "null"}) == 1008
    assert ws_close(loopback, live, headers={"Origin": "http://127.0.0.1:9999"}) == 1008  # another port
    with loopback.websocket_connect(live, headers={"Origin": "http://127.0.0.1:8000"}) as ws:  # the page's own
        assert '"seq"' in ws.receive_text()
    with loopback.websocket_connect(live) as ws:  # not a browser: no Origin
        assert '"seq"' in ws.receive_text()


def test_a_cross_site_post_never_reaches_the_estop(loopback: TestClient) -> None:
    # what fetch(..., {mode: "no-cors", method: "POST", body: "x"}) or a <form> sends, with and without Origin
    simple = [
        {"Content-Type": "text/plain;charset=UTF-8", "Origin": "http://attacker.example"},
        {"Content-Type": "text/plain"},
        {"Content-Type": "application/x-www-form-urlencoded"},
        {"Content-Type": "multipart/form-data; boundary=x"},
        {"Origin": "http://attacker.example"},
        {"Origin": "null"},
        {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "no-cors"},
        {"Sec-Fetch-Site": "same-site", "Sec-Fetch-Mode": "cors"},  # another port of this machine
    ]
    for headers in simple:
        r = loopback.post("/api/estop", headers=headers, content=b"x")
        assert r.status_code in (403, 415), (headers, r.text)
        assert r.json()["field"] in ("origin", "content-type"), r.text
        assert "elapsed_ms" not in r.text
    # the page's own e-stop (same origin, JSON) and a script's (no Origin, no body) still work
    page = {"Origin": "http://127.0.0.1:8000", "Sec-Fetch-Site": "same-origin", "Content-Type": "application/json"}
    assert loopback.post("/api/estop", headers=page).status_code == 200
    assert loopback.post("/api/estop").status_code == 200
    # following a link from another site to the page is fine; its API calls are the page's own
    assert loopback.get("/", headers={"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "navigate"}).status_code == 200


# --- one token rule for HTTP and the WebSocket ---------------------------------------------------------
def test_one_token_rule_for_http_and_the_websocket_never_in_the_url(beyond: TestClient) -> None:
    live = "ws://192.168.1.20:8000/api/live"
    for scheme in ("Bearer", "bearer", "BEARER"):
        headers = {"Authorization": f"{scheme} {TOKEN}"}
        assert beyond.get("/api/jobs", headers=headers).status_code == 200, scheme
        with beyond.websocket_connect(live, headers=headers) as ws:
            assert '"seq"' in ws.receive_text(), scheme
    for wrong in (TOKEN, f"Basic {TOKEN}", f"Token {TOKEN}", "Bearer wrong-token-000"):
        assert beyond.get("/api/jobs", headers={"Authorization": wrong}).status_code == 401, wrong
        assert ws_close(beyond, live, headers={"Authorization": wrong}) == 1008, wrong
    # not in the URL, for either
    assert beyond.get("/api/jobs", params={"token": TOKEN}).status_code == 401
    assert ws_close(beyond, f"{live}?token={TOKEN}") == 1008
    # the browser's way: the token subprotocol beside the stream's, and the service selects the stream's
    with beyond.websocket_connect(live, subprotocols=["bench.live.v1", ws_token_protocol(TOKEN)]) as ws:
        assert ws.accepted_subprotocol == "bench.live.v1" and '"seq"' in ws.receive_text()
    assert ws_close(beyond, live, subprotocols=["bench.live.v1", ws_token_protocol("wrong-token-000")]) == 1008


# --- the docs beyond loopback ---------------------------------------------------------------------------
def test_beyond_loopback_the_docs_need_the_token_and_the_static_page_is_open(beyond: TestClient) -> None:
    for path in ("/docs", "/openapi.json"):
        r = beyond.get(path)
        assert r.status_code == 401 and r.json()["field"] == "authorization", path
        assert beyond.get(path, headers=RIGHT).status_code == 200, path
    assert beyond.get("/redoc").status_code == 404  # not served at all
    assert "/api/estop" in beyond.get("/openapi.json", headers=RIGHT).json()["paths"]
    # the page and its script hold no data (docs/service.md): open, and everything they show needs the token
    assert beyond.get("/").status_code == 200 and beyond.get("/static/page.js").status_code == 200


def test_on_loopback_the_docs_are_open_as_every_read_route(loopback: TestClient) -> None:
    assert loopback.get("/docs").status_code == 200 and "swagger" in loopback.get("/docs").text.lower()
    assert loopback.get("/openapi.json").json()["info"]["title"] == "morphing-bench service"


# --- the page itself beyond loopback: the token goes into the stream without the URL ---------------------
def test_the_page_beyond_loopback_follows_the_stream_with_the_typed_token(tmp_path: Path) -> None:
    assert CHROMIUM.is_file() or shutil.which("chromium"), "Debian's chromium is missing: make test installs it"
    port = free_tcp_port()
    env = {**os.environ, "BENCH_CALIBRATION_DIR": str(tmp_path), "PYTHONUNBUFFERED": "1"}
    env.pop("BENCH_TOKEN", None)
    cmd = [sys.executable, "-m", "bench.cli", "serve", "--host", "0.0.0.0", "--port", str(port)]
    cmd += ["--data", str(tmp_path / "data"), "--token", TOKEN]
    log = tmp_path / "serve.log"
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                if httpx.get(url + "/api/devices", headers=RIGHT, timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.2)
        else:
            raise AssertionError(log.read_text())
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=str(CHROMIUM), args=FLAGS)
            try:
                page = browser.new_page()
                urls: list[str] = []
                page.on("websocket", lambda ws: urls.append(ws.url))
                page.goto(url + "/")
                page.wait_for_selector("#link.bad")  # no token yet: the stream is refused
                page.fill("#token", TOKEN)
                page.dispatch_event("#token", "change")
                page.wait_for_selector("#link.ok", timeout=15000)  # the next reconnect carries the token
                page.click("#estop")
                page.wait_for_function("document.querySelector('#message').textContent.startsWith('E-STOP:')")
            finally:
                browser.close()
        assert urls and all(TOKEN not in u and "token" not in u for u in urls), urls
        assert TOKEN not in log.read_text()
    finally:
        proc.terminate()
        proc.wait(20)
