"""`bench trial --live`: a flight streamed to Rerun while it is recorded, by the replay's converter.

The live view writes an .rrd beside its viewer as it streams (the same stream, one more sink);
these tests read that file mid-flight with Rerun's own reader (``rerun.chunk.RrdReader``), and the
replay of the finished MCAP (``bench replay``'s ``build_replay`` + ``save_rrd``) beside it.
"""

from __future__ import annotations

import itertools
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from bench.commands.live_opt import with_bare_live
from bench.dashboards import layout as L
from bench.dashboards.convert import build_replay, save_rrd
from bench.dashboards.live import LiveView
from bench.telemetry import messages as m
from bench.telemetry.recorder import Recorder
from bench.trials.lockstep import fly_lockstep
from bench.trials.spec import TrialSpec
from tests.dashboards.rrd_rows import rows_by_entity


def test_a_lockstep_flight_grows_live_and_ends_as_its_replay(tmp_path: Path) -> None:
    """Mid-flight (at each of the monitor's progress lines) the live stream holds more of the
    vehicle than the moment before; once landed, it holds the entities and rows of `bench replay`
    of the MCAP."""
    live_rrd = tmp_path / "live.rrd"
    view = LiveView(None, save=live_rrd)
    view.open()
    moments: list[tuple[str, int]] = []

    def look(line: str) -> None:  # on the flight's own thread, while it flies
        view.flush()
        moments.append((line, rows_by_entity(live_rrd, tmp_path / "snap.rrd").get(L.VEHICLE, 0)))

    record = tmp_path / "flight.mcap"
    fly_lockstep(TrialSpec(seed=3, hover_s=2.0), record=record, on_recorder=view.attach, progress=look)
    line = view.close()
    counts = [n for line, n in moments if "connecting" not in line]  # from the take-off on
    print(f"{L.VEHICLE} rows at each progress line: {moments}")
    assert len(counts) >= 2 and counts[0] > 0, moments
    assert all(b > a for a, b in itertools.pairwise(counts)), moments  # growing at every look
    assert "dropped" not in line and "stopped" not in line, line
    live = rows_by_entity(live_rrd, tmp_path / "final.rrd")
    replay = rows_by_entity(save_rrd(build_replay([record]), tmp_path / "replay.rrd"), tmp_path / "r.rrd")
    assert set(live) == set(replay)
    assert {e: n for e, n in live.items() if n != replay[e]} == {}
    assert live[L.VEHICLE] > counts[-1]  # the flight went on after the last look


def _recorder(tmp_path: Path) -> Recorder:
    return Recorder(tmp_path / "r.mcap", {"trial": {"kind": "hover"}})


def _state(x: float) -> m.VehicleState:
    msg = m.VehicleState()
    msg.timestamp.FromNanoseconds(1_800_000_000_000_000_000 + int(x * 1e9))
    msg.pos_ned_m.x = x
    return msg


def test_a_full_queue_drops_and_counts_and_never_blocks_the_recorder(tmp_path: Path) -> None:
    view = LiveView(None, queue_max=10, batch_s=60.0)  # the view's thread does not look in time
    view.open()
    with _recorder(tmp_path) as rec:
        view.attach(rec)
        for i in range(100):
            rec.write("/vehicle/state", _state(i * 0.01))
        line = view.close()
    assert view.dropped == 90 and view.sent == 10
    assert "90 dropped" in line


def test_a_view_that_fails_says_one_line_and_the_recording_goes_on(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    lines: list[str] = []
    view = LiveView(None, batch_s=60.0, echo=lines.append)
    view.open()

    def gone(*_: object) -> None:
        raise ConnectionError("the viewer went away")

    monkeypatch.setattr("bench.dashboards.live.send", gone)
    with _recorder(tmp_path) as rec:
        view.attach(rec)
        rec.write("/vehicle/state", _state(0.0))
        view.flush()
        for i in range(1, 50):
            rec.write("/vehicle/state", _state(i * 0.01))
        view.close()
    assert lines == ["live view stopped (ConnectionError: the viewer went away); the flight and its recording go on"]
    replay = build_replay([tmp_path / "r.mcap"])
    assert sum(c.rows for c in replay.conversion.columns() if c.entity == L.VEHICLE) == 50


def test_a_tap_that_raises_is_dropped_and_the_recording_goes_on(tmp_path: Path) -> None:
    calls: list[str] = []

    def tap(topic: str, *_: object) -> None:
        calls.append(topic)
        raise RuntimeError("boom")

    with _recorder(tmp_path) as rec:
        rec.tap(tap)
        for i in range(5):
            rec.write("/vehicle/state", _state(i * 0.01))
    assert calls == ["/vehicle/state"]
    assert len(build_replay([tmp_path / "r.mcap"]).runs[0].topics["/vehicle/state"].messages) == 5


def test_a_bare_live_means_spawn() -> None:
    assert with_bare_live(["trial", "hover", "--live"]) == ["trial", "hover", "--live", "spawn"]
    assert with_bare_live(["trial", "hover", "--live", "--seed", "3"])[3] == "spawn"
    assert with_bare_live(["trial", "hover", "--live", "web"]) == ["trial", "hover", "--live", "web"]
    assert with_bare_live(["trial", "hover", "--live", "hover_offset"])[3:5] == ["spawn", "hover_offset"]


@pytest.fixture
def bench(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> Callable[..., tuple[int, str]]:
    """``bench ARGS`` through the real entry point: (status, stderr)."""
    from bench.cli import main

    def run(*args: str | Path) -> tuple[int, str]:
        monkeypatch.setattr(sys, "argv", ["bench", *map(str, args)])
        capsys.readouterr()
        try:
            main()
            code = 0
        except SystemExit as exc:
            code = int(exc.code or 0)
        return code, capsys.readouterr().err

    return run


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["trial", "hover", "--live=tv"], "--live tv: give one of spawn, web"),
        (["trial", "hover", "--live"], "no display for the native viewer here: use --live web"),
        (["trial", "hover", "--live", "web", "--live-port", "70000"], "--live-port 70000: not a port"),
        (["companion", "--live", "web"], "--live streams what the companion records: give --record FILE.mcap too"),
    ],
)
def test_live_errors_are_one_line_and_status_2(
    bench: Callable[..., tuple[int, str]], monkeypatch: pytest.MonkeyPatch, tmp_path: Path, args: list[str], says: str
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    status, err = bench(*args, *(["--record", str(tmp_path / "t.mcap")] if args[0] == "trial" else []))
    lines = err.strip().splitlines()
    assert status == 2 and len(lines) == 1 and lines[0].startswith(f"error: {says}"), err
