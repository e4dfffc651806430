"""VehicleLink with a recorder: commands to /vehicle/command, MAVSDK telemetry to /vehicle/state,
/vehicle/rotors and /vehicle/mode; and the replay of that recording by the same script.

One live flight: the simulated autopilot in this process (``sim://``) flown by the real MAVSDK.
"""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest
from mavsdk.asyncio.plugins.telemetry import FlightMode as MavsdkFlightMode

from bench.connect import open_vehicle
from bench.devices.vehicle.base import Vehicle
from bench.devices.vehicle.hw import VehicleLink
from bench.devices.vehicle.recording import (
    COMMAND_NAMES,
    PX4_MODES,
    LinkRecording,
    command_message,
    flight_mode_of,
    outcome,
    raise_outcome,
)
from bench.errors import DeviceTimeout, FlightLimitExceeded, VehicleCommandFailed
from bench.telemetry.reader import open_recording
from bench.telemetry.recorder import Recorder

ALT_M = 1.5
TARGET_NED_M = (0.5, 0.0, -ALT_M)


async def script(vehicle: Vehicle) -> dict:
    """A short flight touching every command kind the link records (the gripper has nothing to grab)."""
    out: dict = {}
    await vehicle.wait_healthy()
    async with vehicle.flight_guard():
        await vehicle.arm()
        await vehicle.takeoff(ALT_M)
        await vehicle.start_offboard((0.0, 0.0, -ALT_M))
        await vehicle.wait_flight_mode(MavsdkFlightMode.OFFBOARD)
        with pytest.raises(FlightLimitExceeded):
            await vehicle.set_position((100.0, 0.0, -ALT_M))  # refused in our code: nothing sent or recorded
        await vehicle.set_position(TARGET_NED_M, yaw_deg=10.0)
        out["reached"] = (await vehicle.wait_position(TARGET_NED_M, tolerance_m=0.15)).pos_ned_m
        with pytest.raises(VehicleCommandFailed) as refused:
            await vehicle.gripper(True)  # the sim has nothing within reach: FAILED
        out["gripper_error"] = str(refused.value)
        await vehicle.set_param("MQ_MASS", 2.0)
        await vehicle.sleep(1.0)
        await vehicle.stop_offboard()
        await vehicle.land(timeout_s=40)
    return out


@pytest.fixture(scope="module")
def live_flight(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    path = tmp_path_factory.mktemp("vehicle") / "link.mcap"

    async def fly() -> dict:
        with Recorder(path) as rec:
            async with open_vehicle("sim://?seed=2", recorder=rec) as vehicle:
                assert isinstance(vehicle, VehicleLink) and isinstance(vehicle, Vehicle)
                return await script(vehicle)

    return path, asyncio.run(asyncio.wait_for(fly(), 120))


def test_every_command_is_recorded_with_its_arguments_and_outcome(live_flight) -> None:
    path, out = live_flight
    assert "Gripper: nothing within reach" in out["gripper_error"] or "FAILED" in out["gripper_error"]
    cmds = [m for _, _, m in open_recording(path).messages(["/vehicle/command"])]
    assert [c.name for c in cmds] == [
        "arm",
        "takeoff",
        "offboard_start",
        "setpoint",
        "gripper",
        "set_param",
        "offboard_stop",
        "land",
    ]
    by_name = {c.name: c for c in cmds}
    assert list(by_name["takeoff"].args) == [ALT_M]
    assert list(by_name["offboard_start"].args) == [0.0, 0.0, -ALT_M, 0.0]
    assert list(by_name["setpoint"].args) == [*TARGET_NED_M, 10.0]
    assert list(by_name["gripper"].args) == [1.0, 1.0] and by_name["gripper"].result.startswith("failed: ")
    assert by_name["set_param"].text == "MQ_MASS" and list(by_name["set_param"].args) == [2.0]
    assert [c.result for c in cmds if c.name != "gripper"] == ["ok"] * 7
    stamps = [c.timestamp.ToNanoseconds() for c in cmds]
    assert stamps == sorted(stamps)


def test_telemetry_is_recorded_while_connected(live_flight) -> None:
    path, _out = live_flight
    rec = open_recording(path)
    summary = rec.summary().topics
    assert 20.0 <= summary["/vehicle/state"].rate_hz <= 55.0
    states = [m for _, _, m in rec.messages(["/vehicle/state"])]
    assert max(-s.pos_ned_m.z for s in states) == pytest.approx(ALT_M, abs=0.25)
    assert any(s.armed and not s.landed for s in states) and states[-1].landed
    for s in states:
        assert math.isclose(math.hypot(s.q_wxyz.w, s.q_wxyz.x, s.q_wxyz.y, s.q_wxyz.z), 1.0, abs_tol=1e-3)
    assert math.dist((states[-1].pos_ned_m.x, states[-1].pos_ned_m.y), TARGET_NED_M[:2]) < 0.3  # landed there

    modes = [m for _, _, m in rec.messages(["/vehicle/mode"])]
    names = [m.name for m in modes]
    for name in ("AUTO.TAKEOFF", "OFFBOARD", "AUTO.LOITER", "AUTO.LAND"):
        assert name in names
    assert not modes[-1].armed and modes[-1].landed_state == 1  # the link saw the auto-disarm
    offboard = next(m for m in modes if m.name == "OFFBOARD")
    assert (offboard.px4_main_mode, offboard.armed) == (6, True) and offboard.landed_state in (2, 3)  # air, takeoff

    rotors = [m for _, _, m in rec.messages(["/vehicle/rotors"])]
    assert summary["/vehicle/rotors"].rate_hz > 15.0  # asked for 25 Hz (the sim's default is 10)
    flying = [r for r in rotors if sum(r.actuator_output) > 0.8]
    assert flying and all(len(r.actuator_output) == 4 and not r.thrust_measured for r in flying)
    hover_u = sum(sum(r.actuator_output) / 4 for r in flying) / len(flying)
    assert hover_u == pytest.approx(math.sqrt(2.0 * 9.81 / 4 / 20.0), abs=0.08)  # f = CT u^2, CT = 20 N


def test_the_same_script_replays_its_recording_without_divergence(live_flight) -> None:
    path, live = live_flight

    async def replay() -> tuple[dict, str, int]:
        async with open_vehicle(f"replay://{path}?strict=1") as vehicle:
            out = await script(vehicle)
            return out, vehicle.commands.report(), len(vehicle.commands.divergences)

    out, report, divergences = asyncio.run(asyncio.wait_for(replay(), 60))
    assert divergences == 0, report
    assert "8 matched" in report and "0 recorded but not received" in report
    assert "(recorded)" in out["gripper_error"]  # the live refusal, raised again
    assert math.dist(out["reached"], live["reached"]) < 0.05


def test_a_failing_recorder_never_stops_a_command(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "closed.mcap")
    rec.close()
    recording = LinkRecording(rec)

    async def commands() -> None:
        async with recording.command("kill"):
            pass
        with pytest.raises(VehicleCommandFailed):
            async with recording.command("arm"):
                raise VehicleCommandFailed("arm failed: DENIED")

    asyncio.run(commands())
    assert recording.errors == 2


def test_outcomes_round_trip_to_the_errors_they_came_from() -> None:
    assert outcome(None) == "ok"
    raise_outcome(outcome(None))
    with pytest.raises(VehicleCommandFailed, match="DENIED"):
        raise_outcome(outcome(VehicleCommandFailed("arm failed: DENIED")))
    with pytest.raises(DeviceTimeout, match="no answer"):
        raise_outcome(outcome(DeviceTimeout("land: no answer within 10 s")))
    with pytest.raises(ValueError, match="unknown vehicle command"):
        command_message("jump")
    assert len(set(COMMAND_NAMES)) == 11


def test_flight_modes_map_to_px4_modes_and_back() -> None:
    for mode, (main, sub, _name) in PX4_MODES.items():
        assert flight_mode_of(main, sub) == mode
    assert flight_mode_of(6, 3) == MavsdkFlightMode.OFFBOARD  # sub mode only counts in AUTO
    assert flight_mode_of(42, 0) == MavsdkFlightMode.UNKNOWN
