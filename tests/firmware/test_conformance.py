"""One conformance suite, two stands: the Python twin and the stand's firmware on the emulated board.

Every case is the protocol document's (docs/stand-protocol.md): each command and its reply, every
error code, framing faults (checksum, garbage, over-long lines), the stream's sequence and rate,
the freshness bits, the latches and the watchdog. Both implementations run the same cases, so
neither can drift from the document without a failure naming it.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator

import pytest

from bench.devices.stand import protocol as p
from bench.sim.stand.avr import start_avr_stand
from bench.sim.stand.server import start_sim_stand
from tests.firmware.link import Link


@pytest.fixture(scope="module", params=["python", "avr"])
def stand(request: pytest.FixtureRequest) -> Iterator[Link]:
    if request.param == "avr":
        request.getfixturevalue("built_firmware")
        board = start_avr_stand(seed=3)
    else:
        board = start_sim_stand(seed=3)
    link = Link(board.port_path, request.param)
    try:
        yield link
    finally:
        link.close()
        board.close()


@pytest.fixture(autouse=True)
def clean(stand: Link) -> Iterator[None]:
    """Every case starts and ends with the motor off, no latch, no stream, default watchdog."""
    for cmd in (("STREAM", 0), ("THR", 1000), ("CLR",), ("WDT", 1000)):
        stand.ask(*cmd)
    yield
    for cmd in (("STREAM", 0), ("THR", 1000), ("CLR",), ("WDT", 1000)):
        stand.ask(*cmd)


def ok(r: p.Reply, command: str, n_fields: int | None = None) -> tuple[str, ...]:
    assert r.ok and r.command == command, r
    if n_fields is not None:
        assert len(r.fields) == n_fields, r
    return r.fields


def err(r: p.Reply, command: str, code: int) -> None:
    assert not r.ok and (r.command, r.code) == (command, code), r
    assert r.error_text == p.ERROR_TEXT[code] or code == p.ERR_CHECKSUM, r


# --- commands and replies (§ Host -> stand commands) -------------------------------------------
def test_id_names_protocol_1(stand: Link) -> None:
    vendor, model, serial_no, firmware, protocol = ok(stand.ask("ID"), "ID", 5)
    assert protocol == "1" and vendor and model and serial_no and firmware


def test_ping_and_stat(stand: Link) -> None:
    ok(stand.ask("PING"), "PING", 0)
    flags, throttle, rate, wdt = ok(stand.ask("STAT"), "STAT", 4)
    assert (int(flags, 16), int(throttle), int(rate), int(wdt)) == (0, 1000, 0, 1000)


@pytest.mark.parametrize(
    ("args", "code"),
    [
        (("999",), p.ERR_RANGE),
        (("2001",), p.ERR_RANGE),
        (("-5",), p.ERR_RANGE),
        (("abc",), p.ERR_ARGS),
        (("1500.5",), p.ERR_ARGS),
        ((" 1500",), p.ERR_ARGS),
        (("",), p.ERR_ARGS),
        ((), p.ERR_ARGS),
        (("1200", "1"), p.ERR_ARGS),
    ],
)
def test_thr_refuses(stand: Link, args: tuple[str, ...], code: int) -> None:
    err(stand.ask("THR", *args), "THR", code)


def test_thr_sets_the_output_and_stat_reports_it(stand: Link) -> None:
    assert ok(stand.ask("THR", 1234), "THR", 1) == ("1234",)
    flags, throttle, _, _ = ok(stand.ask("STAT"), "STAT", 4)
    assert int(throttle) == 1234 and int(flags, 16) & p.FLAG_RUNNING


def test_thr_above_thr_max_is_refused(stand: Link) -> None:
    ok(stand.ask("LIM", "THR_MAX", "1500"), "LIM")
    try:
        err(stand.ask("THR", 1501), "THR", p.ERR_RANGE)
        ok(stand.ask("THR", 1500), "THR")
    finally:
        stand.ask("THR", 1000)
        ok(stand.ask("LIM", "THR_MAX", "2000"), "LIM")


@pytest.mark.parametrize(
    ("cmd", "args", "code"),
    [
        ("STREAM", ("501",), p.ERR_RANGE),
        ("STREAM", ("-1",), p.ERR_RANGE),
        ("STREAM", ("x",), p.ERR_ARGS),
        ("WDT", ("49",), p.ERR_RANGE),
        ("WDT", ("10001",), p.ERR_RANGE),
        ("WDT", ("1e3",), p.ERR_ARGS),
        ("LIM", ("BOGUS", "1"), p.ERR_ARGS),
        ("LIM", ("CUR_MAX", "inf"), p.ERR_ARGS),
        ("LIM", ("CUR_MAX", "nan"), p.ERR_ARGS),
        ("LIM", ("CUR_MAX", "4O"), p.ERR_ARGS),
        ("LIM", ("CUR_MAX",), p.ERR_ARGS),
        ("LIM", ("CUR_MAX", "60.6"), p.ERR_RANGE),  # the stand's ceiling: 55 A + 10 %
        ("LIM", ("CUR_MAX", "0"), p.ERR_RANGE),
        ("LIM", ("VOLT_MIN", "13.4"), p.ERR_RANGE),
        ("LIM", ("THRUST_MAX", "33.1"), p.ERR_RANGE),
        ("LIM", ("TEMP_MAX", "133"), p.ERR_RANGE),
        ("LIM", ("THR_MAX", "1000"), p.ERR_RANGE),
        ("LIM", ("THR_MAX", "2001"), p.ERR_RANGE),
        ("TARE", ("1",), p.ERR_ARGS),
        ("PING", ("1",), p.ERR_ARGS),
        ("ESTOP", ("now",), p.ERR_ARGS),
        ("CAL", ("BOGUS", "1"), p.ERR_ARGS),
        ("CAL", ("VOLT", "x"), p.ERR_ARGS),
        ("CAL", ("VOLT", "-1"), p.ERR_RANGE),
        ("CAL", ("CUR_ZERO", "1"), p.ERR_RANGE),
    ],
)
def test_bad_arguments_get_their_code(stand: Link, cmd: str, args: tuple[str, ...], code: int) -> None:
    err(stand.ask(cmd, *args), cmd, code)


@pytest.mark.parametrize(("name", "value"), [("CUR_MAX", "49.5"), ("VOLT_MIN", "13.5"), ("RPM_MAX", "3.52e4")])
def test_lim_echoes_what_it_set(stand: Link, name: str, value: str) -> None:
    assert ok(stand.ask("LIM", name, value), "LIM", 2) == (name, value)


def test_stream_and_wdt_echo(stand: Link) -> None:
    assert ok(stand.ask("WDT", 50), "WDT") == ("50",)
    assert ok(stand.ask("STREAM", 7), "STREAM") == ("7",)
    assert ok(stand.ask("STREAM", 0), "STREAM") == ("0",)


def test_unknown_commands_are_named_back_at_most_16_characters(stand: Link) -> None:
    err(stand.ask("FOO"), "FOO", p.ERR_UNKNOWN)
    err(stand.ask("ABCDEFGHIJKLMNOPQRSTUVWXYZ"), "ABCDEFGHIJKLMNOP", p.ERR_UNKNOWN)
    err(stand.ask("ping"), "ping", p.ERR_UNKNOWN)


# --- latches and e-stop ---------------------------------------------------------------------
def test_estop_cuts_and_latches_until_clr(stand: Link) -> None:
    ok(stand.ask("THR", 1300), "THR")
    ok(stand.ask("ESTOP"), "ESTOP")
    flags, throttle, _, _ = ok(stand.ask("STAT"), "STAT")
    assert int(throttle) == 1000 and int(flags, 16) == p.FLAG_ESTOP
    err(stand.ask("THR", 1200), "THR", p.ERR_LATCHED)
    ok(stand.ask("THR", 1000), "THR")  # always accepted
    ok(stand.ask("CLR"), "CLR")
    assert int(ok(stand.ask("STAT"), "STAT")[0], 16) == 0
    ok(stand.ask("THR", 1200), "THR")


def test_stream_0_also_cuts_the_motor(stand: Link) -> None:
    ok(stand.ask("STREAM", 50), "STREAM")
    ok(stand.ask("THR", 1300), "THR")
    ok(stand.ask("STREAM", 0), "STREAM")
    assert ok(stand.ask("STAT"), "STAT")[1:3] == ("1000", "0")


def test_tare_needs_the_motor_off(stand: Link) -> None:
    ok(stand.ask("THR", 1200), "THR")
    err(stand.ask("TARE"), "TARE", p.ERR_BUSY)
    err(stand.ask("CAL", "THRUST", "1"), "CAL", p.ERR_BUSY)
    ok(stand.ask("THR", 1000), "THR")


def test_tare_at_rest_and_cal_without_a_reference_weight(stand: Link) -> None:
    deadline = time.monotonic() + 5.0
    while not (r := stand.ask("TARE")).ok:  # the firmware waits for the rotor to stand 250 ms
        err(r, "TARE", p.ERR_BUSY)
        assert time.monotonic() < deadline
        stand.lines(0.05)
    thrust_off, torque_off = (float(x) for x in ok(r, "TARE", 2))
    assert 0.2 < thrust_off < 0.6 and abs(torque_off) < 0.05  # the cells' zero offset, tared away
    err(stand.ask("CAL", "THRUST", "1"), "CAL", p.ERR_RANGE)  # nothing hangs on the cell


def test_cal_volt_makes_the_reading_the_meters(stand: Link) -> None:
    ok(stand.ask("STREAM", 100), "STREAM")
    before = [s.voltage_v for s in stand.stream(0.2)]
    meter = round(sum(before) / len(before) * 1.02, 3)
    ok(stand.ask("CAL", "VOLT", f"{meter}"), "CAL", 2)
    after = [s.voltage_v for s in stand.stream(0.2)]
    assert sum(after) / len(after) == pytest.approx(meter, abs=0.1)


# --- framing (§ Framing) ------------------------------------------------------------------
@pytest.mark.parametrize(
    "raw",
    [
        b"PING*00\n",  # wrong checksum
        b"PING\n",  # none
        b"PING*G1\n",  # not hex
        b"\n",  # empty
        b"\x00\xff\xfe garbage \x81\n",
        b",PING*" + b"%02X" % p.crc8(b",PING") + b"\n",  # no command name
        b"PI\tNG*" + b"%02X" % p.crc8(b"PI\tNG") + b"\n",  # not printable
    ],
)
def test_bad_frames_are_answered_checksum(stand: Link, raw: bytes) -> None:
    r = stand.reply(raw)
    assert (r.ok, r.command, r.code) == (False, "?", p.ERR_CHECKSUM)
    ok(stand.ask("PING"), "PING")  # and the next good line is answered as ever


def test_lower_case_checksum_and_crlf_are_accepted(stand: Link) -> None:
    ok(stand.reply(b"PING*%02x\r\n" % p.crc8(b"PING")), "PING")


def test_an_over_long_line_is_answered_once_then_the_link_goes_on(stand: Link) -> None:
    body = b"ID," + b"A" * 200
    r = stand.reply(body + b"*%02X\n" % p.crc8(body))
    assert (r.command, r.code, r.error_text) == ("?", p.ERR_CHECKSUM, "line too long")
    ok(stand.ask("PING"), "PING")  # the reply to PING is the very next line: no second error
    for zeros, accepted in ((p.MAX_LINE_BYTES - 12, True), (p.MAX_LINE_BYTES - 11, False)):
        body = b"THR," + b"0" * zeros + b"1200"  # too many digits for an integer field
        line = body + b"*%02X\n" % p.crc8(body)
        r = stand.reply(line)
        if accepted:  # the longest line taken (MAX_LINE_BYTES with its '\n'), then judged
            assert len(line) == p.MAX_LINE_BYTES
            err(r, "THR", p.ERR_ARGS)
        else:
            assert (r.command, r.error_text) == ("?", "line too long"), r


# --- the stream (§ Sample) ----------------------------------------------------------------
@pytest.mark.parametrize("rate_hz", [200, p.MAX_STREAM_HZ])
def test_stream_has_no_gaps_at_the_documented_rate(stand: Link, rate_hz: int) -> None:
    ok(stand.ask("STREAM", rate_hz), "STREAM")
    samples = stand.stream(1.0)
    seqs = [s.seq for s in samples]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "a gap in seq"
    span = samples[-1].t_s - samples[0].t_s
    assert (len(samples) - 1) / span == pytest.approx(rate_hz, rel=0.01)
    assert all(s.throttle_us == 1000 and s.flags & 0x0F == 0 for s in samples)


def test_samples_say_which_readings_are_fresh(stand: Link) -> None:
    ok(stand.ask("STREAM", 400), "STREAM")
    samples = stand.stream(0.5)
    fresh = [s for s in samples if s.flags & p.FLAG_LOAD_FRESH]
    assert len(fresh) >= 0.5 * 80 * 0.9  # at least the HX711's 80 SPS
    for before, s in itertools.pairwise(samples):
        if not s.flags & p.FLAG_LOAD_FRESH:  # a repeat: the same conversion as the sample before
            assert (s.thrust_n, s.torque_n_m) == (before.thrust_n, before.torque_n_m)


# --- the watchdog (§ Behaviour the host relies on) --------------------------------------------
def test_the_watchdog_cuts_a_silent_host_and_latches(stand: Link) -> None:
    ok(stand.ask("WDT", 200), "WDT")
    ok(stand.ask("THR", 1200), "THR")
    heard: list[bytes] = []
    deadline = time.monotonic() + 10.0
    while not any(line.startswith(b"EV,") and b",WDT,200*" in line for line in heard):  # silence
        assert time.monotonic() < deadline, "no EV,WDT"
        heard += stand.lines(0.1)
    flags, throttle, _, _ = ok(stand.ask("STAT"), "STAT")
    assert int(throttle) == 1000 and int(flags, 16) & p.FLAG_WATCHDOG
    err(stand.ask("THR", 1200), "THR", p.ERR_LATCHED)
    ok(stand.ask("CLR"), "CLR")
    ok(stand.ask("THR", 1200), "THR")
