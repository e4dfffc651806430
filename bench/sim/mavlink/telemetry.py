"""Telemetry the simulated autopilot streams: one packer per MAVLink message, PX4-like rates.

:class:`TelemetryPacker` turns a :class:`bench.sim.vehicle.snapshot.VehicleSnapshot` into MAVLink
messages (sim time as ``time_boot``; the global position is the NED position around the fixed
home on a flat earth). :class:`StreamSchedule` keeps one endpoint's message intervals
(``SET_MESSAGE_INTERVAL``) and says which messages are due.

Per-rotor outputs, from which a companion infers the thrusts (thrust = CA_ROTORn_CT * u^2):
ACTUATOR_OUTPUT_STATUS carries u in 0..1 per rotor (PX4's normalised motor output),
SERVO_OUTPUT_RAW the PWM 1000 + 1000 u us (900 us disarmed), ESC_STATUS the rpm, the battery
voltage and each ESC's share of the motor current (in proportion to f^1.5, eq (3)).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

from bench.devices.vehicle.mavlink_dialect import esc_status_message
from bench.devices.vehicle.mavlink_dialect import mavlink as M

EARTH_RADIUS_M = 6_378_137.0
UINT16_MAX = 65535
INT16_MAX = 32767

#: default stream rates (Hz) of every message the sim can stream, like PX4's "onboard" link
DEFAULT_RATES_HZ: dict[int, float] = {
    M.MAVLINK_MSG_ID_SYS_STATUS: 2.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    M.MAVLINK_MSG_ID_ATTITUDE: 20.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 20.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_ALTITUDE: 10.0,
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 10.0,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    M.MAVLINK_MSG_ID_ESC_STATUS: 10.0,
}

#: MAV_SYS_STATUS_SENSOR bits the sim reports present, enabled and (unless failing) healthy
SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
    | M.MAV_SYS_STATUS_PREARM_CHECK
)

#: PX4 main modes with the standard base_mode flags PX4 sets besides CUSTOM_MODE_ENABLED
_MODE_FLAGS = {
    1: M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,  # MANUAL
    2: M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED,  # ALTCTL
    3: M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED,
    4: M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED,  # AUTO
    5: M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED,  # ACRO
    6: M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED,
    7: M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED,  # STABILIZED
}

#: capabilities in AUTOPILOT_VERSION: what this sim really implements
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_GRIPPER
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT  # the mission protocol, bench.sim.mavlink.mission
    | M.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION  # MAV_CMD_DO_FLIGHTTERMINATION, bench.sim.mavlink.commands
)
#: PX4 v1.15.0, FIRMWARE_VERSION_TYPE_OFFICIAL (255) in the low byte
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255
PWM_DISARMED_US = 900


def custom_mode(main_mode: int, sub_mode: int) -> int:
    """PX4's custom_mode: main << 16 | sub << 24."""
    return (int(main_mode) & 0xFF) << 16 | (int(sub_mode) & 0xFF) << 24


def base_mode(main_mode: int, armed: bool) -> int:
    """HEARTBEAT base_mode: CUSTOM_MODE_ENABLED, PX4's flags for the mode, SAFETY_ARMED when armed."""
    flags: int = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | _MODE_FLAGS.get(int(main_mode), 0)
    armed_flag: int = M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
    return flags | armed_flag


def _time_boot_ms(state: Any) -> int:
    return int(state.time_s * 1000.0) & 0xFFFFFFFF


def _time_usec(state: Any) -> int:
    return int(state.time_s * 1e6)


class TelemetryPacker:
    """Builds telemetry messages from vehicle snapshots; integrates the charge and energy drawn.

    :param home_lat_lon_alt: home (deg, deg, m AMSL) the NED origin sits at
    :param params: the live parameters (BAT_LOW_THR / BAT_CRIT_THR set the battery charge state)
    :param uid: the autopilot's unique id in AUTOPILOT_VERSION
    """

    def __init__(self, home_lat_lon_alt: tuple[float, float, float], *, params: Mapping[str, float], uid: int) -> None:
        self.home_lat_deg, self.home_lon_deg, self.home_alt_m = (float(v) for v in home_lat_lon_alt)
        self.params = params
        self.uid = uid
        self.consumed_mah = 0.0
        self.consumed_wh = 0.0
        self._last_time_s: float | None = None
        self.prearm_ok = True
        self._builders: dict[int, Callable[[Any], M.MAVLink_message]] = {
            M.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            M.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self.attitude_quaternion,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: self.gps_raw_int,
            M.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            M.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            M.MAVLINK_MSG_ID_ALTITUDE: self.altitude,
            M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: self.actuator_output_status,
            M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: self.servo_output_raw,
            M.MAVLINK_MSG_ID_ESC_STATUS: self.esc_status,
            M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: lambda _s: self.autopilot_version(),
            M.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
        }

    @property
    def message_ids(self) -> frozenset[int]:
        """Every message id :meth:`build` can make (REQUEST_MESSAGE answers these)."""
        return frozenset(self._builders)

    def build(self, msg_id: int, state: Any) -> M.MAVLink_message | None:
        """The message ``msg_id`` for ``state``, or None if the sim does not produce it."""
        builder = self._builders.get(msg_id)
        return None if builder is None else builder(state)

    def integrate(self, state: Any) -> None:
        """Accumulate the charge (mAh) and energy (Wh) drawn since the previous call."""
        if self._last_time_s is not None:
            dt_s = max(0.0, state.time_s - self._last_time_s)
            current_a = max(0.0, float(state.battery_current_a))
            self.consumed_mah += current_a * dt_s / 3.6
            self.consumed_wh += current_a * float(state.battery_voltage_v) * dt_s / 3600.0
        self._last_time_s = state.time_s

    # --- position helpers ---------------------------------------------------------------
    def lat_lon_alt(self, pos_ned_m: Any) -> tuple[float, float, float]:
        """(lat deg, lon deg, alt m AMSL) of a NED position around home (flat earth)."""
        north, east, down = (float(v) for v in pos_ned_m)
        lat = self.home_lat_deg + math.degrees(north / EARTH_RADIUS_M)
        lon = self.home_lon_deg + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(self.home_lat_deg))))
        return lat, lon, self.home_alt_m - down

    def ned_of(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> tuple[float, float, float]:
        """The NED position (m) of (lat, lon, AMSL altitude): the inverse of :meth:`lat_lon_alt`."""
        north = math.radians(lat_deg - self.home_lat_deg) * EARTH_RADIUS_M
        east = math.radians(lon_deg - self.home_lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(self.home_lat_deg))
        return north, east, self.home_alt_m - alt_amsl_m

    # --- messages -----------------------------------------------------------------------
    def heartbeat(self, state: Any) -> M.MAVLink_message:
        status = M.MAV_STATE_EMERGENCY if state.crashed else M.MAV_STATE_ACTIVE if state.armed else M.MAV_STATE_STANDBY
        return M.MAVLink_heartbeat_message(
            M.MAV_TYPE_QUADROTOR,
            M.MAV_AUTOPILOT_PX4,
            base_mode(state.main_mode, state.armed),
            custom_mode(state.main_mode, state.sub_mode),
            status,
            3,
        )

    def sys_status(self, state: Any) -> M.MAVLink_message:
        health = SENSORS if self.prearm_ok else SENSORS & ~M.MAV_SYS_STATUS_PREARM_CHECK
        if state.crashed:
            health &= ~(M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
        return M.MAVLink_sys_status_message(
            SENSORS,
            SENSORS,
            health,
            250,
            round(state.battery_voltage_v * 1000.0),
            round(state.battery_current_a * 100.0),
            round(100.0 * state.battery_remaining),
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def extended_sys_state(self, state: Any) -> M.MAVLink_message:
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, int(state.landed_state))

    def attitude(self, state: Any) -> M.MAVLink_message:
        roll, pitch, yaw = (float(v) for v in state.euler_rad)
        p, q, r = (float(v) for v in state.rates_body_rad_s)
        return M.MAVLink_attitude_message(_time_boot_ms(state), roll, pitch, yaw, p, q, r)

    def attitude_quaternion(self, state: Any) -> M.MAVLink_message:
        w, x, y, z = (float(v) for v in state.q_wxyz)
        p, q, r = (float(v) for v in state.rates_body_rad_s)
        return M.MAVLink_attitude_quaternion_message(_time_boot_ms(state), w, x, y, z, p, q, r, [0.0] * 4)

    def local_position_ned(self, state: Any) -> M.MAVLink_message:
        x, y, z = (float(v) for v in state.pos_ned_m)
        vx, vy, vz = (float(v) for v in state.vel_ned_m_s)
        return M.MAVLink_local_position_ned_message(_time_boot_ms(state), x, y, z, vx, vy, vz)

    def _heading_cdeg(self, state: Any) -> int:
        return round(math.degrees(float(state.euler_rad[2])) * 100.0) % 36000

    def global_position_int(self, state: Any) -> M.MAVLink_message:
        lat, lon, alt = self.lat_lon_alt(state.pos_ned_m)
        vx, vy, vz = (round(float(v) * 100.0) for v in state.vel_ned_m_s)
        return M.MAVLink_global_position_int_message(
            _time_boot_ms(state),
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000.0),
            round(-float(state.pos_ned_m[2]) * 1000.0),
            vx,
            vy,
            vz,
            self._heading_cdeg(state),
        )

    def gps_raw_int(self, state: Any) -> M.MAVLink_message:
        lat, lon, alt = self.lat_lon_alt(state.pos_ned_m)
        vn, ve = float(state.vel_ned_m_s[0]), float(state.vel_ned_m_s[1])
        speed_cm_s = round(math.hypot(vn, ve) * 100.0)
        cog_cdeg = round(math.degrees(math.atan2(ve, vn)) * 100.0) % 36000 if speed_cm_s > 0 else UINT16_MAX
        return M.MAVLink_gps_raw_int_message(
            _time_usec(state),
            M.GPS_FIX_TYPE_3D_FIX,
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000.0),
            70,
            100,
            speed_cm_s,
            cog_cdeg,
            14,
        )

    def battery_status(self, state: Any) -> M.MAVLink_message:
        cells = 6
        cell_mv = round(state.battery_voltage_v * 1000.0 / cells)
        voltages = [cell_mv] * cells + [UINT16_MAX] * (10 - cells)
        remaining = float(state.battery_remaining)
        low, crit = self.params.get("BAT_LOW_THR", 0.15), self.params.get("BAT_CRIT_THR", 0.07)
        charge = (
            M.MAV_BATTERY_CHARGE_STATE_OK
            if remaining > low
            else M.MAV_BATTERY_CHARGE_STATE_LOW
            if remaining > crit
            else M.MAV_BATTERY_CHARGE_STATE_CRITICAL
        )
        return M.MAVLink_battery_status_message(
            0,
            M.MAV_BATTERY_FUNCTION_ALL,
            M.MAV_BATTERY_TYPE_LIPO,
            INT16_MAX,
            voltages,
            round(state.battery_current_a * 100.0),
            round(self.consumed_mah),
            round(self.consumed_wh * 36.0),
            round(100.0 * remaining),
            0,
            charge,
            [0] * 4,
            0,
            0,
        )

    def home_position(self, state: Any) -> M.MAVLink_message:
        x, y, z = (float(v) for v in state.home_pos_ned_m)
        lat, lon, alt = self.lat_lon_alt((x, y, z))
        return M.MAVLink_home_position_message(
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000.0),
            x,
            y,
            z,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            _time_usec(state),
        )

    def altitude(self, state: Any) -> M.MAVLink_message:
        height_m = -float(state.pos_ned_m[2])
        amsl = self.home_alt_m + height_m
        return M.MAVLink_altitude_message(_time_usec(state), amsl, amsl, height_m, height_m, height_m, height_m)

    def actuator_output_status(self, state: Any) -> M.MAVLink_message:
        u = [float(v) for v in state.actuator_output] if state.armed else [0.0] * 4
        return M.MAVLink_actuator_output_status_message(_time_usec(state), 0b1111, u + [0.0] * 28)

    def servo_output_raw(self, state: Any) -> M.MAVLink_message:
        if state.armed:
            pwm = [round(1000.0 + 1000.0 * min(1.0, max(0.0, float(v)))) for v in state.actuator_output]
        else:
            pwm = [PWM_DISARMED_US] * 4
        return M.MAVLink_servo_output_raw_message(_time_usec(state) & 0xFFFFFFFF, 0, *pwm, 0, 0, 0, 0)

    def esc_status(self, state: Any) -> M.MAVLink_message:
        voltage_v = float(state.battery_voltage_v)
        loads = [max(0.0, float(f)) ** 1.5 for f in state.rotor_thrust_n]  # eq (3): P_i ~ f_i^1.5
        total = sum(loads)
        current_a = max(0.0, float(state.battery_current_a))
        currents = [current_a * load / total if total > 0 else 0.0 for load in loads]
        rpm = [round(float(v)) for v in state.rotor_rpm]
        return esc_status_message(0, _time_usec(state), rpm, [voltage_v] * 4, currents)

    def autopilot_version(self) -> M.MAVLink_message:
        return M.MAVLink_autopilot_version_message(
            CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, list(b"bench-mq"), [0] * 8, [0] * 8, 0, 0, self.uid, [0] * 18
        )


class StreamSchedule:
    """Message intervals of one endpoint and the sim time each stream is next due.

    Intervals follow SET_MESSAGE_INTERVAL: ``interval_us`` > 0 sets it, 0 restores the default,
    -1 stops the stream. Only messages with a default rate can be scheduled.
    """

    def __init__(self, defaults_hz: Mapping[int, float] = DEFAULT_RATES_HZ) -> None:
        self._defaults_s = {mid: 1.0 / hz for mid, hz in defaults_hz.items() if hz > 0}
        self._interval_s: dict[int, float] = dict(self._defaults_s)
        self._next_s: dict[int, float] = {}
        self._earliest_s = -math.inf  # no stream is due before this

    def set_interval(self, msg_id: int, interval_us: float, now_s: float) -> None:
        """Apply SET_MESSAGE_INTERVAL for ``msg_id`` (KeyError for a message without a default)."""
        default_s = self._defaults_s[msg_id]
        self._next_s.pop(msg_id, None)
        if interval_us < 0:
            self._interval_s.pop(msg_id, None)
            return
        self._interval_s[msg_id] = default_s if interval_us == 0 else interval_us * 1e-6
        self._earliest_s = min(self._earliest_s, now_s)

    def interval_us(self, msg_id: int) -> int:
        """Current interval in us (-1 when the stream is off), as MESSAGE_INTERVAL reports it."""
        interval = self._interval_s.get(msg_id)
        return -1 if interval is None else round(interval * 1e6)

    def due(self, now_s: float) -> list[int]:
        """The streams due at ``now_s``; each is rescheduled one interval on (no burst after a stall)."""
        if now_s < self._earliest_s:
            return []
        out = []
        earliest = math.inf
        for msg_id, interval in self._interval_s.items():
            nxt = self._next_s.get(msg_id, now_s)
            if now_s >= nxt:
                out.append(msg_id)
                nxt += interval
                if nxt <= now_s:
                    nxt = now_s + interval
                self._next_s[msg_id] = nxt
            earliest = min(earliest, nxt)
        self._earliest_s = earliest
        return out
