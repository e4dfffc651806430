"""A MAVSDK 4 mission on `bench sim` (real time, run 2x faster than real time with --speed 2).

MAVSDK's Mission plugin (the one the issue names: it failed with INT_MESSAGES_NOT_SUPPORTED before the
sim had the mission protocol): upload take-off, one waypoint with a 2 s hold and return-to-launch after
the mission (MAVSDK appends MAV_CMD_NAV_RETURN_TO_LAUNCH), download it back, arm, start, follow the
progress to the last item, and the RTL lands and disarms at home. Then the bench's own link
(VehicleLink, MAVSDK's MissionRaw) uploads a mission with DO_GRIPPER items, which the sim accepts.
"""

from __future__ import annotations

import asyncio
import math
import time

import pytest
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan

from bench.devices.vehicle.base import MissionItem as BenchItem
from bench.devices.vehicle.hw import VehicleLink
from tests.sim.mavlink.sim_process import sim_process

SPEED = 2.0


@pytest.fixture
def sim_port():
    with sim_process("--seed", "5", "--speed", str(SPEED)) as port:
        yield port


def _item(lat: float, lon: float, alt_m: float, *, hold_s: float = math.nan, takeoff: bool = False) -> MissionItem:
    return MissionItem(
        latitude_deg=lat,
        longitude_deg=lon,
        relative_altitude_m=alt_m,
        speed_m_s=math.nan,
        is_fly_through=False,
        loiter_time_s=hold_s,
        acceptance_radius_m=0.3,
        vehicle_action=MissionItem.VehicleAction.TAKEOFF if takeoff else MissionItem.VehicleAction.NONE,
    )


async def _fly(port: int) -> dict:
    out: dict = {}
    async with await VehicleLink.connect(f"udpin://0.0.0.0:{port}", timeout_s=15) as link:
        await link.wait_healthy(timeout_s=20)
        home = await link._wait_for("home", link.telemetry.subscribe_home(), lambda _h: True, 10)
        lat0, lon0 = home.latitude_deg, home.longitude_deg
        north_deg = math.degrees(1.5 / 6_378_137.0)  # 1.5 m north
        mission = MissionAsync(link.system)
        plan = MissionPlan([_item(lat0, lon0, 2.0, takeoff=True), _item(lat0 + north_deg, lon0, 2.0, hold_s=2.0)])
        await mission.set_return_to_launch_after_mission(True)
        t0 = time.monotonic()
        await mission.upload_mission(plan)
        out["upload_s"] = time.monotonic() - t0
        back = await mission.download_mission()
        out["downloaded"] = len(back.mission_items)
        await link.arm()
        t0 = time.monotonic()
        await mission.start_mission()
        async with asyncio.timeout(60):
            async for progress in mission.subscribe_mission_progress():
                if progress.total > 0 and progress.current >= progress.total:
                    break
        out["mission_s"] = time.monotonic() - t0
        await link.wait_disarmed(timeout_s=60)
        out["flight_s"] = time.monotonic() - t0
        out["end"] = await link.position()
        # the bench's own link: a mission with DO_GRIPPER items (MissionRaw), uploaded and downloaded
        await link.upload_mission(
            [
                BenchItem("takeoff", (0.0, 0.0, -2.0)),
                BenchItem("gripper", grab=True),
                BenchItem("waypoint", (0.0, 0.0, -2.0), hold_s=1.0),
                BenchItem("gripper", grab=False),
                BenchItem("land"),
            ]
        )
        out["raw"] = [i.command for i in await link.mission_raw.download_mission()]
    return out


@pytest.mark.timeout(150)
def test_a_mavsdk_mission_flies_to_the_end_and_returns(sim_port: int) -> None:
    out = asyncio.run(_fly(sim_port))
    assert out["downloaded"] == 2  # MAVSDK's Mission plugin reassembles its own items
    end = out["end"].pos_ned_m
    assert math.hypot(end[0], end[1]) < 0.5  # landed back at home
    assert out["raw"] == [22, 211, 16, 211, 21]
    print(
        f"\nmission upload {out['upload_s']:.2f} s, start -> last item {out['mission_s']:.1f} s, "
        f"start -> disarmed {out['flight_s']:.1f} s wall at speed {SPEED:g}"
    )
