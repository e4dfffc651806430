"""Schemathesis against the service's own OpenAPI: no 5xx, every answer as the schema documents it.

The app runs in this process on the replay backend (its stand is a recording and it has no vehicle,
so a generated request never starts a flight), with the token, so the operator routes are reached
too and not just refused. ``POST /api/sweeps`` is left out: a valid body starts the paper's whole
grid (117 flights, minutes of every core); its validation is tested in ``test_service_flow``.
Bounded: :data:`EXAMPLES` requests per operation, derandomised (CI runs the same cases each time).

Strings are salted: hypothesis puts a lone surrogate or a control character (NUL, ESC, DEL, C1) into
strings of the JSON body and of the query (:data:`SALT`; the body is sent as ASCII JSON, where a
lone surrogate is a legal ``\\ud800`` escape), so what SQLite and JSON cannot hold is tried on every
route, and a request that stores such a string must be refused (4xx), never a 500 now or later.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from bench.service.api import create_app
from bench.service.config import ServiceConfig
from tests.service.conftest import TOKEN

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = 20
CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_headers_conformance,
    response_schema_conformance,
]


def _app():
    """The app on a data folder of its own, made once for the module (schemathesis reads its schema at import)."""
    root = Path(tempfile.mkdtemp(prefix="bench-fuzz-"))
    shutil.copytree(REPO / "calibrations" / "rotor", root / "store")
    (root / "data" / "recordings").mkdir(parents=True)
    shutil.copy(REPO / "recordings" / "stand_sweep.mcap", root / "data" / "recordings" / "stand_sweep.mcap")
    return root, create_app(ServiceConfig(data=root / "data", token=TOKEN, backend="replay"))


#: what a salted string gets (None: nothing): lone surrogates, NUL, other C0 controls, DEL, C1
SALT = (None, "\ud800", "\udfff", "\x00", "\x01", "\x1b", "\x7f", "\x85")


def salted(value: Any, data: st.DataObject, *, surrogates: bool = True) -> Any:
    """``value`` with some of its strings (keys too) given one of :data:`SALT` where hypothesis draws."""
    if isinstance(value, str):
        salt = data.draw(st.sampled_from([s for s in SALT if surrogates or s is None or s < "\ud800"]))
        if salt is None:
            return value
        at = data.draw(st.integers(0, len(value)))
        return value[:at] + salt + value[at:]
    if isinstance(value, dict):
        pairs = value.items()
        return {salted(k, data, surrogates=surrogates): salted(v, data, surrogates=surrogates) for k, v in pairs}
    if isinstance(value, list):
        return [salted(v, data, surrogates=surrogates) for v in value]
    return value


ROOT, APP = _app()
#: the service answers only a Host that is its own (DNS rebinding, bench.service.browser): not "testserver"
HOST = "http://127.0.0.1"
schema = schemathesis.openapi.from_asgi("/openapi.json", APP, headers={"Host": "127.0.0.1"}).exclude(
    path="/api/sweeps", method="POST"
)


#: one test per operation (schemathesis's own parametrize gives them one node id, which pytest-xdist
#: would run once for all)
OPERATIONS = [result.ok() for result in schema.get_all_operations()]


@pytest.mark.parametrize("operation", OPERATIONS, ids=[op.label for op in OPERATIONS])
def test_no_server_error_and_no_schema_violation(operation, monkeypatch) -> None:
    monkeypatch.setenv("BENCH_CALIBRATION_DIR", str(ROOT / "store"))  # a copy: make-current writes in it

    @given(case=operation.as_strategy(), data=st.data())
    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
    def run(case, data) -> None:
        if isinstance(case.body, dict | list):  # ASCII JSON: a lone surrogate travels as its \u escape
            case.body = json.dumps(salted(case.body, data)).encode("ascii")
        if case.query:  # a URL carries UTF-8 only: control characters, no lone surrogates
            case.query = salted(case.query, data, surrogates=False)
        case.call_and_validate(base_url=HOST, headers={"Authorization": f"Bearer {TOKEN}"}, checks=CHECKS)

    run()
