"""The shipped sample flights (recordings/hover.mcap, recordings/grasp_drop.mcap) and their replay.

They are made by ``bench trial hover|grasp`` (recordings/README.md); these tests
read them with mcap's own reader, check that what they show is physically right (from the
simulator's truth), and replay them with the scripts that flew them.
"""

from __future__ import annotations

import asyncio
import dataclasses
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from bench.connect import open_vehicle
from bench.devices.vehicle.params_file import parse_params
from bench.errors import DeviceTimeout
from bench.sim.lockstep import SnapshotRecorder
from bench.telemetry.metadata import PARAMS_MEDIA_TYPE
from bench.telemetry.reader import Recording, open_recording
from bench.trials.recording import SIM_TOPICS
from bench.trials.script import Flight, fly
from bench.trials.spec import TrialSpec, spec_from_metadata
from bench.vehicles import load_vehicle

RECORDINGS = Path(__file__).resolve().parents[2] / "recordings"
HOVER, GRASP = RECORDINGS / "hover.mcap", RECORDINGS / "grasp_drop.mcap"
STAND = RECORDINGS / "stand_sweep.mcap"
MAX_BYTES = 5 * 1024 * 1024
LINK_TOPICS = ("/vehicle/command", "/vehicle/state", "/vehicle/rotors", "/vehicle/mode")


def spec_of(path: Path) -> TrialSpec:
    return spec_from_metadata(open_recording(path).metadata["spec"])


def commands(rec: Recording) -> list[tuple[int, object]]:
    return [(t, m) for _, t, m in rec.messages(["/vehicle/command"])]


def command_time(rec: Recording, name: str, nth: int = 0) -> int:
    return [t for t, c in commands(rec) if c.name == name][nth]


def truth_positions(rec: Recording, t_from: int, t_to: int) -> np.ndarray:
    return np.array(
        [
            (m.pos_ned_m.x, m.pos_ned_m.y, m.pos_ned_m.z)
            for _, t, m in rec.messages(["/sim/truth_state"])
            if t_from <= t <= t_to
        ]
    )


@pytest.mark.parametrize("path", [HOVER, GRASP, STAND], ids=["hover", "grasp", "stand_sweep"])
def test_the_recording_is_small_and_every_message_decodes_with_mcaps_reader(path: Path) -> None:
    assert path.stat().st_size < MAX_BYTES
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = sum(1 for _schema, _channel, _message, msg in reader.iter_decoded_messages() if msg is not None)
        stats = reader.get_summary().statistics
    rec = open_recording(path)
    assert not rec.truncated
    assert decoded == stats.message_count == rec.summary().message_count > 1000


@pytest.mark.parametrize("path", [HOVER, GRASP], ids=["hover", "grasp"])
def test_both_sides_of_the_flight_are_recorded_at_their_rates(path: Path) -> None:
    rec = open_recording(path)
    summary = rec.summary()
    topics = summary.topics
    for topic in (*LINK_TOPICS, *SIM_TOPICS, "/mavlink"):
        assert topics[topic].count > 0, topic
    # one producer per topic: the link's /vehicle/state at the MAVSDK stream rate (30 Hz), the sim's 50 Hz
    assert 20.0 <= topics["/vehicle/state"].rate_hz <= 40.0
    assert {topics[t].count for t in SIM_TOPICS} == {topics["/sim/truth_state"].count}
    assert topics["/sim/truth_state"].rate_hz == pytest.approx(50.0, rel=0.1)
    assert topics["/vehicle/rotors"].rate_hz > 15.0
    assert 15.0 < summary.duration_s < 60.0
    assert set(rec.metadata) >= {"bench", "vehicle", "spec"}
    assert load_vehicle().name in rec.metadata["vehicle"]["spec_toml"]
    assert float(rec.metadata["calibration"]["gamma_w_per_n1_5"]) > 0  # the calibration in use
    media_type, blob = rec.attachments["morphing_quad.params"]
    assert media_type == PARAMS_MEDIA_TYPE and any(e.name == "MQ_MASS" for e in parse_params(blob.decode()))
    names = [c.name for _, c in commands(rec)]
    assert names[:3] == ["arm", "takeoff", "offboard_start"] and names[-2:] == ["offboard_stop", "land"]
    assert all(c.result == "ok" for _, c in commands(rec))
    modes = [m.name for _, _, m in rec.messages(["/vehicle/mode"])]
    assert "OFFBOARD" in modes and "AUTO.LAND" in modes


def test_hover_holds_its_setpoint() -> None:
    rec = open_recording(HOVER)
    spec = spec_of(HOVER)
    t_start, t_stop = command_time(rec, "offboard_start"), command_time(rec, "offboard_stop")
    assert (t_stop - t_start) * 1e-9 >= spec.hover_s
    err = np.linalg.norm(truth_positions(rec, t_start + 3_000_000_000, t_stop) - spec.hover_ned_m, axis=1)
    assert len(err) > 300
    rms = float(np.sqrt(np.mean(err**2)))
    assert rms < 0.08 and err.max() < 0.2, (rms, err.max())
    # the state the link reported tracks the truth within the estimator's noise
    est = np.array(
        [
            (m.pos_ned_m.x, m.pos_ned_m.y, m.pos_ned_m.z)
            for _, t, m in rec.messages(["/vehicle/state"])
            if t_start + 3_000_000_000 <= t <= t_stop
        ]
    )
    assert np.linalg.norm(est.mean(axis=0) - truth_positions(rec, t_start + 3_000_000_000, t_stop).mean(axis=0)) < 0.05


def test_grasp_shows_the_mass_change_and_the_morphology_for_it() -> None:
    rec = open_recording(GRASP)
    spec = spec_of(GRASP)
    t_grab, t_release = command_time(rec, "gripper", 0), command_time(rec, "gripper", 1)
    truth = [(t, m) for _, t, m in rec.messages(["/sim/truth"])]
    before = [m.mass_kg for t, m in truth if t < t_grab]
    held = [m for t, m in truth if t_grab + 200_000_000 <= t <= t_release]
    after = [m.mass_kg for t, m in truth if t > t_release + 200_000_000]
    assert before and held and after
    assert max(before) == pytest.approx(2.0) and min(before) == pytest.approx(2.0)
    assert all(m.mass_kg == pytest.approx(2.0 + spec.pickup_mass_kg) for m in held)
    assert held[-1].payload_mass_kg == pytest.approx(spec.pickup_mass_kg)
    assert (held[-1].payload_pos_body_m.x, held[-1].payload_pos_body_m.y) == pytest.approx(spec.pickup_at_m)
    assert held[-1].cog_body_m.y > 0.02  # the object sits on the right (+y)
    assert all(m == pytest.approx(2.0) for m in after)

    # the companion estimated the object, and the flight controller got that (confirmed by the echo)
    estimates = [(t, m) for _, t, m in rec.messages(["/companion/estimate"]) if m.confident and m.valid]
    carried = [m for t, m in estimates if t_grab < t < t_release]
    assert carried and abs(carried[-1].mass_kg - held[-1].mass_kg) / held[-1].mass_kg < 0.03
    assert abs(carried[-1].cog_body_m.y - held[-1].cog_body_m.y) < 0.005
    echoed = [(t, c) for _, t, c in rec.messages(["/companion/params"]) if c.result == "ok"]
    pushed = {c.text: c.args[0] for t, c in echoed if t < t_release}
    assert pushed["MQ_MASS"] == pytest.approx(carried[-1].mass_kg, rel=0.01)

    # the arms went to the angles pushed as MQ_ARMn_DEG while carrying, and back after the release
    carry_deg = [pushed[f"MQ_ARM{n}_DEG"] for n in range(1, 5)]
    assert max(carry_deg) - min(carry_deg) > 30.0  # an asymmetric morphology
    arms = [(t, np.degrees(m.theta_meas_rad)) for _, t, m in rec.messages(["/arms/state"])]
    assert np.allclose([a for t, a in arms if t <= t_release][-1], carry_deg, atol=0.5)
    moves = [(t, m) for _, t, m in rec.messages(["/companion/morphology"]) if m.move]
    empty_deg = [m for t, m in moves if t < t_grab][-1].theta_deg
    assert np.allclose(arms[-1][1], empty_deg, atol=0.5)  # the no-payload optimum again

    # the adaptive controller, told the new mass properties, brings it back to the hover point
    carry_end = truth_positions(rec, t_release - 1_000_000_000, t_release)
    assert np.linalg.norm(carry_end - spec.hover_ned_m, axis=1).max() < 0.1


def test_replaying_the_hover_with_its_own_script_matches_every_command() -> None:
    async def replay() -> tuple[str, int, int]:
        async with open_vehicle(f"replay://{HOVER}") as vehicle:
            await fly(vehicle, Flight(spec_of(HOVER), clock=time.monotonic))
            return vehicle.commands.report(), len(vehicle.commands.divergences), vehicle.commands.missing

    report, divergences, missing = asyncio.run(asyncio.wait_for(replay(), 60))
    assert (divergences, missing) == (0, 0), report


def test_replaying_the_hover_with_a_different_setpoint_reports_it() -> None:
    spec = dataclasses.replace(spec_of(HOVER), takeoff_alt_m=2.5)

    async def replay() -> tuple[str, list]:
        async with open_vehicle(f"replay://{HOVER}") as vehicle:
            with pytest.raises(DeviceTimeout, match="recording ended"):  # the recorded vehicle never went there
                await fly(vehicle, Flight(spec, clock=time.monotonic))
            return vehicle.commands.report(), list(vehicle.commands.divergences)

    report, divergences = asyncio.run(asyncio.wait_for(replay(), 60))
    first = divergences[0]
    assert first.index == 1 and first.expected.name == first.got.name == "takeoff"
    assert list(first.expected.args) == [2.0] and list(first.got.args) == [2.5]
    assert "diverged" in report and "args: 2.5" in report


def test_replaying_the_grasp_matches_every_vehicle_command() -> None:
    async def replay() -> tuple[str, int, int]:
        async with open_vehicle(f"replay://{GRASP}") as vehicle:
            await fly(vehicle, Flight(spec_of(GRASP), clock=time.monotonic))
            return vehicle.commands.report(), len(vehicle.commands.divergences), vehicle.commands.missing

    report, divergences, missing = asyncio.run(asyncio.wait_for(replay(), 90))
    assert (divergences, missing) == (0, 0), report


def test_snapshot_recorder_refuses_topics_it_cannot_write(tmp_path: Path) -> None:
    from bench.telemetry.recorder import Recorder

    with Recorder(tmp_path / "x.mcap") as rec, pytest.raises(ValueError, match="/vehicle/command"):
        SnapshotRecorder(rec, ["/sim/truth_state", "/vehicle/command"])


def test_the_trial_command_refuses_an_unknown_flight_and_an_unwritable_recording(tmp_path: Path) -> None:
    def bench(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "bench.cli", *args], capture_output=True, text=True, timeout=60)

    unknown = bench("trial", "loop", "-o", str(tmp_path / "x.mcap"))
    assert unknown.returncode == 2 and "No such command 'loop'" in unknown.stderr
    assert not (tmp_path / "x.mcap").exists()
    nowhere = bench("trial", "hover", "-o", str(tmp_path / "missing" / "x.mcap"))
    assert nowhere.returncode == 2
    assert nowhere.stderr.strip().splitlines() == [
        f"error: cannot create recording {tmp_path / 'missing' / 'x.mcap'}: No such file or directory"
    ]
