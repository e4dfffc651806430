"""Fly the simulated vehicle with the real MAVSDK 4 (native binding) against `bench sim` in a process.

connect -> health -> takeoff altitude 2 m -> arm -> takeoff -> offboard (1, 0, -2) m NED, hold 5 s
-> stop offboard -> gripper grab / release -> land -> auto-disarm; parameters through MAVSDK's
param plugin; then a second short flight whose script fails (a setpoint outside the geofence)
and the flight guard lands the vehicle. The flight goes through :class:`bench.devices.vehicle.hw.VehicleLink`
(MAVSDK's action, offboard, telemetry, param and gripper plugins); a few checks call the
plugins directly.
"""

from __future__ import annotations

import asyncio
import math
import time
from contextlib import aclosing

import pytest
from mavsdk.asyncio.plugins.telemetry import FlightMode

from bench.devices.vehicle.hw import VehicleLink
from bench.devices.vehicle.params_file import read_params
from bench.errors import FlightLimitExceeded
from bench.sim.mavlink.param_table import FIRMWARE_PARAMS
from tests.sim.mavlink.sim_process import sim_process

TARGET_NED_M = (1.0, 0.0, -2.0)


@pytest.fixture
def sim_port():
    with sim_process("--pickup-mass", "0.5", "--pickup-at", "0", "0.2", "--seed", "7") as port:
        yield port


async def _first(stream, predicate, timeout_s: float = 5.0):
    """The first item of a MAVSDK subscription that satisfies ``predicate`` (TimeoutError if none)."""
    async with asyncio.timeout(timeout_s), aclosing(stream) as items:
        async for item in items:
            if predicate(item):
                return item


async def _collect_texts(link: VehicleLink, into: list[str]) -> None:
    async with aclosing(link.telemetry.subscribe_status_text()) as texts:
        async for t in texts:
            into.append(t.text)


async def _hold_error_m(link: VehicleLink, seconds: float) -> tuple[float, int]:
    """Largest distance from the target over ``seconds``, and the number of samples."""
    worst, n = 0.0, 0
    end = time.monotonic() + seconds
    async with aclosing(link.telemetry.subscribe_position_velocity_ned()) as stream:
        async for pv in stream:
            p = pv.position
            worst = max(worst, math.dist((p.north_m, p.east_m, p.down_m), TARGET_NED_M))
            n += 1
            if time.monotonic() >= end:
                return worst, n
    return worst, n


async def _fly(port: int) -> dict:
    out: dict = {}
    async with asyncio.timeout(120):
        link = await VehicleLink.connect(f"udpin://0.0.0.0:{port}", timeout_s=15)
        async with link:
            texts: list[str] = []
            collector = asyncio.create_task(_collect_texts(link, texts))
            await link.wait_healthy(timeout_s=20)
            health = await link.telemetry.health()
            out["health"] = (health.is_global_position_ok, health.is_home_position_ok, health.is_armable)

            # parameters through MAVSDK's param plugin
            out["px_before"] = await link.param.get_param_float("CA_ROTOR0_PX")
            await link.param.set_param_float("CA_ROTOR0_PX", 0.155)
            out["px_set"] = await link.param.get_param_float("CA_ROTOR0_PX")
            await link.param.set_param_float("CA_ROTOR0_PX", out["px_before"])
            out["ctrl_mode"] = await link.param.get_param_int("MQ_CTRL_MODE")

            async with link.flight_guard():
                await link.arm()
                out["armed"] = await _first(link.telemetry.subscribe_armed(), bool)
                await link.takeoff(2.0, tolerance_m=0.2, timeout_s=30)  # sets MIS_TAKEOFF_ALT = 2 m first
                out["takeoff_alt"] = await link.action.get_takeoff_altitude()
                out["in_air"] = await _first(link.telemetry.subscribe_in_air(), bool)
                await link.start_offboard(TARGET_NED_M)
                await link.wait_flight_mode(FlightMode.OFFBOARD)
                await link.wait_position(TARGET_NED_M, tolerance_m=0.1, timeout_s=20)
                await asyncio.sleep(1.0)  # settle
                out["hold_error_m"], out["hold_samples"] = await _hold_error_m(link, 5.0)
                await link.stop_offboard()
                await link.wait_flight_mode(FlightMode.HOLD)
                await link.gripper(True)
                await asyncio.sleep(0.5)
                await link.gripper(False)
                await asyncio.sleep(0.5)
                await link.land(timeout_s=40)
                out["armed_after_land"] = await link.telemetry.armed()
                out["landed_pos"] = (await link.position()).pos_ned_m

            # a script error in the air: the geofence refuses the setpoint, the guard lands and disarms
            out["guard_error"] = None
            try:
                async with link.flight_guard():
                    await link.arm()
                    await link.takeoff(1.0, timeout_s=20)
                    await link.start_offboard((100.0, 0.0, -1.0))  # 100 m: beyond FlightLimits
            except FlightLimitExceeded as exc:
                out["guard_error"] = str(exc)
            out["armed_after_guard"] = await link.telemetry.armed()
            await asyncio.sleep(0.3)
            collector.cancel()
            out["texts"] = texts
    return out


def test_mavsdk_flies_the_sim(sim_port):
    t0 = time.monotonic()
    r = asyncio.run(_fly(sim_port))
    r["wall_s"] = time.monotonic() - t0
    print(
        f"\nMAVSDK flight: {r['wall_s']:.1f} s wall, hold error max {r['hold_error_m']:.3f} m "
        f"over {r['hold_samples']} samples"
    )
    assert r["health"] == (True, True, True)
    firmware_px = next(e.value for e in read_params(FIRMWARE_PARAMS) if e.name == "CA_ROTOR0_PX")
    assert r["px_before"] == pytest.approx(firmware_px, abs=1e-6)
    assert r["px_set"] == pytest.approx(0.155, abs=1e-6)
    assert r["ctrl_mode"] == 1
    assert r["armed"] and r["in_air"]
    assert r["takeoff_alt"] == pytest.approx(2.0)
    assert r["hold_samples"] > 50
    assert r["hold_error_m"] < 0.2
    assert "Gripper: holding 0.50 kg" in r["texts"] and "Gripper: released" in r["texts"]
    assert r["armed_after_land"] is False
    assert r["landed_pos"][2] > -0.2  # on the ground
    assert any("Disarmed" in t for t in r["texts"])
    assert "more than 20 m from home" in r["guard_error"]
    assert r["armed_after_guard"] is False
