"""The CLI starts light: ``import bench.cli`` (what every ``bench ...`` pays, ``--help`` and a bad flag
too) pulls in none of the heavy modules, and a command refusing bad input has not imported what it
would have worked with (the rule at the top of ``bench/cli.py``; figures in docs/performance.md).

Each case runs in a fresh interpreter and lists ``sys.modules`` afterwards: an import at the top of a
command module, or a check moved after a command's imports, fails it, naming the module.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

#: what ``import bench.cli`` imported before its command modules imported inside their commands
#: (measured with ``python -X importtime -c "import bench.cli"``; together ~0.9 s of a 1.2 s start)
HEAVY = (
    "bench.connect",  # the rig: every device's backends and the simulated twins (~0.4 s)
    "bench.sim",
    "bench.devices.arms",
    "bench.devices.vehicle",
    "bench.telemetry",  # MCAP, protobuf, the ULog import
    "bench.model",
    "bench.model.morphology",  # the solvers
    "bench.trials",
    "bench.trials.trial",  # a flight: the rig, the companion's shell, MAVSDK
    "bench.companion",
    "bench.service",
    "bench.dashboards.convert",
    "bench.dashboards.live",
    "mavsdk",
    "pymavlink",
    "serial",
    "dynamixel_sdk",
    "numpy",
    "scipy",
    "matplotlib",
    "mcap",
    "mcap_protobuf",
    "google.protobuf",
    "foxglove_schemas_protobuf",
    "pyulog",
    "zstandard",
    "lz4",
    "rerun",
    "fastapi",
    "uvicorn",
    "rich",  # only to print a table or a help page (typer imports it for --help itself)
)

#: what checking a trial spec imports (bench.trials.spec: the simulated bench's and the companion's checks)
TRIAL_SPEC = (
    *("numpy", "bench.model", "bench.model.morphology", "bench.trials", "bench.companion", "bench.sim"),
    *("bench.devices.vehicle", "bench.telemetry", "pymavlink", "google.protobuf", "foxglove_schemas_protobuf"),
)

#: run ``bench.cli.main(argv)`` (``None``: only import bench.cli) and print the modules then loaded
PROBE = """
import json, sys
argv = json.loads(sys.argv[1])
if argv is None:
    import bench.cli
else:
    from bench.cli import main
    try:
        main(argv)
    except SystemExit:
        pass
sys.__stdout__.write("\\nMODULES " + json.dumps(sorted(sys.modules)) + "\\n")
"""


def loaded(argv: list[str] | None, where: Path) -> set[str]:
    """The modules a fresh interpreter holds after ``import bench.cli`` or after running ``bench *argv``
    (in the folder ``where``, its log there too)."""
    run = subprocess.run(
        [sys.executable, "-c", PROBE, json.dumps(argv)],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
        cwd=where,
        env={**os.environ, "BENCH_LOG": str(where / "bench.log")},
    )
    return set(json.loads(run.stdout.rsplit("\nMODULES ", 1)[1]))


def heavy_in(modules: set[str], heavy: tuple[str, ...] = HEAVY) -> list[str]:
    """The entries of ``heavy`` that ``modules`` holds (the module, or one inside the package)."""
    return [h for h in heavy if any(m == h or m.startswith(h + ".") for m in modules)]


def test_import_bench_cli_is_light(tmp_path: Path) -> None:
    assert heavy_in(loaded(None, tmp_path)) == []


@pytest.mark.parametrize(
    ("argv", "allowed"),
    [
        # the help renders with rich, and needs nothing else
        (["--help"], ("rich",)),
        # a bad connection string is refused before the rig is imported
        (["arms", "status", "-c", "bogus://"], ()),
        (["stand", "monitor", "-c", "bogus://"], ()),
        # a bad payload is refused before the solvers: only the vehicle file (and the calibration in use) is read first
        (["morphology", "--payload-mass", "nan"], ("numpy", "bench.model", "bench.trials")),
        # a bad trial flag is refused by the spec's checks, before the rig, MAVSDK and the companion's shell
        (["trial", "hover", "--payload-mass", "9"], TRIAL_SPEC),
        # a bad port before the service (FastAPI, the jobs)
        (["serve", "--port", "0"], ()),
    ],
)
def test_a_command_refusing_bad_input_imports_only_what_it_needs(
    argv: list[str], allowed: tuple[str, ...], tmp_path: Path
) -> None:
    assert heavy_in(loaded(argv, tmp_path), tuple(h for h in HEAVY if h not in allowed)) == []
