"""Where log records go (bench/logs.py): the bench's warnings on stderr, the libraries' in the log file,
everything on stderr with --verbose; and MAVSDK's C++ log routed into it, out of the terminal."""

from __future__ import annotations

import logging
import subprocess
import sys

import pytest

from bench import logs


@pytest.fixture
def log_file(tmp_path, monkeypatch):
    path = tmp_path / "state" / "bench.log"
    monkeypatch.setenv(logs.LOG_ENV, str(path))
    yield path
    root = logging.getLogger()
    for h in [h for h in root.handlers if getattr(h, "bench", False)]:
        root.removeHandler(h)
        h.close()


def test_by_default_the_libraries_go_to_the_file_and_the_bench_s_warnings_to_stderr(log_file, capsys):
    logs.setup(verbose=False)
    logging.getLogger("mavsdk").info("MAVLink: info: Armed (system_impl.cpp:390)")
    logging.getLogger("uvicorn.access").warning("GET / 200")
    logging.getLogger("bench.trials").warning("no calibration.png: matplotlib is not installed")
    err = capsys.readouterr().err
    assert err == "no calibration.png: matplotlib is not installed\n"
    text = log_file.read_text()  # its folder made on the first record
    assert "mavsdk INFO: MAVLink: info: Armed" in text and "GET / 200" in text and "no calibration.png" in text
    assert "\x1b[" not in text


def test_verbose_shows_every_logger_on_stderr_tagged(log_file, capsys):
    logs.setup(verbose=True)
    logs.setup(verbose=True)  # set up twice (a second command in one process): one copy of each line
    logging.getLogger("mavsdk").debug("Component Autopilot added.")
    err = capsys.readouterr().err
    assert err == "[mavsdk] DEBUG: Component Autopilot added.\n"


def test_an_unwritable_log_file_is_skipped_in_silence(tmp_path, monkeypatch, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv(logs.LOG_ENV, str(blocker / "bench.log"))  # its folder is a file
    try:
        logs.setup(verbose=False)
        logging.getLogger("mavsdk").info("x")
        logging.getLogger("bench.x").warning("still said")
        assert capsys.readouterr().err == "still said\n"
    finally:
        logs.setup(verbose=False)
        root = logging.getLogger()
        for h in [h for h in root.handlers if getattr(h, "bench", False)]:
            root.removeHandler(h)


def test_mavsdk_s_own_log_reaches_the_python_logger_not_the_terminal(tmp_path):
    """MAVSDK's C++ core logs on its own (it prints 'MAVSDK version: ...' at its first instance)."""
    code = (
        "import logging, sys\n"
        "records = []\n"
        "logging.getLogger('mavsdk').addHandler(logging.Handler())\n"
        "h = logging.getLogger('mavsdk').handlers[0]; h.emit = records.append\n"
        "logging.getLogger('mavsdk').setLevel(logging.DEBUG)\n"
        "from bench.devices.vehicle.hw import route_mavsdk_log\n"
        "route_mavsdk_log()\n"
        "from mavsdk.asyncio import Configuration, ComponentType, Mavsdk\n"
        "m = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))\n"
        "m.destroy()\n"
        "print(sum('MAVSDK version' in r.getMessage() for r in records))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "1", run.stdout
    assert "MAVSDK version" not in run.stderr


def test_a_stderr_closed_since_the_set_up_is_no_error(log_file, monkeypatch, capsys):
    """A test runner (click's CliRunner) swaps stderr for a buffer it closes after the command."""
    import io

    first = io.TextIOWrapper(io.BytesIO(), encoding="utf-8")  # as CliRunner's: flush() raises once closed
    monkeypatch.setattr(sys, "stderr", first)
    logs.setup(verbose=False)
    logging.getLogger("bench.x").warning("one")
    first.close()
    later = io.StringIO()
    monkeypatch.setattr(sys, "stderr", later)
    logging.getLogger("bench.x").warning("two")  # raised ValueError: I/O operation on closed file
    assert later.getvalue() == "two\n"
