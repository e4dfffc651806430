"""Every error the service answers is a :class:`~bench.service.models.Problem`: one line and its field.

* :class:`HTTPProblem` - what a route or a dependency raises for a 401, 404 or 409 of its own;
* :func:`add_problem_handlers` - the bench's exceptions as their status: a request FastAPI cannot
  validate and a :class:`~bench.errors.UserError` are a 422 naming the field, a device held by a
  job (:class:`~bench.service.jobs.Busy`), a device the backend lacks
  (:class:`~bench.service.devices.NoDevice`) and any other :class:`~bench.errors.BenchError` a 409;
* ``P401`` … ``P422`` - those answers as the OpenAPI document lists them on each route.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from fastapi import FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from bench.errors import BenchError, UserError
from bench.service.devices import NoDevice
from bench.service.jobs import Busy
from bench.service.models import Problem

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
        "description": "every slot of this heavy work is taken: try again after Retry-After seconds",
        "headers": {"Retry-After": {"schema": {"type": "integer"}, "description": "seconds"}},
    }
}


class HTTPProblem(HTTPException):
    """An HTTP error with the field it is about (``Problem.field``)."""

    def __init__(self, status: int, detail: str, field: str | None = None, headers: dict[str, str] | None = None):
        super().__init__(status, detail, headers)
        self.field = field


def problem(status: int, detail: str, field: str | None, headers: Mapping[str, str] | None = None) -> JSONResponse:
    """The answer: ``{"detail": one line, "field": the field or None}``."""
    return JSONResponse({"detail": detail, "field": field}, status_code=status, headers=headers)


async def invalid_request(_request: Request, exc: RequestValidationError) -> JSONResponse:
    """FastAPI's validation error as a 422 naming the first invalid field (``payload.mass_kg``)."""
    first = exc.errors()[0] if exc.errors() else {"loc": (), "msg": "invalid request"}
    loc = [str(p) for p in first.get("loc", ()) if p not in ("body", "query", "path")]
    field = ".".join(loc) or None
    return problem(422, f"{field or 'body'}: {first.get('msg')}", field)


async def http_error(_request: Request, exc: HTTPException) -> JSONResponse:
    return problem(exc.status_code, str(exc.detail), getattr(exc, "field", None), exc.headers)


async def conflict(_request: Request, exc: Exception) -> JSONResponse:
    return problem(409, str(exc), getattr(exc, "field", None))


async def user_error(_request: Request, exc: UserError) -> JSONResponse:
    return problem(422, str(exc), exc.field)


def add_problem_handlers(app: FastAPI) -> None:
    """Answer every error of ``app`` as a Problem (the most specific class of an exception wins)."""
    app.exception_handler(RequestValidationError)(invalid_request)
    app.exception_handler(HTTPException)(http_error)
    app.exception_handler(Busy)(conflict)  # a device held by a job
    app.exception_handler(NoDevice)(conflict)  # a device the backend lacks
    app.exception_handler(UserError)(user_error)
    app.exception_handler(BenchError)(conflict)
