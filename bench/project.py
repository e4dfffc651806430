"""The project folder: what belongs to one lab rather than to the package.

The package ships what is the same for everyone (:mod:`bench.shipped`); a lab's own files live in
a project folder, which is, the first of these that is given:

1. ``bench --project DIR`` (the command line calls :func:`choose` for the length of one command);
2. ``$BENCH_PROJECT``;
3. the current directory.

In it (a checkout is a project folder too, with the files the repository commits):

- ``calibrations/rotor/``: the rotor calibration store, ``current.toml`` naming the record in use.
  ``$BENCH_CALIBRATION_DIR`` is more specific and wins however the project folder was given.
  Without a store the model uses the vehicle spec's gamma (the paper's eq (23), 8.9 W/N^1.5,
  shipped in ``bench/vehicles/paper.toml``); ``bench calibrate`` creates the store.
- ``calibrations/arms.toml``: the arm servo offsets. Without it the simulated bus and replays use
  the built-in reference mounting, and a real bus (``serial://``) is refused unless its
  ``?calibration=FILE`` names one (``calibration=reference``: the reference mounting, as the
  simulated bench's own twin uses).
- ``recordings/stand_sweep.mcap``: what ``bench serve --backend replay`` replays without ``--recording``.
- what commands write when not told where: ``bench-data/`` (``bench serve``), ``trial-*.mcap``
  (``bench trial``), ``out/calibration/`` (``bench calibrate``), ``sweep-*/`` (``bench sweep``),
  ``demo-out/`` (``bench showcase``). Their own options (``--data``, ``-o``) are more specific.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from bench.errors import UserError

PROJECT_ENV = "BENCH_PROJECT"
CALIBRATION_DIR_ENV = "BENCH_CALIBRATION_DIR"

#: the folder ``bench --project`` named, for the command it runs (None: not given)
_chosen: Path | None = None


@dataclass(frozen=True)
class Project:
    """A project folder and how it was found (``--project``, ``$BENCH_PROJECT``, the current directory)."""

    root: Path
    given_by: str

    @property
    def where(self) -> str:
        """How the folder was found, for messages: ``project folder from --project``."""
        return f"project folder from {self.given_by}"

    @property
    def arms_calibration(self) -> Path:
        return self.root / "calibrations" / "arms.toml"

    @property
    def rotor_store(self) -> Path:
        """``calibrations/rotor`` in the folder (:func:`rotor_store` also honours ``$BENCH_CALIBRATION_DIR``)."""
        return self.root / "calibrations" / "rotor"

    @property
    def recordings(self) -> Path:
        return self.root / "recordings"

    def output(self, name: str | Path) -> Path:
        """Where a command writes ``name`` when not told where: in the project folder."""
        return self.root / name


def choose(folder: Path | None) -> None:
    """Make ``folder`` the project folder (None: back to ``$BENCH_PROJECT`` or the current directory).

    ``UserError`` naming ``--project`` if it is not an existing folder.
    """
    global _chosen
    if folder is not None and not folder.is_dir():
        why = "is not a folder" if folder.exists() else "no such folder"
        raise UserError(f"--project {folder}: {why}", field="project")
    _chosen = None if folder is None else folder.resolve()


def current() -> Project:
    """The project folder in effect: ``--project``, else ``$BENCH_PROJECT``, else the current directory."""
    if _chosen is not None:
        return Project(_chosen, "--project")
    env = os.environ.get(PROJECT_ENV)
    if env:
        return Project(Path(env).absolute(), f"${PROJECT_ENV}")
    return Project(Path.cwd(), "the current directory")


def check() -> Project:
    """:func:`current`, or ``UserError`` if ``$BENCH_PROJECT`` names no folder (the command line checks
    it before any work, so a typo is one line at the start rather than a missing file later)."""
    project = current()
    if not project.root.is_dir():
        why = "is not a folder" if project.root.exists() else "no such folder"
        raise UserError(f"{project.given_by}={project.root}: {why}", field="project")
    return project


def rotor_store() -> tuple[Path, str]:
    """The rotor calibration store's folder and how it was found, for messages.

    ``$BENCH_CALIBRATION_DIR`` when set, else ``calibrations/rotor`` in the project folder.
    """
    env = os.environ.get(CALIBRATION_DIR_ENV)
    if env:
        return Path(env), f"${CALIBRATION_DIR_ENV}"
    project = current()
    return project.rotor_store, project.where
