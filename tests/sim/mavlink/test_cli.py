"""`bench sim` as a process, and `bench params pull|push|diff` and pymavlink against it."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time

import pytest

from bench.devices.uri import free_udp_port
from bench.devices.vehicle import param_codec
from bench.devices.vehicle.params_file import ParamEntry, read_params, write_params
from bench.sim.mavlink.param_table import FIRMWARE_PARAMS
from tests.ports import quiet_port

BENCH = [sys.executable, "-m", "bench.cli"]


def start_sim(*args: str) -> subprocess.Popen:
    proc = subprocess.Popen([*BENCH, "sim", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()  # blocks until the ready line (or EOF if it died)
    assert line.startswith("sim ready: mavlink "), (line, proc.stderr.read() if proc.poll() is not None else "")
    return proc


def stop_sim(proc: subprocess.Popen, sig: int = signal.SIGTERM) -> tuple[int, str, str]:
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=10)
    return proc.returncode, out, err


@pytest.fixture
def bench(monkeypatch, capsys):
    """Run ``bench ARGS`` in this process through the real entry point: (status, stdout, stderr)."""
    from bench.cli import main

    def run(*args: str) -> tuple[int, str, str]:
        monkeypatch.setattr(sys, "argv", ["bench", *args])
        capsys.readouterr()
        try:
            main()
            code = 0
        except SystemExit as exc:
            code = int(exc.code or 0)
        out, err = capsys.readouterr()
        return code, out, err

    return run


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_bench_sim_prints_one_ready_line_and_exits_cleanly(sig):
    port = free_udp_port()
    proc = start_sim("--mavlink", f"udpin://127.0.0.1:{port}", "--mavlink", f"udpout://127.0.0.1:{free_udp_port()}")
    time.sleep(0.3)
    assert proc.poll() is None
    code, rest, err = stop_sim(proc, sig)
    assert code == 0, err
    assert rest == ""  # the ready line was the only line on stdout
    assert "Traceback" not in err and "sim stopped" in err
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", port))  # the sim's port is free again


@pytest.mark.parametrize(
    "args, match",
    [
        (["--speed", "0"], "speed"),
        (["--mavlink", "tcp://1.2.3.4:5760"], "tcp:// is not accepted here"),
        (["--mavlink", "udpin://127.0.0.1"], "expected udpin://HOST:PORT"),
        (["--mavlink", "udpin://127.0.0.1:99999"], "out of range"),
        (["--mavlink", "udpin:127.0.0.1:14550"], "write udpin://127.0.0.1:14550"),
        (["--params", "no/such.params"], "cannot read"),
        (["--payload-mass", "-1"], "--payload-mass: must be >= 0 kg"),
        (["--pickup-at", "5", "0", "--pickup-mass", "1"], "--pickup-at[0]: must be <= 0.3 m"),
        (["--vehicle", "blimp"], "blimp"),
    ],
)
def test_bench_sim_bad_input_is_one_line_and_exit_2(bench, args, match):
    code, out, err = bench("sim", *args)
    assert code == 2, (out, err)
    assert match in err and len(err.strip().splitlines()) == 1
    assert out == ""


@pytest.fixture(scope="module")
def sim_port():
    """A `bench sim` sending to a free port where each test's client listens (as QGC on 14550)."""
    port = free_udp_port()
    proc = start_sim("--mavlink", f"udpout://127.0.0.1:{port}", "--seed", "3")
    yield port
    code, _out, err = stop_sim(proc)
    assert code == 0, err


def test_pymavlink_reads_the_whole_parameter_list(sim_port):
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{sim_port}", source_system=255, dialect="common")
    try:
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
        assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
        conn.mav.param_request_list_send(hb.get_srcSystem(), 1)
        got: dict[int, object] = {}
        deadline = time.monotonic() + 15
        count = None
        while time.monotonic() < deadline and (count is None or len(got) < count):
            msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
            if msg is not None:
                count = msg.param_count
                got[msg.param_index] = msg
    finally:
        conn.close()
    expected = {e.name: e for e in read_params(FIRMWARE_PARAMS)}
    assert count == len(expected) and sorted(got) == list(range(count))
    for msg in got.values():
        entry = expected[msg.param_id]
        assert msg.param_type == entry.type
        assert param_codec.same_value(param_codec.decode(msg.param_value, msg.param_type), entry.value, entry.type)


def test_params_pull_push_diff_against_the_running_sim(bench, sim_port, tmp_path):
    connect = ["--connect", f"udpin://127.0.0.1:{sim_port}"]
    firmware = {e.name: e for e in read_params(FIRMWARE_PARAMS)}
    pulled = tmp_path / "pulled.params"
    code, out, err = bench("params", "pull", str(pulled), *connect)
    assert code == 0, err
    assert f"pulled {len(firmware)} parameters" in out
    assert {e.name: e.value for e in read_params(pulled)} == pytest.approx(
        {name: e.value for name, e in firmware.items()}, rel=1e-6
    )

    code, out, err = bench("params", "diff", *connect)
    assert (code, "0 differences" in out) == (0, True), out + err

    trial = tmp_path / "trial.params"
    entries = dict(firmware)
    entries["MQ_MASS"] = ParamEntry("MQ_MASS", 2.3, 9)
    entries["COM_DL_LOSS_T"] = ParamEntry("COM_DL_LOSS_T", 20, 6)
    write_params(trial, entries.values())
    code, out, err = bench("params", "push", str(trial), *connect)
    assert code == 0, err
    assert f"pushed {len(entries)} parameters" in out and "all confirmed" in out

    code, out, err = bench("params", "diff", *connect)
    assert code == 1
    assert "MQ_MASS" in out and "COM_DL_LOSS_T" in out and "2 differences" in out
    assert bench("params", "diff", str(trial), *connect)[0] == 0

    bad = tmp_path / "bad.params"
    write_params(
        bad, [ParamEntry("MQ_MASS", -5.0, 9), ParamEntry("NOT_A_PARAM", 1.0, 9), ParamEntry("MPC_LAND_SPEED", 0.8, 9)]
    )
    code, out, err = bench("params", "push", str(bad), *connect, "--retries", "1")
    assert code == 2
    assert "MQ_MASS: refused" in err and "NOT_A_PARAM: no echo" in err
    assert "2 of 3 parameters" in err and "Traceback" not in err

    assert bench("params", "push", *connect)[0] == 0  # back to the firmware file
    assert bench("params", "diff", *connect)[0] == 0


def test_params_errors_are_one_line_and_exit_2(bench, tmp_path):
    code, _out, err = bench(
        "params",
        "pull",
        str(tmp_path / "x.params"),
        "--connect",
        f"udpin://127.0.0.1:{quiet_port()}",
        "--timeout",
        "1",
    )
    assert code == 2 and "no autopilot heartbeat" in err and len(err.strip().splitlines()) == 1
    broken = tmp_path / "broken.params"
    broken.write_text("1\t1\tMQ_MASS\n")
    code, _out, err = bench("params", "diff", str(broken), "--timeout", "1")
    assert code == 2 and "broken.params:1" in err
    code, _out, err = bench("params", "diff", "--connect", "bogus://x", "--timeout", "1")
    assert code == 2 and "unknown scheme" in err
    code, _out, err = bench("params", "push", "--connect", "udpin://127.0.0.1:1", "--timeout", "1", "--retries", "-1")
    assert code == 2 and "--retries" in err


def test_params_generate_writes_the_airframe_file_and_check_finds_a_changed_row(bench, tmp_path):
    out = tmp_path / "airframe.params"
    code, text, _err = bench("params", "generate", "-o", str(out))
    assert code == 0 and f"to {out}" in text
    # the generated rows are the committed file's rows, whatever the comment header says
    assert read_params(out) == read_params(FIRMWARE_PARAMS)
    code, text, _err = bench("params", "generate", "--check", "-o", str(out))
    assert code == 0 and "up to date" in text
    rows = [e if e.name != "MQ_MASS" else ParamEntry("MQ_MASS", 2.5, e.type) for e in read_params(out)]
    write_params(out, rows)
    code, text, _err = bench("params", "generate", "--check", "-o", str(out))
    assert code == 1 and "MQ_MASS" in text and "1 differences" in text
