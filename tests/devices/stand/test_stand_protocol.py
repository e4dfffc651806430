"""The stand line protocol: framing, CRC-8, round trips, the bandwidth budget, and fuzzing."""

from __future__ import annotations

import contextlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.devices.stand import protocol as p
from bench.devices.stand.base import Sample

TYPICAL = Sample(123456, 123456789, 1500, 7.612, 0.1218, 24.883, 7.658, 15488, 35.2, p.FLAG_RUNNING)
WORST = Sample(2**32 - 1, 10**13 - 1, 2000, -99.999, -0.9999, 99.999, -99.999, 99999, -40.0, 0xFF)


def test_crc8_is_smbus() -> None:
    assert p.crc8(b"123456789") == 0xF4  # the catalogue check value of CRC-8/SMBUS
    assert p.crc8(b"") == 0


def test_sample_round_trip() -> None:
    line = p.encode_sample(TYPICAL)
    assert line == b"S,123456,123456789,1500,7.612,0.1218,24.883,7.658,15488,35.2,01*F0\n"
    assert p.parse_line(line[:-1]) == TYPICAL


def test_replies_events_commands_round_trip() -> None:
    assert p.parse_line(p.encode_ok("ID", "BenchSim", "TS", "S1", "1.0", 1)[:-1]) == p.Reply(
        True, "ID", ("BenchSim", "TS", "S1", "1.0", "1")
    )
    err = p.parse_line(p.encode_err("THR", p.ERR_LATCHED)[:-1])
    assert isinstance(err, p.Reply) and not err.ok and err.code == 6 and "latched" in err.error_text
    assert p.parse_line(p.encode_event(42, "LIM", "CUR_MAX", "50.1")[:-1]) == p.Event(42, "LIM", ("CUR_MAX", "50.1"))
    assert p.parse_command(p.encode_command("THR", 1500)[:-1]) == p.Command("THR", ("1500",))
    assert p.parse_line(b"OK,PING*" + b"%02X" % p.crc8(b"OK,PING") + b"\r") == p.Reply(True, "PING")


@pytest.mark.parametrize(
    "line",
    [
        b"",
        b"S",
        b"*00",
        b"S,1,2,3*ZZ",
        b"OK,PING*00",  # bad checksum
        p.frame("S,1,2,1500,1.0,0.1,24,3,1000,30")[:-1],  # 10 fields
        p.frame("S,1,2,1500,nan,0.1,24,3,1000,30,01")[:-1],  # non-finite
        p.frame("S,-1,2,1500,1.0,0.1,24,3,1000,30,01")[:-1],  # negative seq
        p.frame("S,1,2,1500,1.0,0.1,24,3,1000,30,1FF")[:-1],  # flags > 0xFF
        p.frame("XX,1,2")[:-1],
        p.frame("ERR,THR,x")[:-1],
        p.frame("EV,-5,WDT")[:-1],
        b"S,1,2,3" * 30,  # too long
    ],
)
def test_bad_lines_raise_line_error_only(line: bytes) -> None:
    with pytest.raises(p.LineError):
        p.parse_line(line)


def test_a_flipped_byte_is_caught() -> None:
    line = bytearray(p.encode_sample(TYPICAL)[:-1])
    line[10] = ord("9") if line[10] != ord("9") else ord("8")
    with pytest.raises(p.LineError, match="checksum"):
        p.parse_line(bytes(line))


def test_the_top_rate_fits_the_baud_a_16_mhz_avr_divides_exactly() -> None:
    f_cpu = 16_000_000
    assert f_cpu % (8 * p.BAUD) == 0  # U2X: 16 MHz / (8 (UBRR + 1)), UBRR = 1, no error
    budget_bytes_per_s = p.BAUD / 10  # 8N1: 10 bits per byte
    assert len(p.encode_sample(TYPICAL)) * p.MAX_STREAM_HZ < 0.4 * budget_bytes_per_s
    assert len(p.encode_sample(WORST)) * p.MAX_STREAM_HZ < 0.45 * budget_bytes_per_s
    assert len(p.encode_sample(WORST)) < p.MAX_LINE_BYTES


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=160))
def test_fuzzed_bytes_never_raise_anything_but_line_error(data: bytes) -> None:
    for parse in (p.parse_line, p.parse_command):
        with contextlib.suppress(p.LineError):
            parse(data)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.sampled_from(
            [
                "S",
                "OK",
                "ERR",
                "EV",
                "THR",
                "1",
                "-2",
                "1e308",
                "nan",
                "inf",
                "ff",
                "",
                "1.5",
                "99999999999999999999",
                "x",
            ]
        ),
        max_size=14,
    )
)
def test_fuzzed_fields_with_valid_checksums_never_raise_anything_but_line_error(fields: list[str]) -> None:
    line = p.frame(",".join(fields))[:-1]
    try:
        msg = p.parse_line(line)
    except p.LineError:
        return
    assert isinstance(msg, (Sample, p.Reply, p.Event))
