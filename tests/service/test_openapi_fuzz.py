"""Schemathesis against the service's own OpenAPI: no 5xx, every answer as the schema documents it.

The app runs in this process on the replay backend (its stand is a recording and it has no vehicle,
so a generated request never starts a flight), with the token, so the operator routes are reached
too and not just refused. ``POST /api/sweeps`` is left out: a valid body starts the paper's whole
grid (117 flights, minutes of every core); its validation is tested in ``test_service_flow``.
Bounded: :data:`EXAMPLES` requests per operation, derandomised (CI runs the same cases each time).
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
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

    @given(case=operation.as_strategy())
    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
    def run(case) -> None:
        case.call_and_validate(base_url=HOST, headers={"Authorization": f"Bearer {TOKEN}"}, checks=CHECKS)

    run()
