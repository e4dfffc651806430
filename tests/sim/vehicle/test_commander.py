"""Flight modes, arming rules and failsafes of the simulated autopilot, driven through SimVehicle."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.sim.vehicle.commander import (
    LANDED_IN_AIR,
    LANDED_LANDING,
    LANDED_ON_GROUND,
    LANDED_TAKEOFF,
    SEV_CRITICAL,
    CommandResult,
)
from bench.sim.vehicle.vehicle import SimVehicle

OK, DENIED = CommandResult.ACCEPTED, CommandResult.DENIED
AUTO, OFFBOARD, POSCTL = 4, 6, 3
TAKEOFF, LOITER, LAND = 2, 3, 6


def texts(veh: SimVehicle) -> list[str]:
    return [t for _, t in veh.pop_events()]


def airborne(alt_m: float = 2.0, **kw) -> SimVehicle:
    """A vehicle that took off and holds ``alt_m`` above home."""
    veh = SimVehicle(noise=False, **kw)
    veh.step(100)
    assert veh.arm() == (OK, "")
    assert veh.takeoff(alt_m) == (OK, "")
    veh.step(5000)
    assert veh.state.mode_name == "AUTO.LOITER"
    veh.pop_events()
    return veh


def stream(veh: SimVehicle, seconds: float, pos, yaw=float("nan"), every_s: float = 0.05) -> None:
    """Send the same offboard setpoint at 20 Hz (as MAVSDK does) for ``seconds``."""
    for _ in range(round(seconds / every_s)):
        assert veh.set_position_setpoint(pos, yaw)
        veh.step(round(every_s / veh.dt_s))


# --- arming -----------------------------------------------------------------------------------
def test_arming_rules():
    veh = SimVehicle(noise=False)
    veh.step(10)
    assert veh.arm() == (OK, "") and veh.state.armed
    assert veh.arm() == (OK, "")  # already armed
    assert veh.disarm() == (OK, "") and not veh.state.armed

    veh.set_battery_remaining(0.05)
    result, reason = veh.arm()
    assert result is DENIED and "battery" in reason
    assert veh.arm(force=True)[0] is OK

    falling = SimVehicle(noise=False)
    falling.place((0.0, 0.0, -30.0))
    falling.step(10)
    result, reason = falling.arm()
    assert result is DENIED and "not landed" in reason
    assert any("Arming denied" in t for t in texts(falling))
    assert falling.arm(force=True)[0] is OK  # forced in the air: it catches itself and holds
    falling.step(4000)
    s = falling.state
    assert s.crashed is None and s.in_air and abs(s.true_vel_ned_m_s[2]) < 0.1


def test_disarm_in_the_air_needs_force_and_then_falls():
    veh = airborne()
    result, reason = veh.disarm()
    assert result is DENIED and "not landed" in reason and veh.state.armed
    assert veh.disarm(force=True)[0] is OK
    veh.step(300)
    s = veh.state
    assert not s.armed and s.true_vel_ned_m_s[2] > 2.0 and max(s.rotor_thrust_n) < 0.1


# --- takeoff and land --------------------------------------------------------------------------
def test_takeoff_needs_arming_and_climbs_to_the_altitude():
    veh = SimVehicle(noise=False)
    result, reason = veh.takeoff(2.0)
    assert result is DENIED and "arm" in reason
    veh.arm()
    home_z = veh.state.home_pos_ned_m[2]
    assert veh.takeoff(float("nan")) == (OK, "")  # NaN: MIS_TAKEOFF_ALT
    assert veh.state.mode_name == "AUTO.TAKEOFF"
    veh.step(1000)
    assert veh.state.landed_state == LANDED_TAKEOFF
    veh.step(5000)
    s = veh.state
    assert s.mode_name == "AUTO.LOITER" and s.landed_state == LANDED_IN_AIR
    assert -(s.true_pos_ned_m[2] - home_z) == pytest.approx(veh.get_param("MIS_TAKEOFF_ALT"), abs=0.05)
    assert veh.takeoff(math.inf)[0] is DENIED


def test_a_takeoff_altitude_below_the_vehicle_is_raised_to_it_as_px4_does():
    """PX4's navigator (takeoff.cpp, set_takeoff_position): not refused, "Already higher than takeoff
    altitude", no descent; on the ground nothing to climb, the vehicle stays armed in Hold."""
    veh = SimVehicle(noise=False)
    veh.arm()
    veh.commander.pop_events()
    assert veh.takeoff(-486.0) == (OK, "")  # an AMSL of 2 m sent as if relative, 488 m below home
    assert (SEV_CRITICAL, "Already higher than takeoff altitude") in veh.commander.pop_events()
    veh.step(2000)
    s = veh.state
    assert s.armed and s.landed and s.mode_name == "AUTO.LOITER"
    # in the air, a take-off below the vehicle holds its altitude
    up = airborne(3.0)
    z0 = up.state.true_pos_ned_m[2]
    assert up.takeoff(1.0) == (OK, "")
    up.step(3000)
    assert up.state.true_pos_ned_m[2] == pytest.approx(z0, abs=0.1) and up.state.in_air


def test_land_descends_at_land_speed_detects_touchdown_and_disarms():
    veh = airborne(3.0)
    assert veh.land() == (OK, "")
    veh.step(1500)
    s = veh.state
    assert s.mode_name == "AUTO.LAND" and s.landed_state == LANDED_LANDING
    z0 = s.true_pos_ned_m[2]
    veh.step(1000)
    speed = veh.state.true_pos_ned_m[2] - z0
    assert speed == pytest.approx(veh.get_param("MPC_LAND_SPEED"), abs=0.05)
    for _ in range(100):
        veh.step(100)
        if veh.state.landed:
            break
    touchdown_s = veh.state.time_s
    s = veh.state
    assert s.landed_state == LANDED_ON_GROUND and s.armed and s.crashed is None
    events = texts(veh)
    assert "Landing detected" in events
    veh.step(round((veh.get_param("COM_DISARM_LAND") + 0.2) / veh.dt_s))
    assert not veh.state.armed
    assert "Disarmed: landed" in texts(veh)
    assert veh.state.time_s - touchdown_s < veh.get_param("COM_DISARM_LAND") + 0.6


# --- modes ------------------------------------------------------------------------------------
def test_offboard_needs_a_fresh_setpoint_and_tracks_it():
    veh = airborne()
    result, reason = veh.set_mode(OFFBOARD)
    assert result is DENIED and "setpoint" in reason
    assert veh.set_position_setpoint((1.0, 0.5, -2.5))
    veh.step(round((veh.get_param("COM_OF_LOSS_T") + 0.1) / veh.dt_s))
    assert veh.set_mode(OFFBOARD)[0] is DENIED  # stale now
    assert veh.set_position_setpoint((1.0, 0.5, -2.5), yaw_rad=0.5)
    assert veh.set_mode(OFFBOARD) == (OK, "")
    stream(veh, 6.0, (1.0, 0.5, -2.5), yaw=0.5)
    s = veh.state
    assert s.mode_name == "OFFBOARD"
    assert np.allclose(s.true_pos_ned_m, (1.0, 0.5, -2.5), atol=0.03)
    assert s.euler_rad[2] == pytest.approx(0.5, abs=0.02)


def test_offboard_loss_switches_to_hold_where_it_is():
    veh = airborne()
    veh.set_position_setpoint((0.0, 0.0, -2.5))
    veh.set_mode(OFFBOARD)
    stream(veh, 4.0, (0.0, 0.0, -2.5))
    veh.pop_events()
    veh.step(round(veh.get_param("COM_OF_LOSS_T") * 1000) + 50)
    s = veh.state
    assert (s.main_mode, s.sub_mode) == (AUTO, LOITER)
    assert any("offboard" in t.lower() for t in texts(veh))
    held = s.true_pos_ned_m
    veh.step(3000)
    assert np.allclose(veh.state.true_pos_ned_m, held, atol=0.03)


def test_offboard_velocity_setpoints_honour_the_type_mask():
    veh = airborne()
    vel_only = 0b111 | 1024  # position and yaw ignored
    for _ in range(60):
        assert veh.set_position_setpoint((float("nan"),) * 3, vel_ned_m_s=(1.0, 0.0, 0.0), type_mask=vel_only)
        if veh.state.main_mode != OFFBOARD:
            assert veh.set_mode(OFFBOARD)[0] is OK
        veh.step(50)
    assert veh.state.true_vel_ned_m_s[0] == pytest.approx(1.0, abs=0.05)


def test_hold_and_posctl_hold_position_and_unsupported_modes_say_so():
    veh = airborne()
    assert veh.set_mode(POSCTL) == (OK, "")
    p = veh.state.true_pos_ned_m
    veh.step(2000)
    assert np.allclose(veh.state.true_pos_ned_m, p, atol=0.02)
    for main, sub in ((1, 0), (5, 0), (AUTO, 1)):
        result, reason = veh.set_mode(main, sub)
        assert result is CommandResult.UNSUPPORTED and "not supported" in reason
    result, reason = veh.set_mode(AUTO, 4)  # AUTO.MISSION is a mode, but needs a mission (Commander)
    assert result is CommandResult.DENIED and "no valid mission" in reason
    assert veh.state.mode_name == "POSCTL"


# --- failsafes ----------------------------------------------------------------------------------
def test_gcs_heartbeat_loss_lands_only_after_one_was_seen():
    veh = airborne(params={"COM_DL_LOSS_T": 5})
    veh.step(6000)  # no heartbeat ever: no failsafe
    assert veh.state.mode_name == "AUTO.LOITER"
    veh.gcs_heartbeat()
    veh.step(4000)
    veh.gcs_heartbeat()
    veh.step(4900)
    assert veh.state.mode_name == "AUTO.LOITER"
    veh.step(300)
    assert veh.state.mode_name == "AUTO.LAND"
    assert any("GCS connection lost" in t for t in texts(veh))


def test_low_battery_warns_and_critical_battery_lands():
    veh = airborne()
    veh.set_battery_remaining(0.12)
    veh.step(50)
    assert veh.state.mode_name == "AUTO.LOITER"
    assert any("Low battery" in t for t in texts(veh))
    veh.set_battery_remaining(0.06)
    veh.step(50)
    assert veh.state.mode_name == "AUTO.LAND"
    assert any("battery critical" in t for t in texts(veh))


def test_battery_drains_with_the_rotor_power():
    veh = airborne()
    s0 = veh.state
    veh.step(10_000)
    s1 = veh.state
    power_w = veh.plant.battery.avionics_power_w + veh.plant.rotor.gamma_w_per_n1_5 * sum(
        f**1.5 for f in s1.rotor_thrust_n
    )
    drawn = (s0.battery_remaining - s1.battery_remaining) * veh.plant.battery.usable_energy_wh * 3600
    assert drawn == pytest.approx(power_w * 10.0, rel=0.02)
    assert s1.battery_voltage_v < s0.battery_voltage_v
    assert s1.battery_current_a * s1.battery_voltage_v == pytest.approx(power_w, rel=0.02)
    assert 21.0 < s1.battery_voltage_v < 25.2


# --- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "pos, mask",
    [((float("nan"), 0.0, -2.0), 0), ((0.0, math.inf, -2.0), 0), ((1e9, 0.0, -2.0), 0), ((0.0, 0.0, -1e4 - 1), 0)],
)
def test_bad_setpoints_are_refused_and_the_sim_keeps_flying(pos, mask):
    veh = airborne()
    assert veh.set_position_setpoint((0.0, 0.0, -2.5))
    veh.set_mode(OFFBOARD)
    held = veh.state.true_pos_ned_m
    for _ in range(20):
        assert veh.set_position_setpoint(pos, type_mask=mask) is False
        assert veh.set_position_setpoint((0.0, 0.0, -2.5))
        veh.step(50)
    s = veh.state
    assert s.crashed is None and s.mode_name == "OFFBOARD"
    assert np.all(np.isfinite(s.true_pos_ned_m)) and abs(s.true_pos_ned_m[2] - held[2]) < 1.0
    assert veh.set_position_setpoint((float("nan"), 0.0, -2.5), type_mask=1) is True  # x ignored: fine
    assert veh.set_position_setpoint((0.0, 0.0, -2.5), yaw_rad=math.inf) is False
    assert veh.set_position_setpoint((0.0, 0.0, -2.5), vel_ned_m_s=(1e6, 0, 0)) is False


def test_hold_before_lift_off_goes_back_to_idle():
    veh = SimVehicle(noise=False)
    veh.step(100)
    veh.arm()
    veh.takeoff(2.0)
    veh.step(20)  # still on the ground
    assert veh.state.landed
    assert veh.set_mode(AUTO, LOITER) == (OK, "")
    veh.step(2000)
    s = veh.state
    assert s.landed and s.armed and max(s.rotor_thrust_n) < 0.5
