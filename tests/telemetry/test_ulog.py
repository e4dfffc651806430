"""bench import / info / replay / estimate on PX4 ULogs: the shared real log and logs written with pyulog's
writer from a lockstep hover of the simulated vehicle. Expected values come from pyulog reading the log
directly and from the simulator's truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog

from bench.cli import main
from bench.telemetry.reader import open_recording
from bench.trials.lockstep import fly_lockstep
from bench.trials.spec import load_trial_spec
from tests.telemetry.ulog_fixtures import hover_ulog

SHARED = Path("/work/shared/data/ulog/px4_sitl_iris_ground_10s.ulg")
needs_shared = pytest.mark.skipif(not SHARED.exists(), reason="the shared real PX4 log is not on this machine")


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exit_:
        main([*args])
    out = capsys.readouterr()
    return int(exit_.value.code or 0), out.out, out.err


@pytest.fixture(scope="module")
def hover(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """A short lockstep hover (fixed X frame, 1 kg at (0, 0.15) m), its truth and its ULogs."""
    folder = tmp_path_factory.mktemp("ulog")
    spec = load_trial_spec(
        None,
        kind="hover",
        overrides={
            "vehicle": "fixed",
            "payload.mass_kg": 1.0,
            "payload.at_m": (0.0, 0.15),
            "flight.hover_s": 6.0,
            "flight.settle_hold_s": 3.0,
            "flight.takeoff_alt_m": 1.0,
        },
    )
    flown = fly_lockstep(spec, record=folder / "hover.mcap")
    ct = float(flown.vehicle.params["CA_ROTOR0_CT"])
    counts = {
        style: hover_ulog(folder / "hover.mcap", folder / f"{style}.ulg", ct, style=style) for style in ("new", "old")
    }
    return {"folder": folder, "true_mass_kg": flown.vehicle.state.mass_kg, "counts": counts}


@needs_shared
def test_shared_real_log_maps_every_topic_with_the_logs_own_counts_and_units(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, _, err = _run(capsys, "import", str(SHARED), "-o", str(tmp_path / "real.mcap"))
    assert status == 0, err
    raw = ULog(str(SHARED))
    rec = open_recording(tmp_path / "real.mcap")
    counts = {t.topic: t.count for t in rec.summary().topics.values()}
    n = {d.name: len(d.data["timestamp"]) for d in raw.data_list if d.multi_id == 0}
    assert counts["/vehicle/state"] == n["vehicle_attitude"]
    assert counts["/vehicle/rotors"] == n["actuator_outputs"]
    assert counts["/vehicle/mode"] == n["vehicle_status"] + n["vehicle_land_detected"]
    kept = {d.name + (f"/{d.multi_id}" if d.multi_id else "") for d in raw.data_list} - {
        "vehicle_attitude",
        "vehicle_local_position",
        "vehicle_angular_velocity",
        "vehicle_status",
        "vehicle_land_detected",
        "actuator_outputs",
    }
    for name in kept:
        d = next(x for x in raw.data_list if x.name + (f"/{x.multi_id}" if x.multi_id else "") == name)
        assert counts[f"/px4/{name}"] == len(d.data["timestamp"]), name
    # units: PWM us kept as logged (900 disarmed), u = 0; quaternion and position as the log has them
    by = rec.by_topic(["/vehicle/rotors", "/vehicle/state"])
    pwm = np.array([list(m.pwm_us) for m in by["/vehicle/rotors"].messages])
    out0 = raw.get_dataset("actuator_outputs").data["output[0]"]
    assert np.allclose(pwm[:, 0], out0) and np.all(out0 == 900.0)
    assert all(list(m.actuator_output) == [0.0] * 4 for m in by["/vehicle/rotors"].messages)
    att = raw.get_dataset("vehicle_attitude").data
    q0 = by["/vehicle/state"].messages[-1].q_wxyz
    assert (q0.w, q0.x) == pytest.approx((att["q[0]"][-1], att["q[1]"][-1]), abs=1e-6)
    lp = raw.get_dataset("vehicle_local_position").data
    z_last = by["/vehicle/state"].messages[-1].pos_ned_m.z
    assert z_last == pytest.approx(lp["z"][lp["timestamp"] <= att["timestamp"][-1]][-1], abs=1e-6)
    meta = rec.metadata
    assert meta["ulog_parameters"]["PWM_MAIN_MAX"] == str(raw.initial_parameters["PWM_MAIN_MAX"])
    assert meta["ulog_info"]["sys_name"] == "PX4"
    assert "no CA_ROTORn_CT" in err


@needs_shared
def test_shared_log_info_and_replay_take_the_ulg(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import rerun as rr

    status, out, _ = _run(capsys, "info", str(SHARED), "--json")
    assert status == 0
    doc = json.loads(out)
    assert doc["path"] == str(SHARED) and doc["topics"]["/vehicle/state"]["count"] == 1730
    status, out, err = _run(capsys, "replay", str(SHARED), "--save", str(tmp_path / "x.rrd"))
    assert status == 0, err
    chunks = list(rr.chunk.RrdReader(str(tmp_path / "x.rrd")).stream())
    assert chunks


def test_written_logs_import_with_their_counts_and_units(
    hover: dict[str, object], capsys: pytest.CaptureFixture[str]
) -> None:
    folder = Path(str(hover["folder"]))
    for style, counts in hover["counts"].items():  # type: ignore[attr-defined]
        status, _, err = _run(capsys, "import", str(folder / f"{style}.ulg"), "-o", str(folder / f"{style}.mcap"))
        assert status == 0, err
        rec = open_recording(folder / f"{style}.mcap")
        got = {t.topic: t.count for t in rec.summary().topics.values()}
        motors = "actuator_motors" if style == "new" else "actuator_outputs"
        assert got["/vehicle/rotors"] == counts[motors]
        assert got["/vehicle/state"] == counts["vehicle_attitude"]
        assert got["/vehicle/mode"] == counts["vehicle_status"] + counts["vehicle_land_detected"]
        raw = ULog(str(folder / f"{style}.ulg")).get_dataset(motors).data
        msgs = rec.by_topic(["/vehicle/rotors"])["/vehicle/rotors"].messages
        k = int(np.argmax(raw["timestamp"] > raw["timestamp"][len(raw["timestamp"]) // 2]))
        u = raw["control[1]"][k] if style == "new" else (raw["output[1]"][k] - 1000.0) / 1000.0
        assert msgs[k].actuator_output[1] == pytest.approx(u, abs=1e-6)
        assert msgs[k].thrust_n[1] == pytest.approx(20.0 * u * u, rel=1e-6)  # CA_ROTOR1_CT u^2, N
        if style == "new":
            assert got["/px4/hover_thrust_estimate"] == counts["hover_thrust_estimate"]
        else:
            assert "no vehicle_angular_velocity" in err


def test_estimate_on_an_imported_hover_finds_the_true_mass(
    hover: dict[str, object], capsys: pytest.CaptureFixture[str]
) -> None:
    folder, truth = Path(str(hover["folder"])), float(hover["true_mass_kg"])  # type: ignore[arg-type]
    for style in ("new", "old"):
        status, out, err = _run(capsys, "estimate", str(folder / f"{style}.ulg"), "--json")
        assert status == 0, err
        doc = json.loads(out)
        assert doc["estimate"]["confident"] and doc["windows"]
        assert abs(doc["estimate"]["mass_kg"] - truth) / truth < 0.03, (doc["estimate"]["mass_kg"], truth)
        hte = doc["hover_thrust_estimate"]
        if style == "new":
            assert abs(hte["mass_kg"] - truth) / truth < 0.05 and "THR_MDL_FAC" in hte["assumption"]
        else:
            assert hte is None


@pytest.mark.parametrize("command", ["import", "info", "replay", "estimate"])
def test_bad_ulogs_are_one_line_and_exit_2(command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rng = np.random.default_rng(1)
    bad = {
        "random.ulg": rng.bytes(4000),
        "text.ulg": b"this is not a log\n",
        "empty.ulg": b"",
    }
    if SHARED.exists():
        data = SHARED.read_bytes()
        bad |= {"cut_header.ulg": data[:10], "cut_definitions.ulg": data[:3000], "cut_data.ulg": data[:1_000_001]}
    extra = {"import": ["-o", str(tmp_path / "o.mcap")], "replay": ["--save", str(tmp_path / "o.rrd")]}
    for name, blob in bad.items():
        path = tmp_path / name
        path.write_bytes(blob)
        status, _, err = _run(capsys, command, str(path), *extra.get(command, []))
        lines = [line for line in err.splitlines() if line.startswith("error:")]
        assert status == 2 and len(lines) == 1 and name in lines[0] and "Traceback" not in err, (name, err)


@needs_shared
def test_partial_imports_the_readable_part_of_a_cut_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(SHARED.read_bytes()[:1_000_001])
    status, _, err = _run(capsys, "import", str(cut), "--partial", "-o", str(tmp_path / "cut.mcap"))
    assert status == 0 and "truncated" in err
    readable = ULog(str(cut))
    n = len(readable.get_dataset("vehicle_attitude").data["timestamp"])
    assert open_recording(tmp_path / "cut.mcap").summary().topics["/vehicle/state"].count == n
