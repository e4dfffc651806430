"""ReplayVehicle: the recorded stream drives the waits, commands are checked, the API is VehicleLink's.

Most tests play the shipped ``recordings/hover.mcap`` (made by ``bench trial hover``);
a few write a small recording of their own to pin one behaviour.
"""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest
from mavsdk.asyncio.plugins.telemetry import FlightMode as MavsdkFlightMode

from bench.connect import open_vehicle
from bench.devices.vehicle.base import Vehicle
from bench.devices.vehicle.recording import COMMAND_TOPIC, command_message
from bench.devices.vehicle.replay import ReplayVehicle
from bench.errors import (
    BadConnectionString,
    DeviceError,
    DeviceTimeout,
    FlightLimitExceeded,
    RecordingError,
    ReplayDivergence,
    VehicleCommandFailed,
)
from bench.telemetry.messages import VehicleState
from bench.telemetry.reader import open_recording
from bench.telemetry.recorder import Recorder

HOVER = Path(__file__).resolve().parents[3] / "recordings" / "hover.mcap"
HOLD_NED_M = (0.0, 0.0, -2.0)


def recorded_commands(path: Path) -> list[tuple[int, object]]:
    return [(t, msg) for _, t, msg in open_recording(path).messages([COMMAND_TOPIC])]


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 60))


def test_fast_replay_moves_along_the_recording_as_the_script_waits() -> None:
    commands = recorded_commands(HOVER)
    t_offboard = next(t for t, c in commands if c.name == "offboard_start")
    t_land = next(t for t, c in commands if c.name == "land")

    async def fly() -> dict:
        out: dict = {}
        async with open_vehicle(f"replay://{HOVER}") as vehicle:
            assert isinstance(vehicle, ReplayVehicle) and isinstance(vehicle, Vehicle)
            await vehicle.wait_healthy()
            out["t0"] = vehicle.time_ns
            await vehicle.arm()
            await vehicle.takeoff(2.0)
            out["alt_after_takeoff"] = -vehicle.state.pos_ned_m.z
            await vehicle.start_offboard(HOLD_NED_M)
            out["t_after_offboard"] = vehicle.time_ns
            await vehicle.wait_flight_mode(MavsdkFlightMode.OFFBOARD)
            before = vehicle.time_ns
            sample = await vehicle.position()
            out["position_dt_ns"] = vehicle.time_ns - before
            out["sample"] = sample
            before = vehicle.time_ns
            await vehicle.sleep(5.0)
            out["sleep_dt_ns"] = vehicle.time_ns - before
            await vehicle.stop_offboard()
            await vehicle.land()
            out["armed_after_land"] = vehicle.armed
            out["t_disarmed"] = vehicle.time_ns
            out["report"] = vehicle.commands.report()
            out["divergences"] = list(vehicle.commands.divergences)
            out["missing"] = vehicle.commands.missing
        return out

    r = run(fly())
    assert r["divergences"] == [] and r["missing"] == 0, r["report"]
    assert abs(r["alt_after_takeoff"] - 2.0) <= 0.2
    assert r["t_after_offboard"] >= t_offboard  # a matched command takes effect at its recorded time
    assert 0 < r["position_dt_ns"] < 100_000_000  # the next ~30 Hz sample
    assert r["sample"].pos_ned_m == pytest.approx(HOLD_NED_M, abs=0.2)
    assert r["sleep_dt_ns"] == 5_000_000_000  # fast timing: recorded time passes at once
    assert r["armed_after_land"] is False and r["t_disarmed"] > t_land


def test_strict_replay_raises_at_the_first_divergence_and_the_guard_still_lands_and_stops() -> None:
    async def fly() -> list[str]:
        async with open_vehicle(f"replay://{HOVER}?strict=1") as vehicle:
            with pytest.raises(ReplayDivergence, match="offboard_start"):
                async with vehicle.flight_guard():
                    await vehicle.arm()
                    await vehicle.takeoff(2.0)
                    await vehicle.start_offboard((0.5, 0.0, -2.0))
            return [c.name for c in vehicle.commands.received]

    assert run(fly()) == ["arm", "takeoff", "offboard_start", "land", "kill"]


def test_a_wait_the_recording_never_satisfies_times_out_in_recorded_time() -> None:
    async def fly() -> tuple[int, int]:
        async with open_vehicle(f"replay://{HOVER}") as vehicle:
            await vehicle.wait_healthy()
            t0 = vehicle.time_ns
            with pytest.raises(DeviceTimeout, match=r"within 3 s \(recorded time\)"):
                await vehicle.wait_position((5.0, 0.0, -2.0), timeout_s=3.0)
            t_timeout = vehicle.time_ns
            with pytest.raises(DeviceTimeout, match="before the recording ended"):
                await vehicle.wait_position((5.0, 0.0, -2.0), timeout_s=600.0)
            return t0, t_timeout

    t0, t_timeout = run(fly())
    assert t_timeout - t0 == 3_000_000_000


def test_recorded_timing_plays_at_the_recorded_pace() -> None:
    speed = 40.0
    rec = open_recording(HOVER)
    t_first = next(t for _, t, _ in rec.messages(["/vehicle/state"]))
    t_land = next(t for t, c in recorded_commands(HOVER) if c.name == "land")

    async def fly() -> tuple[float, str]:
        t0 = time.monotonic()
        async with open_vehicle(f"replay://{HOVER}?timing=recorded&speed={speed:g}") as vehicle:
            await vehicle.wait_healthy()
            await vehicle.arm()
            await vehicle.takeoff(2.0)
            await vehicle.start_offboard(HOLD_NED_M)
            await vehicle.wait_position(HOLD_NED_M, tolerance_m=0.15)
            await vehicle.sleep(10.0)
            await vehicle.stop_offboard()
            await vehicle.land()
            return time.monotonic() - t0, vehicle.commands.report()

    wall_s, report = run(fly())
    assert "0 diverged, 0 recorded but not received" in report
    assert wall_s >= 0.9 * (t_land - t_first) * 1e-9 / speed  # paced: never faster than recorded / speed


def _small_recording(path: Path, commands: list) -> Path:
    """Two seconds of a vehicle at rest on the ground, plus ``commands``."""
    t0 = 1_000_000_000_000
    with Recorder(path) as rec:
        for k in range(40):
            msg = VehicleState(armed=False, landed=True)
            msg.q_wxyz.w = 1.0
            rec.write("/vehicle/state", msg, t0 + k * 50_000_000)
        for k, cmd in enumerate(commands):
            rec.write(COMMAND_TOPIC, cmd, t0 + 500_000_000 + k * 100_000_000)
    return path


def test_a_command_that_failed_live_fails_again_in_the_replay(tmp_path: Path) -> None:
    path = _small_recording(
        tmp_path / "denied.mcap",
        [
            command_message("arm", result="failed: arm failed: COMMAND_DENIED"),
            command_message("gripper", (1.0, 1.0), result="timeout: gripper grab: no answer within 10 s"),
            command_message("disarm", result="ok"),
        ],
    )

    async def fly() -> ReplayVehicle:
        async with open_vehicle(f"replay://{path}") as vehicle:
            with pytest.raises(VehicleCommandFailed, match="COMMAND_DENIED"):
                await vehicle.arm()
            with pytest.raises(DeviceTimeout, match="no answer"):
                await vehicle.gripper(True)
            await vehicle.disarm()
            return vehicle

    vehicle = run(fly())
    assert vehicle.commands.divergences == []


def test_parameters_read_back_the_attached_file_and_what_the_replay_set() -> None:
    async def fly() -> tuple[float, float, float, int]:
        async with open_vehicle(f"replay://{HOVER}") as vehicle:
            takeoff_alt = await vehicle.get_param("MIS_TAKEOFF_ALT")  # firmware_params/morphing_quad.params
            mass_before = await vehicle.get_param("MQ_MASS")
            await vehicle.set_param("MQ_MASS", 2.5)  # not in the hover recording: a divergence
            mass_after = await vehicle.get_param("MQ_MASS")
            with pytest.raises(VehicleCommandFailed, match="NO_SUCH_PARAM"):
                await vehicle.get_param("NO_SUCH_PARAM")
            return takeoff_alt, mass_before, mass_after, len(vehicle.commands.divergences)

    takeoff_alt, mass_before, mass_after, divergences = run(fly())
    assert takeoff_alt == pytest.approx(2.5) and mass_before == pytest.approx(2.0)
    assert mass_after == 2.5 and divergences == 1


def test_the_geofence_refuses_before_anything_is_logged() -> None:
    async def fly() -> int:
        async with open_vehicle(f"replay://{HOVER}") as vehicle:
            with pytest.raises(FlightLimitExceeded, match="altitude 50 m"):
                await vehicle.takeoff(50.0)
            with pytest.raises(FlightLimitExceeded, match="more than 20 m"):
                await vehicle.start_offboard((100.0, 0.0, -2.0))
            return len(vehicle.commands.received)

    assert run(fly()) == 0


def test_a_recording_without_vehicle_state_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "commands_only.mcap"
    with Recorder(path) as rec:
        rec.write(COMMAND_TOPIC, command_message("arm", result="ok"))
    with pytest.raises(DeviceError, match="no /vehicle/state"):
        ReplayVehicle(open_recording(path))


@pytest.mark.parametrize(
    "connection, error, match",
    [
        ("replay://does/not/exist.mcap", RecordingError, "cannot open|does not exist|No such file"),
        (f"replay://{HOVER}?timing=slow", DeviceError, "timing must be"),
        (f"replay://{HOVER}?speed=0", DeviceError, "speed must be"),
        (f"replay://{HOVER}?rate=3", BadConnectionString, "unknown option rate"),
        ("sim://?noise=2", BadConnectionString, r"noise: must be an integer in \[0, 1\], got 2"),
        ("sim://?payload_at=0.2", BadConnectionString, "payload_at"),
        ("udpin://localhost", BadConnectionString, "HOST:PORT"),
        ("radio://0/80", BadConnectionString, "unknown scheme"),
    ],
)
def test_open_vehicle_refuses_bad_connection_strings(connection: str, error: type, match: str) -> None:
    async def open_it() -> None:
        async with open_vehicle(connection):
            pass

    with pytest.raises(error, match=match):
        run(open_it())


def test_a_replay_cannot_take_a_recorder(tmp_path: Path) -> None:
    async def open_it() -> None:
        with Recorder(tmp_path / "x.mcap") as rec:
            async with open_vehicle(f"replay://{HOVER}", recorder=rec):
                pass

    with pytest.raises(BadConnectionString, match="records nothing"):
        run(open_it())
