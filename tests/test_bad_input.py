"""Every `bench` command against a corpus of bad input: one line, the right status, nothing lost.

For each case the command runs in this process through the real entry point
(:func:`bench.cli.main`), and the test asserts:

* the exit status is 2 (or the case's documented other one, README "Errors");
* stderr is exactly one line, ``error: ...``, that names the problem (the case's fragments),
  is short enough to read (no 300-digit number) and no traceback or warning came with it;
* the calibration store is byte for byte unchanged (a rejected fit may add its rejected record,
  never change which record is current);
* no file is left half-written: no temporary file anywhere, and no output the case names.

The corpus is :data:`CORPUS` (hand-written cases, one or more per command) plus the generated
ones: every numeric field of the vehicle file and of the sweep spec with every bad value
(:data:`BAD_TOML_VALUES`), and hypothesis drawing bad numbers for every numeric option and
connection-string option (:data:`NUMERIC_OPTIONS`, :data:`SIM_OPTIONS`).
``test_every_command_has_bad_input_cases`` lists the commands of the Typer app and fails for
one without a case: a new command adds its cases here. A few cases run the real console
script in a subprocess, to prove what a user sees there too.
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import os
import random
import re
import shlex
import shutil
import socket
import subprocess
import sys
import tomllib
import traceback
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import typer
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench.cli import app, main
from tests.ports import quiet_port

REPO = Path(__file__).resolve().parents[1]
RECORDINGS = REPO / "recordings"
STAND_CSV = REPO / "tests" / "trials" / "stand_csv"
PAPER_TOML = REPO / "bench" / "vehicles" / "paper.toml"
DEFAULT_SPEC = REPO / "sweeps" / "default.toml"
REPO_STORE = REPO / "calibrations" / "rotor"


# --- running a command ----------------------------------------------------------------------
@dataclass(frozen=True)
class Ran:
    status: int | str  # the exit status, or "traceback"
    out: str
    err: str
    warnings: tuple[str, ...]

    @property
    def lines(self) -> list[str]:
        return self.err.strip().splitlines()


def bench(*args: str) -> Ran:
    """``bench ARGS`` in this process: status, stdout, stderr, and any warning Python would print."""
    out, err = io.StringIO(), io.StringIO()
    with (
        warnings.catch_warnings(record=True) as caught,
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
    ):
        warnings.simplefilter("default")  # what the console shows: Python's default filters
        for quiet in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", quiet)
        status: int | str
        try:
            main(list(args))
            status = 0
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
        except BaseException:
            status = "traceback"
            err.write(traceback.format_exc())
    return Ran(status, out.getvalue(), err.getvalue(), tuple(str(w.message) for w in caught))


def assert_one_line_error(ran: Ran, fragments: tuple[str, ...] = (), status: int = 2) -> str:
    """The checks every case shares; returns the error line."""
    assert "Traceback" not in ran.err + ran.out, ran.err
    assert ran.status == status, (ran.status, ran.err, ran.out[-500:])
    assert not ran.warnings, ran.warnings
    lines = ran.lines
    assert len(lines) == 1, ran.err
    line = lines[0]
    assert line.startswith("error: "), line
    assert len(line) <= 700, f"an error line of {len(line)} characters: {line[:200]}..."
    assert not re.search(r"\d{25}", line), f"a huge number in the message: {line[:200]}"
    for fragment in fragments:
        assert fragment.lower() in line.lower(), (fragment, line)
    return line


# --- the bad files --------------------------------------------------------------------------
def _flip_high_bit(data: bytes, at: int) -> bytes:
    """``data`` with bit 7 of the byte at ``at`` flipped: an ASCII text is no longer UTF-8."""
    out = bytearray(data)
    out[at] ^= 0x80
    return bytes(out)


def _flip_bytes(data: bytes, start: int, count: int) -> bytes:
    out = bytearray(data)
    for i in range(start, start + count):
        out[i] ^= 0xFF
    return bytes(out)


def _csv_with_thrust(cell: str) -> str:
    """The RCbenchmark step log with the thrust of its 1600 us row replaced by ``cell``."""
    lines = (STAND_CSV / "rcb_steps_gf.csv").read_text(encoding="utf-8").splitlines()
    row = lines[5].split(",")
    row[5] = cell
    lines[5] = ",".join(row)
    return "\n".join(lines) + "\n"


def make_bad_files(root: Path) -> None:
    """The corpus's files: missing, empty, a folder, random bytes, truncated, bit-flipped, non-UTF-8 ..."""
    rng = random.Random(16)
    (root / "adir").mkdir()
    (root / "afile").write_text("a regular file\n")
    for name in ("empty.toml", "empty.csv", "empty.mcap", "empty.params"):
        (root / name).write_bytes(b"")
    (root / "random.bin").write_bytes(bytes(rng.randrange(256) for _ in range(1024)))
    vehicle, spec = PAPER_TOML.read_bytes(), DEFAULT_SPEC.read_bytes()
    (root / "vehicle_nonutf8.toml").write_bytes(_flip_high_bit(vehicle, len(vehicle) // 2))
    (root / "vehicle_truncated.toml").write_bytes(vehicle[: vehicle.index(b"[rotor]") + 3])
    (root / "vehicle_cut.toml").write_bytes(vehicle[: vehicle.index(b"[rotor]")])  # parses, a table short
    (root / "spec_nonutf8.toml").write_bytes(_flip_high_bit(spec, len(spec) // 2))
    (root / "spec_truncated.toml").write_bytes(spec[: spec.index(b"[limits]") + 4])
    (root / "spec_unknown_key.toml").write_bytes(spec.replace(b"current_a_max", b"curent_a_max"))
    (root / "spec_typo_limit.toml").write_bytes(spec.replace(b"current_a_max = 45.0", b"current_a_max = 450.0"))
    csv = (STAND_CSV / "rcb_steps_gf.csv").read_bytes()
    (root / "csv_nonutf8.csv").write_bytes(_flip_high_bit(csv, len(csv) // 2))
    (root / "csv_header_only.csv").write_bytes(csv.splitlines(keepends=True)[0])
    (root / "csv_no_thrust.csv").write_bytes(csv.replace(b"Thrust (gf)", b"Pull (gf)"))
    (root / "csv_three_rows.csv").write_bytes(b"".join(csv.splitlines(keepends=True)[:4]))
    (root / "csv_5e5.csv").write_text(_csv_with_thrust("5e5"), encoding="utf-8")
    (root / "csv_1e308.csv").write_text(_csv_with_thrust("1e308"), encoding="utf-8")
    all_nan = "\n".join(
        ",".join("nan" if i == 5 else c for i, c in enumerate(line.split(",")))
        for line in csv.decode("utf-8").splitlines()[1:]
    )
    (root / "csv_all_nan.csv").write_text(csv.decode("utf-8").splitlines()[0] + "\n" + all_nan + "\n")
    hover, sweep = (RECORDINGS / "hover.mcap").read_bytes(), (RECORDINGS / "stand_sweep.mcap").read_bytes()
    (root / "hover_truncated.mcap").write_bytes(hover[: len(hover) * 3 // 4])
    (root / "hover_flipped.mcap").write_bytes(_flip_bytes(hover, len(hover) // 2, 200))
    (root / "sweep_flipped.mcap").write_bytes(_flip_bytes(sweep, len(sweep) // 2, 200))
    (root / "random.mcap").write_bytes((root / "random.bin").read_bytes())
    params = (REPO / "firmware_params" / "morphing_quad.params").read_bytes()
    (root / "params_nonutf8.params").write_bytes(_flip_high_bit(params, len(params) // 2))
    (root / "params_bad_line.params").write_text("1\t1\tMQ_MASS\n")
    # calibration stores (BENCH_CALIBRATION_DIR) in bad states
    (root / "store_file").write_text("not a folder\n")
    for name in ("store_damaged", "store_bad_pointer", "store_current_bad", "store_rejected", "store_implausible"):
        shutil.copytree(REPO_STORE, root / name)
    record = (REPO_STORE / "paper-eq23.toml").read_bytes()
    (root / "store_damaged" / "zz-damaged.toml").write_bytes(_flip_high_bit(record, len(record) // 2))
    (root / "store_bad_pointer" / "current.toml").write_bytes(b'record = "\xff.toml"\n')
    (root / "store_current_bad" / "zz-damaged.toml").write_bytes(_flip_high_bit(record, len(record) // 2))
    (root / "store_current_bad" / "current.toml").write_text('record = "zz-damaged.toml"\n')
    (root / "store_rejected" / "rej.toml").write_bytes(
        record.replace(b'name = "paper-eq23"', b'name = "rej"\nstatus = "rejected"\nrejected_because = ["R^2 = -1.4"]')
    )
    (root / "store_implausible" / "huge.toml").write_bytes(
        record.replace(b"gamma_w_per_n1_5 = 8.9", b"gamma_w_per_n1_5 = 1e300")
    )
    # data folders of `bench serve` in bad states: a damaged job history, one another service owns
    for name, content in (
        ("history_empty", b""),
        ("history_foreign", b"not a database\n" * 64),
        ("history_damaged", b"SQLite format 3\x00" + bytes(range(256)) * 16),
    ):
        (root / name).mkdir()
        (root / name / "jobs.sqlite").write_bytes(content)
    (root / "locked").mkdir()
    _hold_lock(root / "locked", port=8765)


#: open files whose flock stands for a running `bench serve` on a data folder (held for the module)
_HELD_LOCKS: list[int] = []


def _hold_lock(data: Path, port: int) -> None:
    """``data`` owned as a running ``bench serve`` owns it: an flock on ``service.lock`` saying who."""
    import fcntl
    import json

    fd = os.open(data / "service.lock", os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.write(fd, json.dumps({"pid": os.getpid(), "host": "127.0.0.1", "port": port, "since": "now"}).encode())
    _HELD_LOCKS.append(fd)


@pytest.fixture(scope="module")
def bad(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("bad")
    make_bad_files(root)
    return root


@pytest.fixture(scope="module")
def ports() -> Iterator[dict[str, object]]:
    """A UDP port in use, a port nobody listens or sends on, and a pty nobody answers on."""
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    closed = quiet_port()
    master, slave = os.openpty()
    try:
        yield {"busy": busy.getsockname()[1], "closed": closed, "pty": os.ttyname(slave)}
    finally:
        busy.close()
        os.close(master)
        os.close(slave)


@dataclass
class Env:
    """Where a case runs: its own working folder and calibration store (a copy of the repository's)."""

    work: Path
    store: Path
    monkeypatch: pytest.MonkeyPatch
    values: dict[str, object] = field(default_factory=dict)


@pytest.fixture
def env(tmp_path: Path, bad: Path, ports: dict[str, object], monkeypatch: pytest.MonkeyPatch) -> Env:
    work, store = tmp_path / "work", tmp_path / "store"
    work.mkdir()
    shutil.copytree(REPO_STORE, store)
    monkeypatch.chdir(work)
    monkeypatch.setenv("BENCH_CALIBRATION_DIR", str(store))
    for name in ("BENCH_STAND", "BENCH_ARMS"):
        monkeypatch.delenv(name, raising=False)
    values = {"bad": bad, "rec": RECORDINGS, "csv": STAND_CSV, "spec": DEFAULT_SPEC, **ports}
    return Env(work, store, monkeypatch, values)


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (or the file itself), by relative name."""
    if folder.is_file():
        return {"": folder.read_bytes()}
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# --- the corpus -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """``bench ARGS`` (``{bad}``, ``{rec}``, ``{csv}``, ``{spec}``, ``{busy}``, ``{closed}``, ``{pty}``
    filled in) must fail with ``status`` and one line holding every fragment."""

    line: str
    fragments: tuple[str, ...] = ()
    status: int = 2
    #: paths (relative to the working folder) that must not exist afterwards
    absent: tuple[str, ...] = ()
    #: BENCH_CALIBRATION_DIR for this case (a name under {bad}), instead of a clean copy
    store: str | None = None
    #: the case may add a *rejected* record to the store (a fit the quality gates refused)
    rejects: bool = False

    def args(self, values: dict[str, object]) -> list[str]:
        return [a.format_map(values) for a in shlex.split(self.line)]

    @property
    def id(self) -> str:
        return self.line


def C(line: str, *fragments: str, **kw: object) -> Case:
    return Case(line, fragments, **kw)  # type: ignore[arg-type]


#: connection strings no device takes, each with what its error must say
BAD_CONNECTIONS = (
    ("''", "empty connection string"),
    ("bogus://x", "unknown scheme"),
    ("udpin:127.0.0.1:14550", "write udpin://"),
    ("serial://", "needs a path"),
    ("'sim://?seed=abc'", "seed"),
    ("'sim://?seed=-1'", "seed"),
    ("'sim://?seed=" + "9" * 300 + "'", "seed"),
    ("'sim://?a=1&&&=='", "sim://"),
    ("replay://{bad}/random.mcap", "not an MCAP"),
    ("replay://{bad}/missing.mcap", "missing.mcap"),
    ("'" + "x" * 400 + "://y'", "unknown scheme"),
)

CORPUS: list[Case] = [
    # demo
    C("paper-grid --payload-mass nan", "--payload-mass"),
    C("paper-grid --payload-mass -1", "--payload-mass"),
    C("paper-grid --payload-mass 1e300", "--payload-mass"),
    C("paper-grid --payload-mass abc", "--payload-mass"),
    C("paper-grid --payload-mass 3.5", "--payload-mass: must be <= 3 kg"),
    C("paper-grid --payload-mass 3", "cannot be carried", "diag 20 cm"),
    C("paper-grid --vehicle {bad}/missing.toml", "missing.toml", "cannot read"),
    C("paper-grid --vehicle {bad}/adir", "is a directory"),
    C("paper-grid --vehicle {bad}/empty.toml", "body"),
    C("paper-grid --vehicle {bad}/random.bin", "not UTF-8"),
    C("paper-grid --vehicle {bad}/vehicle_nonutf8.toml", "not UTF-8"),
    C("paper-grid --vehicle {bad}/vehicle_truncated.toml", "not valid TOML"),
    C("paper-grid --vehicle {bad}/vehicle_cut.toml", "rotor"),
    C("paper-grid", "zz-damaged.toml", store="store_current_bad"),
    C("paper-grid", "current.toml", store="store_bad_pointer"),
    C("paper-grid", "not a folder", store="store_file"),
    # morphology
    C("morphology --payload-mass nan", "--payload-mass"),
    C("morphology --payload-mass inf", "--payload-mass"),
    C("morphology --payload-mass -0.5", "--payload-mass"),
    C("morphology --payload-mass 1e300", "--payload-mass"),
    C("morphology --payload-mass 1 --payload-at nan 0", "--payload-at"),
    C("morphology --payload-mass 1 --payload-at 1e200 0", "--payload-at"),
    C("morphology --payload-mass 1 --payload-at 0.1", "--payload-at"),
    C("morphology --method newton", "--method"),
    C("morphology --theta-deg nan 0 0 0", "finite"),
    C("morphology --theta-deg 100 0 0 0", "outside the travel"),
    C("morphology --theta-deg 1e300 0 0 0", "outside the travel"),
    C("morphology --theta-deg 90 0 0 0", "apart"),
    C("morphology --payload-mass 1 --payload-at 0.3 0.3 --theta-deg 45 45 45 45", "rotor 3", "would need"),
    C("morphology --payload-mass 3 --payload-at 0.3 0", "at every morphology"),
    C("morphology --payload-mass 3 --payload-at 0.3 0 --method paper", "at every morphology"),
    C("morphology --payload-mass 10", "--payload-mass: must be <= 3 kg"),
    C("morphology --payload-mass 3 --payload-at 0.1344 0.1344 --method paper", "paper method", "cannot fly"),
    C("morphology --vehicle {bad}/vehicle_nonutf8.toml", "not UTF-8"),
    C("morphology --vehicle {bad}/random.bin", "not UTF-8"),
    C("morphology --vehicle {bad}/adir", "is a directory"),
    C("morphology", "zz-damaged.toml", store="store_current_bad"),
    # info, recover
    C("info {bad}/missing.mcap", "No such file"),
    C("info {bad}/empty.mcap", "empty"),
    C("info {bad}/adir", "adir"),
    C("info {bad}/random.mcap", "not an MCAP"),
    C("info {bad}/vehicle_nonutf8.toml", "not an MCAP"),
    C("info {bad}/hover_truncated.mcap", "truncated", "bench recover"),
    C("info {bad}/hover_flipped.mcap", "messages unreadable", "byte", "bench recover"),
    C("info {bad}/sweep_flipped.mcap", "damaged chunk", "bench recover"),
    C("recover {bad}/missing.mcap -o out.mcap", "No such file", absent=("out.mcap",)),
    C("recover {bad}/random.mcap -o out.mcap", "not an MCAP", absent=("out.mcap",)),
    C("recover {bad}/empty.mcap -o out.mcap", "empty", absent=("out.mcap",)),
    C("recover {rec}/hover.mcap -o {bad}/adir", "adir"),
    C("recover {rec}/hover.mcap -o nowhere/x.mcap", "No such file", absent=("nowhere",)),
    C("recover {rec}/hover.mcap -o {rec}/hover.mcap", "refusing"),
    C("recover {rec}/hover.mcap", "--output"),
    # sim
    C("sim --lockstep nan", "--lockstep"),
    C("sim --lockstep -1", "--lockstep"),
    C("sim --lockstep 1e9", "--lockstep"),
    C("sim --lockstep 1 --payload-mass nan", "--payload-mass"),
    C("sim --lockstep 1 --payload-at 5 0 --payload-mass 1", "--payload-at"),
    C("sim --lockstep 1 --seed -1", "seed"),
    C("sim --lockstep 1 --vehicle blimp", "blimp"),
    C("sim --lockstep 1 --controller pid", "pid"),
    C("sim --lockstep 1 --params {bad}/missing.params", "missing.params"),
    C("sim --lockstep 1 --params {bad}/params_nonutf8.params", "params_nonutf8.params"),
    C("sim --lockstep 1 --params {bad}/random.bin", "random.bin"),
    C("sim --lockstep 1 --params {bad}/params_bad_line.params", "params_bad_line.params"),
    C("sim --lockstep 1 --record {bad}/adir", "adir"),
    C("sim --lockstep 1 --mavlink udpout://127.0.0.1:14540", "--lockstep"),
    C("sim --speed nan", "speed"),
    C("sim --speed 0", "speed"),
    C("sim --speed 1e9", "speed"),
    C("sim --pickup-mass 1 --pickup-at 5 0", "--pickup-at"),
    C("sim --mavlink udpin:127.0.0.1:14550", "write udpin://"),
    C("sim --mavlink tcp://127.0.0.1:5760", "tcp:// is not accepted"),
    C("sim --mavlink udpin://127.0.0.1", "HOST:PORT"),
    C("sim --mavlink udpin://127.0.0.1:0", "out of range"),
    C("sim --mavlink udpin://127.0.0.1:99999", "out of range"),
    C("sim --mavlink udpin://127.0.0.1:{busy}", "in use"),
    C("sim --mavlink ''", "empty connection string"),
    C("sim --dxl-link {bad}/nowhere/x", "cannot make the link"),
    C("sim --dxl-link {bad}/afile", "not a symlink"),
    C("sim --stand-link {bad}/adir", "not a symlink"),
    C("sim --dxl-link {bad}/x --vehicle fixed", "--vehicle morphing"),
    # trial
    C("trial hover -o x.mcap --seed -1", "seed", absent=("x.mcap",)),
    C("trial hover -o x.mcap --seed " + "9" * 40, "seed", absent=("x.mcap",)),
    C("trial hover -o {bad}/adir", "adir"),
    C("trial hover -o nowhere/x.mcap", "No such file", absent=("nowhere",)),
    C("trial hover {bad}/missing.toml -o x.mcap", "missing.toml", "cannot read", absent=("x.mcap",)),
    C("trial hover {bad}/random.bin -o x.mcap", "not UTF-8", absent=("x.mcap",)),
    C("trial hover {bad}/vehicle_truncated.toml -o x.mcap", "not valid TOML", absent=("x.mcap",)),
    # a bad value from a flag is named as the flag, one from the file as the file's key
    C("trial hover hover_offset --payload-mass 5 -o x.mcap", "--payload-mass: must be <= 3 kg", absent=("x.mcap",)),
    C("trial hover -o x.mcap --payload-mass nan", "--payload-mass:", absent=("x.mcap",)),
    C("trial hover -o x.mcap --payload-mass 1e300", "--payload-mass:", absent=("x.mcap",)),
    C("trial hover -o x.mcap --payload-at 0 5", "--payload-at[1]:", absent=("x.mcap",)),
    C("trial hover -o x.mcap --duration -1", "--duration:", absent=("x.mcap",)),
    C("trial hover -o x.mcap --live=tv", "--live tv", "spawn, web", absent=("x.mcap",)),
    C("trial hover -o x.mcap --live web --live-port 0", "--live-port 0", absent=("x.mcap",)),
    C("trial hover -o x.mcap --live web --live-port 99999", "--live-port 99999", absent=("x.mcap",)),
    C("trial hover -o x.mcap --live-save nowhere/live.rrd", "nowhere", absent=("x.mcap", "nowhere")),
    C("companion --live web", "--record"),
    C("trial hover -o x.mcap --vehicle blimp", "vehicle must be one of", absent=("x.mcap",)),
    C("trial grasp -o x.mcap --connect udpin:127.0.0.1:14540", "udpin://", absent=("x.mcap",)),
    C("trial hover -o x.mcap --arms serial:///tmp/x", "go with --connect", absent=("x.mcap",)),
    C("trial hover -o x.mcap --connect udpin://127.0.0.1:1 --arms bogus://x", "unknown scheme", absent=("x.mcap",)),
    C("trial grasp -o x.mcap --seed -5", "seed", absent=("x.mcap",)),
    C("trial grasp -o {bad}/adir", "adir"),
    C("trial grasp --seed abc -o x.mcap", "--seed", absent=("x.mcap",)),
    # companion (each refused before any link opens)
    C("companion --mode wrong", "--mode must be one of"),
    C("companion --mode fixed --arms serial:///tmp/x", "no arm servos"),
    C("companion --mode adaptive", "needs the arm servos"),
    C("companion --mode fixed --duration nan", "--duration"),
    C("companion --mode fixed --timeout 1e300", "--timeout"),
    C("companion --mode fixed --vehicle udpin:127.0.0.1:14541", "write udpin://"),
    C("companion --arms {bad}/missing", "missing"),
    C("companion --mode fixed --record {bad}/adir", "adir"),
    # sweep (refused before any flight or output folder)
    C("sweep {bad}/missing.toml -o out", "missing.toml", "cannot read", absent=("out",)),
    C("sweep {bad}/random.bin -o out", "not UTF-8", absent=("out",)),
    C("sweep {bad}/vehicle_truncated.toml -o out", "not valid TOML", absent=("out",)),
    C("sweep --workers 0 -o out", "--workers", absent=("out",)),
    C("sweep --workers abc -o out", "--workers", absent=("out",)),
    C("sweep -o {bad}/afile", "afile"),
    # mismatch (refused before any flight)
    C("mismatch --plants {bad}/missing.toml", "--plants", "missing.toml", "cannot read"),
    C("mismatch --plants {bad}/vehicle_truncated.toml", "--plants", "not valid TOML"),
    C("mismatch --plants no_such_plant", "no_such_plant"),
    C("mismatch --seed -1", "--seed"),
    C("mismatch -o {bad}/afile", "afile"),
    # showcase
    C("showcase --out {bad}/afile", "not a folder"),
    C("demo --out {bad}/afile", "not a folder"),
    # replay
    C("replay {bad}/missing.mcap --save x.rrd", "missing.mcap", absent=("x.rrd",)),
    # import, estimate (PX4 ULogs; tests/telemetry/test_ulog.py has the damaged and cut logs)
    C("import {bad}/random.bin -o x.mcap", "random.bin", "not a PX4 ULog", absent=("x.mcap",)),
    C("import {bad}/missing.ulg -o x.mcap", "missing.ulg", "cannot read", absent=("x.mcap",)),
    C("import {bad}/adir -o x.mcap", "adir", "cannot read", absent=("x.mcap",)),
    C("import {bad}/empty.mcap -o x.mcap", "empty", absent=("x.mcap",)),
    C("estimate {bad}/random.mcap", "not an MCAP"),
    C("estimate {bad}/missing.ulg", "missing.ulg", "cannot read"),
    C("estimate {bad}/empty.mcap", "empty"),
    C("replay {bad}/random.mcap --save x.rrd", "not an MCAP", absent=("x.rrd",)),
    C("replay {bad}/empty.mcap --save x.rrd", "empty.mcap", absent=("x.rrd",)),
    C("replay {rec}/hover.mcap {rec}/hover.mcap {rec}/hover.mcap --save x.rrd", "not 3", absent=("x.rrd",)),
    C("replay {rec}/hover.mcap --blueprint nope --save x.rrd", "unknown dashboard", absent=("x.rrd",)),
    C("replay {rec}/hover.mcap --align nope --save x.rrd", "no event 'nope'", absent=("x.rrd",)),
    C("replay {rec}/hover.mcap --web-host 0.0.0.0 --save x.rrd", "--web-host goes with --web", absent=("x.rrd",)),
    C("replay {rec}/hover.mcap --web --web-port 70000", "--web-port"),
    C("replay {rec}/hover.mcap --web --web-port 0", "--web-port"),
    # params
    C("params pull --timeout nan", "--timeout"),
    C("params pull --timeout 0", "--timeout"),
    C("params pull --timeout 1e9", "--timeout"),
    C("params pull --connect sim://", "sim:// is not accepted"),
    C("params pull --connect bogus://x", "unknown scheme"),
    C("params pull --connect tcp://127.0.0.1", "HOST:PORT"),
    C("params pull --connect tcp://127.0.0.1:{closed} --timeout 1", "Connection refused"),
    C("params pull p.params --connect udpin://127.0.0.1:{closed} --timeout 0.2", "heartbeat", absent=("p.params",)),
    C("params push {bad}/missing.params", "missing.params"),
    C("params push {bad}/empty.params", "no parameters"),
    C("params push {bad}/adir", "adir"),
    C("params push {bad}/random.bin", "random.bin"),
    C("params push {bad}/params_nonutf8.params", "params_nonutf8.params"),
    C("params push {bad}/params_bad_line.params", "params_bad_line.params:1"),
    C("params push --retries -1", "--retries"),
    C("params push --retries 1000000000000", "--retries"),
    C("params push --timeout -1", "--timeout"),
    C("params push --connect replay://x.mcap", "replay:// is not accepted"),
    C("params diff {bad}/random.bin", "random.bin"),
    C("params diff {bad}/empty.params", "no parameters"),
    C("params diff --timeout inf", "--timeout"),
    C("params diff --connect 'udpout://h:1?x=1'", "unknown option"),
    C("params generate -o {bad}/adir", "adir"),
    C("params generate -o nowhere/x.params", "No such file", absent=("nowhere",)),
    C("params generate --check -o {bad}/random.bin", "random.bin"),
    C("params generate --check -o {bad}/missing.params", "missing.params"),
    # arms
    C("arms scan -c 'sim://?bogus=1'", "unknown option bogus"),
    C("arms scan -c 'sim://?drop=2'", "drop"),
    C("arms scan -c 'sim://?seed=-1'", "seed"),
    C("arms scan -c 'serial:///dev/null?colour=red'", "unknown option colour"),
    C("arms scan -c 'serial:///dev/null?baud=0'", "baud"),
    C("arms scan -c replay://{rec}/hover.mcap", "replay:// is not accepted"),
    C("arms status -c '{bad}/nowhere/tty?calibration=reference'", "nowhere"),
    # real servos with no calibrations/arms.toml in the project folder (here: an empty one)
    C("arms status -c {bad}/nowhere/tty", "no arm calibration", "calibration=reference"),
    C("arms status -c 'sim://?retries=-1'", "retries"),
    C("arms status -c 'sim://?latency_ms=nan'", "latency_ms"),
    C("arms status -c 'sim://?calibration={bad}/vehicle_nonutf8.toml'", "not UTF-8"),
    C("arms status -c 'sim://?calibration={bad}/adir'", "is a directory"),
    C("arms status -c 'sim://?calibration={bad}/missing.toml'", "missing.toml"),
    C("arms status -c replay://{bad}/random.mcap", "not an MCAP"),
    C("arms status -c replay://{rec}/stand_sweep.mcap", "no /arms/state"),
    C("arms status -c 'replay://{rec}/hover.mcap?speed=nan'", "speed"),
    C("arms move 1 2 3", "four angles"),
    C("arms move 1 2 3 nan", "not finite"),
    C("arms move 1 2 3 4 --timeout-s nan", "--timeout-s"),
    C("arms move 1 2 3 4 --timeout-s -1", "--timeout-s"),
    C("arms move 1 2 3 4 --timeout-s 1e9", "--timeout-s"),
    C("arms move 1 2 3 4 -c replay://{rec}/hover.mcap", "replay:// is not accepted"),
    C("arms move a b c d", "theta_deg"),
    C("arms torque maybe", "maybe"),
    C("arms torque on -c replay://{rec}/hover.mcap", "replay:// is not accepted"),
    C("arms torque off -c 'sim://?garbage=-0.1'", "garbage"),
    C("arms reboot 999", "servo id"),
    C("arms reboot -- -1", "servo id"),
    C("arms reboot abc", "servo_id"),
    C("arms reboot 1 -c replay://{rec}/hover.mcap", "replay:// is not accepted"),
    # calibrate
    C("calibrate --settle nan --from-csv {csv}/rcb_steps_gf.csv -o out", "--settle", absent=("out",)),
    C("calibrate --settle -1 --from-csv {csv}/rcb_steps_gf.csv -o out", "--settle", absent=("out",)),
    C("calibrate --min-thrust nan -o out", "--min-thrust", absent=("out",)),
    C("calibrate --min-thrust -1 -o out", "--min-thrust", absent=("out",)),
    C("calibrate --min-thrust 1e9 -o out", "--min-thrust", absent=("out",)),
    C("calibrate --spec {bad}/missing.toml -o out", "missing.toml", absent=("out",)),
    C("calibrate --spec {bad}/adir -o out", "is a directory", absent=("out",)),
    C("calibrate --spec {bad}/empty.toml -o out", "steps.throttle_us", absent=("out",)),
    C("calibrate --spec {bad}/random.bin -o out", "not UTF-8", absent=("out",)),
    C("calibrate --spec {bad}/spec_nonutf8.toml -o out", "not UTF-8", absent=("out",)),
    C("calibrate --spec {bad}/spec_truncated.toml -o out", "not valid TOML", absent=("out",)),
    C("calibrate --spec {bad}/spec_unknown_key.toml -o out", "limits.curent_a_max", absent=("out",)),
    C("calibrate --spec {bad}/spec_typo_limit.toml -o out", "limits.current_a_max", "55", absent=("out",)),
    C("calibrate --from-csv {bad}/missing.csv -o out", "missing.csv", absent=("out",)),
    C("calibrate --from-csv {bad}/empty.csv -o out", "no data rows", absent=("out",)),
    C("calibrate --from-csv {bad}/adir -o out", "adir", absent=("out",)),
    C("calibrate --from-csv {bad}/random.bin -o out", "not a text CSV", absent=("out",)),
    C("calibrate --from-csv {bad}/csv_nonutf8.csv -o out", "not a text CSV", absent=("out",)),
    C("calibrate --from-csv {bad}/csv_header_only.csv -o out", "no data rows", absent=("out",)),
    C("calibrate --from-csv {bad}/csv_no_thrust.csv -o out", "no thrust column", absent=("out",)),
    C("calibrate --from-csv {bad}/csv_three_rows.csv -o out", "point", absent=("out",)),
    C("calibrate --from-csv {bad}/csv_all_nan.csv -o out", "no row holds numbers", absent=("out",)),
    C("calibrate --from-csv {bad}/csv_5e5.csv -o out", "fit rejected", "R^2", "gamma", "plateau 4", rejects=True),
    C("calibrate --from-csv {bad}/csv_1e308.csv -o out", "fit rejected", "plateau 4", rejects=True),
    C("calibrate --from-csv {csv}/rcb_steps_gf.csv -c sim:// -o out", "--from-csv", absent=("out",)),
    C("calibrate --from-csv {csv}/rcb_steps_gf.csv -o {bad}/afile", "not a folder"),
    C("calibrate --from-csv {csv}/rcb_steps_gf.csv -o /proc/no/such", "cannot create"),
    C("calibrate --from-csv {csv}/rcb_steps_gf.csv -o out", "not a folder", store="store_file", absent=("out",)),
    C("calibrate --backend replay -o out", "--recording", absent=("out",)),
    C("calibrate --recording {bad}/random.mcap -o out", "not an MCAP", absent=("out",)),
    C("calibrate --recording {bad}/missing.mcap -o out", "missing.mcap", absent=("out",)),
    C("calibrate --recording {rec}/hover.mcap -o out", "no /stand/sample", absent=("out",)),
    C("calibrate --recording {rec}/stand_sweep.mcap --spec {spec} -o out", "differs", "leave out --spec"),
    C("calibrate --backend sim -c serial:///dev/null -o out", "conflicts", absent=("out",)),
    C("calibrate -c udpin://127.0.0.1:1 -o out", "udpin:// is not accepted", absent=("out",)),
    C("calibrate -c 'sim://?gamma=nan' -o out", "gamma"),
    C("calibrate -c 'sim://?fault=meteor' -o out", "fault kind"),
    C("calibrate -c 'sim://?fault=overcurrent&fault_magnitude=nan' -o out", "fault_magnitude"),
    C("calibrate -c 'sim://?fault=drop&fault_magnitude=2' -o out", "fault_magnitude"),
    C("calibrate -c 'sim://?fault=stuck&fault_at_s=-1' -o out", "fault_at_s"),
    # stand
    C("stand identify -c {bad}/nowhere/tty", "nowhere"),
    C("stand identify -c 'serial:///dev/null?baud=1e9'", "baud"),
    C("stand identify -c replay://{rec}/hover.mcap", "no /stand/sample"),
    C("stand identify -c 'replay://{rec}/stand_sweep.mcap?timing=slow'", "timing"),
    C("stand identify -c 'sim://?time_scale=1e9'", "time_scale"),
    C("stand identify -c 'sim://?idle_w=-3'", "idle_w"),
    C("stand tare -c replay://{rec}/stand_sweep.mcap", "replay:// is not accepted"),
    C("stand tare -c 'sim://?gamma=1e400'", "gamma"),
    C("stand estop", "--connect"),
    C("stand estop -c sim://", "sim:// is not accepted"),
    C("stand estop -c {bad}/nowhere/tty", "cannot e-stop"),
    C("stand estop -c {pty}", "not confirmed"),
    C("stand estop -c '{pty}?baud=-5'", "baud"),
    C("stand monitor --seconds nan", "--seconds"),
    C("stand monitor --seconds 1e9", "--seconds"),
    C("stand monitor --rate 0", "--rate"),
    C("stand monitor --rate 100000", "--rate"),
    C("stand monitor -c 'replay://{rec}/stand_sweep.mcap?strict=1&x=2'", "unknown option x"),
    C("stand calibrations", "zz-damaged.toml", store="store_damaged"),
    C("stand calibrations", "not a folder", store="store_file"),
    C("stand calibrations", "current.toml", store="store_bad_pointer"),
    C("stand use nosuch", "nosuch.toml"),
    C("stand use rej", "rejected", store="store_rejected"),
    C("stand use huge", "gamma_w_per_n1_5", store="store_implausible"),
    C("stand use zz-damaged", "not UTF-8", store="store_damaged"),
    C("stand use paper-eq23", "not a folder", store="store_file"),
    C("stand sim --gamma nan", "gamma"),
    C("stand sim --gamma 0", "gamma"),
    C("stand sim --time-scale 1e9", "time_scale"),
    C("stand sim --seed -1", "seed"),
    C("stand sim --link {bad}/nowhere/x", "cannot make the link"),
    C("stand sim --link {bad}/afile", "not a symlink"),
    # serve: refused at start, before anything listens
    C("serve --host 0.0.0.0 --data sd", "--token", absent=("sd",)),
    C("serve --port 0 --data sd", "--port", absent=("sd",)),
    C("serve --port 70000 --data sd", "--port", absent=("sd",)),
    C("serve --live-jobs -1 --data sd", "--live-jobs", absent=("sd",)),
    C("serve --backend bogus --data sd", "--backend", absent=("sd",)),
    C("serve --stand serial:///dev/x --data sd", "--stand goes with --backend hw", absent=("sd",)),
    C("serve --backend hw --stand bogus://x --data sd", "unknown scheme"),
    C("serve --token short --data sd", "--token", absent=("sd",)),
    C("serve --backend replay --recording {bad}/missing.mcap --data sd", "missing.mcap", absent=("sd",)),
    C("serve --data {bad}/afile", "not a folder"),
    C("serve --data {bad}/locked", "in use by another bench serve", f"pid {os.getpid()}", ":8765/"),
    C("serve --data {bad}/history_empty", "history_empty/jobs.sqlite is empty (0 bytes)", "--new-history"),
    C("serve --data {bad}/history_foreign", "history_foreign/jobs.sqlite is not a job history", "--new-history"),
    C("serve --data {bad}/history_damaged", "history_damaged/jobs.sqlite", "--new-history"),
]
#: every device command against every bad connection string
for _command in ("stand identify", "stand tare", "stand monitor", "arms status", "arms scan", "calibrate -o out"):
    for _connect, _fragment in BAD_CONNECTIONS:
        if _command in ("stand tare", "arms scan") and _connect.startswith("replay"):
            _fragment = "replay:// is not accepted"  # these commands drive a device: a recording is refused first
        CORPUS.append(C(f"{_command} -c {_connect}", _fragment, absent=("out",)))
for _connect, _fragment in BAD_CONNECTIONS[:6]:
    CORPUS.append(C(f"params pull --timeout 0.2 --connect {_connect}", _fragment))


def _command_of(args: list[str]) -> str:
    """The command path (``stand use``) an argument list starts with."""
    paths = set(command_paths())
    for n in (2, 1):
        if " ".join(args[:n]) in paths:
            return " ".join(args[:n])
    return args[0] if args else ""


@functools.cache
def command_paths() -> tuple[str, ...]:
    """Every leaf command of the Typer app, as typed (``demo``, ``stand use`` ...)."""
    out: list[str] = []

    def walk(group: object, prefix: str) -> None:
        for name, cmd in sorted(getattr(group, "commands", {}).items()):
            path = f"{prefix}{name}"
            if getattr(cmd, "commands", None):
                walk(cmd, path + " ")
            else:
                out.append(path)

    walk(typer.main.get_command(app), "")
    return tuple(out)


def run_case(case: Case, env: Env) -> Ran:
    """Run ``case`` and check everything the module docstring promises."""
    store = Path(str(env.values["bad"])) / case.store if case.store else env.store
    env.monkeypatch.setenv("BENCH_CALIBRATION_DIR", str(store))
    before = snapshot(store)
    ran = bench(*case.args(env.values))
    assert_one_line_error(ran, tuple(f.format_map(env.values) for f in case.fragments), case.status)
    after = snapshot(store)
    if case.rejects:  # a rejected record may join; nothing else may change
        added = set(after) - set(before)
        assert {k: after[k] for k in before} == before and added
        assert all(tomllib.loads(after[k].decode())["status"] == "rejected" for k in added)
    else:
        assert after == before, "the calibration store changed"
    for root in (env.work, env.values["bad"]):
        leftovers = [p for p in Path(str(root)).rglob("*.tmp")]
        assert not leftovers, f"half-written files left: {leftovers}"
    for name in case.absent:
        assert not (env.work / name).exists(), f"{name} was left behind"
    return ran


@pytest.mark.parametrize("case", CORPUS, ids=[c.id[:80] for c in CORPUS])
def test_bad_input_is_one_line_and_loses_nothing(case: Case, env: Env) -> None:
    run_case(case, env)


def test_every_command_has_bad_input_cases() -> None:
    covered = {_command_of(shlex.split(c.line)) for c in CORPUS}
    missing = sorted(set(command_paths()) - covered)
    assert not missing, (
        f"commands without a bad-input case: {', '.join(missing)}; add cases for them to CORPUS in "
        "tests/test_bad_input.py (bad files, numbers and connection strings, each with what the error must say)"
    )
    assert len(command_paths()) >= 24  # the walk found the tree


# --- every numeric field of the vehicle file and the sweep spec ------------------------------
#: TOML literals no number field of either file takes: not-a-number, infinities, far too big
#: or too negative, text, a boolean
BAD_TOML_VALUES = ("nan", "inf", "-inf", "1e300", "-1e300", '"12"', "true")


def numeric_fields(path: Path) -> list[tuple[str, str]]:
    """(table, key) of every number (not a list, not a flag) in a TOML file's tables."""
    doc = tomllib.loads(path.read_text(encoding="utf-8"))
    return [
        (table, key)
        for table, values in doc.items()
        if isinstance(values, dict)
        for key, value in values.items()
        if isinstance(value, (int, float)) and not isinstance(value, bool)
    ]


def with_field(text: str, table: str, key: str, literal: str) -> str:
    """``text`` with ``table.key`` set to the TOML ``literal`` (its comment kept)."""
    out, current, done = [], "", False
    for line in text.splitlines():
        header = re.match(r"\s*\[([^\]]+)\]", line)
        if header:
            current = header.group(1).strip()
        m = re.match(rf"(\s*{re.escape(key)}\s*=\s*)([^#]*?)(\s*(#.*)?)$", line)
        if current == table and m and not done:
            line, done = m.group(1) + literal + m.group(3), True
        out.append(line)
    assert done, (table, key)
    return "\n".join(out) + "\n"


VEHICLE_FIELDS = numeric_fields(PAPER_TOML)
SPEC_FIELDS = numeric_fields(DEFAULT_SPEC)


@pytest.mark.parametrize("value", BAD_TOML_VALUES)
@pytest.mark.parametrize(("table", "key"), VEHICLE_FIELDS, ids=[f"{t}.{k}" for t, k in VEHICLE_FIELDS])
def test_every_vehicle_field_refuses_bad_numbers(table: str, key: str, value: str, env: Env) -> None:
    path = env.work / "vehicle.toml"
    path.write_text(with_field(PAPER_TOML.read_text(encoding="utf-8"), table, key, value), encoding="utf-8")
    line = assert_one_line_error(bench("morphology", "--vehicle", str(path)))
    assert f"{table}.{key}" in line, line


@pytest.mark.parametrize("value", BAD_TOML_VALUES)
@pytest.mark.parametrize(("table", "key"), SPEC_FIELDS, ids=[f"{t}.{k}" for t, k in SPEC_FIELDS])
def test_every_sweep_spec_field_refuses_bad_numbers(table: str, key: str, value: str, env: Env) -> None:
    path = env.work / "sweep.toml"
    path.write_text(with_field(DEFAULT_SPEC.read_text(encoding="utf-8"), table, key, value), encoding="utf-8")
    before = snapshot(env.store)
    line = assert_one_line_error(bench("calibrate", "--spec", str(path), "-c", "sim://?time_scale=1000", "-o", "out"))
    # the field itself, or (a step level, the ramp against its own bounds) another key of its table
    assert re.search(rf"{re.escape(table)}\.\w+", line), line
    assert snapshot(env.store) == before and not (env.work / "out").exists()


# --- hypothesis: bad numbers for every numeric option and connection-string option ------------
@dataclass(frozen=True)
class Numeric:
    """``line`` with ``{v}`` for the number; valid values lie in [lo, hi] (open ends as given)."""

    line: str
    lo: float
    hi: float
    fragment: str
    lo_open: bool = False
    integer: bool = False

    def valid(self, v: float) -> bool:
        return (v > self.lo if self.lo_open else v >= self.lo) and v <= self.hi


NUMERIC_OPTIONS = (
    Numeric("demo --payload-mass {v}", 0, 3, "--payload-mass"),
    Numeric("morphology --payload-mass {v}", 0, 3, "--payload-mass"),
    Numeric("morphology --payload-mass 1 --payload-at {v} 0", -0.3, 0.3, "--payload-at"),
    # the travel, with the model's tolerance of 1e-9 rad at its ends
    Numeric("morphology --theta-deg {v} 45 45 45", -math.degrees(1e-9), 90 + math.degrees(1e-9), "arm 1"),
    Numeric("sim --lockstep {v}", 1, 600, "--lockstep"),
    Numeric("sim --lockstep 1 --payload-mass {v}", 0, 3, "--payload-mass"),
    Numeric("sim --speed {v}", 0.05, 50, "speed"),
    Numeric("sim --pickup-mass {v}", 0, 3, "--pickup-mass"),
    Numeric("sim --lockstep 1 --seed {v}", 0, 2**63 - 1, "seed", integer=True),
    Numeric("trial hover -o x.mcap --seed {v}", 0, 2**63 - 1, "seed", integer=True),
    Numeric("params pull --timeout {v}", 0, 600, "--timeout", lo_open=True),
    Numeric("params push --retries {v}", 0, 100, "--retries", integer=True),
    Numeric("arms move 1 2 3 4 --timeout-s {v}", 0, 600, "--timeout-s", lo_open=True),
    Numeric("arms reboot -- {v}", 0, 252, "servo id", integer=True),
    Numeric("calibrate --min-thrust {v} -o out", 0, 30, "--min-thrust"),
    Numeric("calibrate --from-csv {csv}/rcb_steps_gf.csv --settle {v} -o out", 0, 60, "--settle"),
    Numeric("stand monitor --seconds {v}", 0, 600, "--seconds", lo_open=True),
    Numeric("stand monitor --rate {v}", 1, 1000, "--rate", integer=True),
    Numeric("stand sim --gamma {v}", 0, 1000, "gamma", lo_open=True),
    Numeric("stand sim --time-scale {v}", 0, 1000, "time_scale", lo_open=True),
    Numeric("stand sim --seed {v}", 0, 2**63 - 1, "seed", integer=True),
)
#: numeric options of the sim:// connection strings (stand and arms)
SIM_OPTIONS = (
    Numeric("stand identify -c 'sim://?gamma={v}'", 0, 1000, "gamma", lo_open=True),
    Numeric("stand identify -c 'sim://?time_scale={v}'", 0, 1000, "time_scale", lo_open=True),
    Numeric("stand identify -c 'sim://?idle_w={v}'", 0, 1000, "idle_w"),
    Numeric("stand identify -c 'sim://?seed={v}'", 0, 2**63 - 1, "seed", integer=True),
    Numeric("stand identify -c 'sim://?fault=noise_burst&fault_at_s={v}'", 0, 86400, "fault_at_s"),
    Numeric("stand identify -c 'sim://?fault=noise_burst&fault_duration_s={v}'", 0, 86400, "fault_duration_s", True),
    Numeric("stand identify -c 'sim://?fault=overcurrent&fault_magnitude={v}'", 0, 1000, "fault_magnitude"),
    Numeric("stand identify -c 'sim://?fault=drop&fault_magnitude={v}'", 0, 1, "fault_magnitude"),
    Numeric("stand identify -c 'sim://?fault=hang&fault_at_throttle_us={v}'", 1000, 2000, "fault_at_throttle_us"),
    Numeric("arms status -c 'sim://?drop={v}'", 0, 1, "drop"),
    Numeric("arms status -c 'sim://?corrupt={v}'", 0, 1, "corrupt"),
    Numeric("arms status -c 'sim://?latency_ms={v}'", 0, 1000, "latency_ms"),
    Numeric("arms status -c 'sim://?retries={v}'", 0, 100, "retries", integer=True),
    Numeric("arms status -c 'sim://?seed={v}'", 0, 2**63 - 1, "seed", integer=True),
    Numeric("arms status -c 'sim://?baud={v}'", 1, 20_000_000, "baud", integer=True),
)


def bad_numbers(n: Numeric) -> st.SearchStrategy[str]:
    """Numbers ``n`` refuses, as typed: not-a-number, infinities, and finite ones outside its range."""
    if n.integer:
        outside = st.one_of(
            st.integers(max_value=int(n.lo) - 1), st.integers(min_value=int(n.hi) + 1, max_value=10**400)
        )
        return outside.map(str)
    finite = st.floats(allow_nan=False, allow_infinity=False).filter(lambda v: not n.valid(v))
    return st.one_of(st.sampled_from(["nan", "inf", "-inf", "1e400", "-1e400"]), finite.map(repr))


FAST = settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@FAST
@given(data=st.data())
@pytest.mark.parametrize("option", NUMERIC_OPTIONS + SIM_OPTIONS, ids=[o.line for o in NUMERIC_OPTIONS + SIM_OPTIONS])
def test_no_bad_number_is_accepted(option: Numeric, data: st.DataObject, env: Env) -> None:
    value = data.draw(bad_numbers(option), label="value")
    case = Case(option.line.replace("{v}", value), (option.fragment,), absent=("x.mcap", "out"))
    run_case(case, env)


def test_the_strategies_draw_only_bad_numbers() -> None:
    """The predicate the strategies filter by refuses the bounds it should and keeps the inside."""
    n = Numeric("x {v}", 0, 600, "x", lo_open=True)
    assert not n.valid(0.0) and not n.valid(-0.0) and n.valid(600.0) and not n.valid(600.0001)
    assert not n.valid(math.nan) and Numeric("x {v}", 0, 1, "x").valid(0.0)


# --- the real console script ------------------------------------------------------------------
def console(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("bench", path=str(Path(sys.executable).parent)) or "bench"
    return subprocess.run([exe, *args], capture_output=True, text=True, timeout=120, env={**os.environ, **(env or {})})


def test_the_console_script_prints_one_line_and_no_traceback(
    bad: Path, ports: dict[str, object], tmp_path: Path
) -> None:
    """What a user sees in a terminal: fd-level output included (pymavlink's prints, LAPACK's)."""
    store = tmp_path / "store"
    shutil.copytree(REPO_STORE, store)
    cases = [
        (["calibrate", "--from-csv", str(bad / "csv_1e308.csv"), "-o", str(tmp_path / "o")], "fit rejected"),
        (["params", "pull", "--connect", f"tcp://127.0.0.1:{ports['closed']}", "--timeout", "1"], "refused"),
        (["morphology", "--payload-mass", "3", "--payload-at", "0.1344", "0.1344", "--method", "paper"], "cannot fly"),
        (["info", str(bad / "sweep_flipped.mcap")], "damaged chunk"),
        (["stand", "bogus"], "No such command"),
    ]
    for args, fragment in cases:
        done = console(*args, env={"BENCH_CALIBRATION_DIR": str(store)})
        assert done.returncode == 2 and "Traceback" not in done.stderr, (args, done.stderr)
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and fragment in lines[0], (args, done.stderr)
        assert "sleeping" not in done.stdout and "DLASCL" not in done.stdout + done.stderr
