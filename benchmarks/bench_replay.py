"""``bench replay --save``: 60 s of a 1 kHz flight recording into a Rerun .rrd, by columns vs row by row.

The recording: the lockstep sim (``bench.sim.lockstep.run_lockstep``, the flight of
``benchmarks/bench_sim.py``: 1 kg at (0, +0.15) m, adaptive controller, the arms morph to the
optimal morphology at t = 20 s) recording every 1 ms tick (``record_every=1``): /vehicle/state,
/sim/truth_state, /vehicle/rotors, /arms/state, /sim/truth, /vehicle/controller and
/vehicle/setpoint at 1 kHz, /vehicle/mode on change; beside them the companion's topics written by
the flight script (/companion/estimate at 10 Hz, a /companion/morphology decision, /arms/command,
/vehicle/command, /log). Every flight topic the dashboard draws is in it.

Side by side in one run, on the same recording:

- **by columns** (what ``bench replay --save`` does): read (``Recording.by_topic``), convert, and
  one ``rr.send_columns`` per entity (``bench.dashboards.columns.send``);
- **row by row** (the baseline): the same read and conversion, then one ``rr.log`` per row with
  ``rr.set_time`` for both timelines (``bench.dashboards.columns.log_rows``).

Both .rrd files are read back with ``rerun.chunk.RrdReader`` and must hold the same number of
rows per entity and component. Target: the 60 s recording converts in under 2 s by columns.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections import Counter
from pathlib import Path

import rerun.chunk

from bench.companion.decision import Companion
from bench.companion.lockstep import LockstepCompanion
from bench.dashboards.convert import build_replay, save_rrd
from bench.sim.lockstep import run_lockstep
from bench.sim.vehicle.vehicle import SimVehicle
from bench.telemetry import messages as m
from bench.telemetry.reader import open_recording
from bench.telemetry.recorder import Recorder
from bench.vehicles import load_vehicle
from benchmarks.bench_sim import PAYLOAD
from benchmarks.report import md_table, write_section

FLIGHT_S = 60.0
TARGET_S = 2.0
ROUNDS = 3


def record_flight(path: Path, flight_s: float = FLIGHT_S) -> None:
    """The lockstep flight at 1 kHz, with the companion's decision object in the loop writing its topics."""
    veh = SimVehicle(payload=PAYLOAD, seed=7)
    t0_ns = time.time_ns()
    with Recorder(path) as rec:
        loop = LockstepCompanion(Companion(load_vehicle()), recorder=rec, t0_ns=t0_ns)

        def script(t_s: float, v: SimVehicle) -> None:
            if round(t_s * 1000) == 0:
                v.arm()
                v.takeoff(2.0)
                cmd = m.VehicleCommand(name="takeoff", args=[2.0], result="ok")
                cmd.timestamp.FromNanoseconds(t0_ns)
                rec.write("/vehicle/command", cmd, t0_ns)
            loop.poll(v)

        run_lockstep(veh, flight_s, recorder=rec, record_every=1, script=script, start_time_ns=t0_ns)


def rows_per_entity(rrd: Path) -> Counter[tuple[str, str]]:
    """(entity, component) -> non-empty cells, from Rerun's own reader."""
    counts: Counter[tuple[str, str]] = Counter()
    for chunk in rerun.chunk.RrdReader(rrd).stream():
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:
                counts[(chunk.entity_path, name)] += batch.num_rows - batch.column(name).null_count
    return counts


def convert(mcap: Path, rrd: Path, row_by_row: bool) -> dict[str, float]:
    """Read + convert + write, timed in two parts."""
    start = time.perf_counter()
    replay = build_replay([mcap])
    read_s = time.perf_counter() - start
    save_rrd(replay, rrd, row_by_row=row_by_row)
    total_s = time.perf_counter() - start
    rows = sum(item.rows for item in replay.conversion.columns())
    return {"read_convert_s": read_s, "send_s": total_s - read_s, "total_s": total_s, "rows": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=FLIGHT_S, help="flight length (not 60: no docs update)")
    args = parser.parse_args([] if __name__ != "__main__" else None)  # run_all calls main() with its own argv
    with tempfile.TemporaryDirectory() as tmp:
        mcap = Path(tmp) / "flight_1khz.mcap"
        record_flight(mcap, args.seconds)
        summary = open_recording(mcap).summary()
        size_mb = mcap.stat().st_size / 1e6
        columns = [convert(mcap, Path(tmp) / f"columns{r}.rrd", row_by_row=False) for r in range(ROUNDS)]
        rows = convert(mcap, Path(tmp) / "rows.rrd", row_by_row=True)
        same = rows_per_entity(Path(tmp) / "columns0.rrd") == rows_per_entity(Path(tmp) / "rows.rrd")
        assert same, "the two ways wrote different rows"
    best = min(columns, key=lambda c: c["total_s"])
    median_total = statistics.median(c["total_s"] for c in columns)
    ratio = rows["total_s"] / best["total_s"]
    send_ratio = rows["send_s"] / best["send_s"]
    verdict = "met" if best["total_s"] < TARGET_S else "not met"
    table = md_table(
        ["conversion", "read + convert (s)", "send to .rrd (s)", "total (s)", "rows", "vs row by row"],
        [
            [
                f"by columns: rr.send_columns per entity (best of {ROUNDS}; median total {median_total:.2f} s)",
                f"{best['read_convert_s']:.2f}",
                f"{best['send_s']:.2f}",
                f"**{best['total_s']:.2f}**",
                f"{best['rows']:,.0f}",
                f"{ratio:.1f}x faster",
            ],
            [
                "row by row: rr.set_time + rr.log per row (baseline)",
                f"{rows['read_convert_s']:.2f}",
                f"{rows['send_s']:.2f}",
                f"{rows['total_s']:.2f}",
                f"{rows['rows']:,.0f}",
                "1.0x",
            ],
        ],
    )
    topics = ", ".join(f"{t.topic} {t.count:,}" for t in summary.topics.values())
    body = (
        f"{table}\n\n"
        f"The recording: {args.seconds:.0f} s of the lockstep flight at 1 kHz ({summary.message_count:,} messages, "
        f"{size_mb:.1f} MB: {topics}). Both rows read and convert the same way (`Recording.by_topic`, "
        "`bench.dashboards.flight`) and differ only in how they hand the rows to the Rerun SDK; both .rrd files "
        "were read back with `rerun.chunk.RrdReader` and hold the same rows per entity and component. "
        f"**By columns the conversion is {ratio:.1f}x faster in all ({send_ratio:.0f}x in the sending alone); "
        f"target < {TARGET_S:.0f} s for 60 s at 1 kHz: {verdict} ({best['total_s']:.2f} s).** Where the time "
        "goes by columns: decoding the protobuf messages and picking their fields in Python is most of "
        "'read + convert'; `send_columns` hands numpy arrays to Rerun's Rust core in one call per entity."
    )
    print(body)
    if args.seconds == FLIGHT_S:
        write_section("replay", "bench replay: a 60 s 1 kHz recording to Rerun, by columns vs row by row", body)


if __name__ == "__main__":
    main()
