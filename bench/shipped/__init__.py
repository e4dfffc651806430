"""What ships with the package, and the one place that knows where it is.

- ``TRIALS``: the trial specs, ``*.toml`` (top-level ``trials/`` in a checkout);
- ``SWEEPS``: the stand sweep specs and the paper's hover grid, ``*.toml`` (``sweeps/``);
- ``DASHBOARDS``: the saved Rerun blueprints, ``*.rbl`` (``dashboards/``);
- ``PARAMS_FILE``: the airframe's PX4 parameters (``firmware_params/morphing_quad.params``);
- ``VEHICLES``: the vehicle spec files, ``*.toml`` (``bench/vehicles/`` itself).

The top-level folders of the design card stay the one copy anybody edits: in a checkout
``bench/shipped/{trials,sweeps,dashboards,firmware_params}`` are symlinks to them (so the editable
install reads them in place), and ``pyproject.toml``'s package data makes a wheel carry copies
under ``bench/shipped/``. Every path here is read through :mod:`importlib.resources` and resolved,
so in a checkout it names the checkout's own file (a writer that regenerates one, ``bench params
generate`` or ``python -m bench.dashboards.blueprints``, rewrites the committed file) and in an
installed wheel the installed copy (:data:`IN_CHECKOUT` tells which: the writers refuse to rewrite
an installed package unless told where to write). What belongs to one lab (calibrations, recordings) is not
here: see :mod:`bench.project`.
"""

from __future__ import annotations

import atexit
import contextlib
from importlib.resources import as_file, files
from importlib.resources.abc import Traversable
from pathlib import Path

from bench.errors import SpecError

#: extracted copies, if the package is ever imported from a zip (removed at exit); in place otherwise
_extracted = contextlib.ExitStack()
atexit.register(_extracted.close)


def _path(resource: Traversable) -> Path:
    """A shipped file or folder as a real path: in place for an installed package or a checkout."""
    return _extracted.enter_context(as_file(resource)).resolve()


_HERE = files(__name__)
_LINK = _HERE / "trials"
#: whether the shipped folders are a checkout's links to its top-level folders (False: a wheel's copies)
IN_CHECKOUT = isinstance(_LINK, Path) and _LINK.is_symlink()
TRIALS = _path(_HERE / "trials")
SWEEPS = _path(_HERE / "sweeps")
DASHBOARDS = _path(_HERE / "dashboards")
PARAMS_FILE = _path(_HERE / "firmware_params" / "morphing_quad.params")
VEHICLES = _path(files("bench") / "vehicles")


def spec_names(folder: Path) -> list[str]:
    """The names of the specs in a shipped folder (``hover_offset`` for ``trials/hover_offset.toml``)."""
    return sorted(p.stem for p in folder.glob("*.toml"))


def find_spec(given: str | Path, folder: Path, what: str) -> Path:
    """The spec file ``given`` means: itself if it exists, else the shipped spec it names.

    A shipped spec is named ``NAME``, ``NAME.toml`` or, as the checkout spells it from its root,
    ``trials/NAME.toml`` (for the folder ``trials``), so the documented commands work from any
    folder. Anything else comes back unchanged, for its reader to say what is wrong with it; a
    bare ``NAME`` that is neither a file nor shipped is a :class:`SpecError` listing the shipped ones.
    """
    path = Path(given)
    if path.exists():
        return path
    parts = path.parts
    if len(parts) == 1 or (len(parts) == 2 and parts[0] == folder.name):
        shipped = folder / f"{path.name.removesuffix('.toml')}.toml"
        if shipped.is_file():
            return shipped
        if len(parts) == 1 and not path.suffix:
            known = ", ".join(spec_names(folder))
            raise SpecError(f"{what} {str(given)!r}: no such file, and none ships by that name (shipped: {known})")
    return path
