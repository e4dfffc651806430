"""Every error the service answers is a :class:`~bench.service.models.Problem`: one line and its field.

* :class:`HTTPProblem` - what a route or a dependency raises for a 401, 404 or 409 of its own;
* :func:`add_problem_handlers` - the bench's exceptions as their status: a request FastAPI cannot
  validate and a :class:`~bench.errors.UserError` are a 422 naming the field, a device held by a
  job (:class:`~bench.service.jobs.Busy`), a device the backend lacks
  (:class:`~bench.service.devices.NoDevice`) and any other :class:`~bench.errors.BenchError` a 409,
  a history that cannot be read or written (:class:`~bench.service.store.HistoryError`: a full disk)
  a 503;
* ``P401`` … ``P503`` - those answers as the OpenAPI document lists them on each route.

No answer quotes where the service keeps its files: the data folder is ``DATA``, the calibration
store ``CALIBRATIONS``, and any other absolute path is cut to its last part (:func:`without_paths`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fastapi import FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from bench.errors import BenchError, UserError
from bench.service.devices import NoDevice
from bench.service.jobs import Busy
from bench.service.models import Problem
from bench.service.store import HistoryError, shown

Responses = dict[int | str, dict[str, Any]]

P401: Responses = {401: {"model": Problem, "description": "no or wrong bearer token"}}
P404: Responses = {404: {"model": Problem, "description": "no such thing"}}
P409: Responses = {
    409: {"model": Problem, "description": "the device is busy with another job, or the backend lacks it"}
}
P422: Responses = {422: {"model": Problem, "description": "the body or a parameter is invalid (the field is named)"}}
P503: Responses = {
    503: {
        "model": Problem,
        "description": "busy: every slot of this heavy work is taken (try again after Retry-After seconds), "
        "every live view the service allows is in use (field live), "
        "or the job history cannot be read or written (a full disk)",
        "headers": {"Retry-After": {"schema": {"type": "integer"}, "description": "seconds, when busy"}},
    }
}
#: an absolute path in a message (not a route, not inside a URL such as serial:///dev/x)
_ABSOLUTE = re.compile(r"(?<![\w/:.])/(?!api/|static/|docs|openapi|dev/)(?:[^\s/'\"():,;]+/)+([^\s/'\"():,;]*)")


class HTTPProblem(HTTPException):
    """An HTTP error with the field it is about (``Problem.field``)."""

    def __init__(self, status: int, detail: str, field: str | None = None, headers: dict[str, str] | None = None):
        super().__init__(status, detail, headers)
        self.field = field


def problem(
    status: int,
    detail: str,
    field: str | None,
    headers: Mapping[str, str] | None = None,
    request: Request | None = None,
) -> JSONResponse:
    """The answer: ``{"detail": one line, "field": the field or None}`` (no path of this machine in it)."""
    detail, field = shown(without_paths(detail, request)), shown(field)  # an echo of a lone surrogate is escaped
    return JSONResponse({"detail": detail, "field": field}, status_code=status, headers=headers)


def without_paths(text: str, request: Request | None = None) -> str:
    """``text`` with the data folder as ``DATA``, the calibration store as ``CALIBRATIONS`` and any other
    absolute path cut to its last part: an answer never says where this machine keeps its files."""
    roots: list[tuple[Path, str]] = []
    config = getattr(getattr(getattr(request, "app", None), "state", None), "config", None)
    if config is not None:
        roots.append((Path(config.data), "DATA"))
    try:
        from bench.trials.calibration.store import calibration_dir

        roots.append((calibration_dir(), "CALIBRATIONS"))
    except Exception:  # a store that cannot even be named: nothing to replace
        pass
    for root, name in roots:
        for spelled in {str(root.absolute()), str(root.resolve()), str(root)}:
            if spelled not in ("", ".", "/"):
                text = text.replace(spelled, name)
    return _ABSOLUTE.sub(lambda m: m.group(1) or "/", text)


async def invalid_request(_request: Request, exc: RequestValidationError) -> JSONResponse:
    """FastAPI's validation error as a 422 naming the first invalid field (``payload.mass_kg``)."""
    first = exc.errors()[0] if exc.errors() else {"loc": (), "msg": "invalid request"}
    loc = [str(p) for p in first.get("loc", ()) if p not in ("body", "query", "path")]
    field = ".".join(loc) or None
    return problem(422, f"{field or 'body'}: {first.get('msg')}", field, request=_request)


async def http_error(request: Request, exc: HTTPException) -> JSONResponse:
    return problem(exc.status_code, str(exc.detail), getattr(exc, "field", None), exc.headers, request)


async def conflict(request: Request, exc: Exception) -> JSONResponse:
    return problem(409, str(exc), getattr(exc, "field", None), request=request)


async def user_error(request: Request, exc: UserError) -> JSONResponse:
    return problem(422, str(exc), exc.field, request=request)


async def history_error(request: Request, exc: HistoryError) -> JSONResponse:
    return problem(503, str(exc), exc.field, request=request)


def add_problem_handlers(app: FastAPI) -> None:
    """Answer every error of ``app`` as a Problem (the most specific class of an exception wins)."""
    app.exception_handler(RequestValidationError)(invalid_request)
    app.exception_handler(HTTPException)(http_error)
    app.exception_handler(Busy)(conflict)  # a device held by a job
    app.exception_handler(NoDevice)(conflict)  # a device the backend lacks
    app.exception_handler(HistoryError)(history_error)  # a full disk, a damaged history
    app.exception_handler(UserError)(user_error)
    app.exception_handler(BenchError)(conflict)
