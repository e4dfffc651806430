"""The operator page: ``/`` and its script and style under ``/static`` (package data, no build step)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Annotated

from fastapi import APIRouter
from fastapi import Path as PathParam
from fastapi.responses import FileResponse, HTMLResponse

from bench.service.problems import HTTPProblem

router = APIRouter(include_in_schema=False)
#: a file the page loads: no path can be spelled with it
STATIC_NAME = r"^[a-z0-9_-]+\.(js|css)$"


def static_file(name: str) -> Path | None:
    """The package's ``static/NAME``, or None when there is no such file."""
    file = resources.files("bench.service") / "static" / name
    return Path(str(file)) if file.is_file() else None


@router.get("/", response_class=HTMLResponse)
def page() -> HTMLResponse:
    return HTMLResponse((resources.files("bench.service") / "static" / "index.html").read_text(encoding="utf-8"))


@router.get("/static/{name}")
def static(name: Annotated[str, PathParam(pattern=STATIC_NAME)]) -> FileResponse:
    path = static_file(name)
    if path is None:
        raise HTTPProblem(404, f"no static file {name}", "name")
    return FileResponse(path)
