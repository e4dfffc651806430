"""What the simulated vehicle looks like at one instant: :class:`VehicleSnapshot`.

Estimates (what the firmware sees and PX4 reports) unless the field is ``true_*``; the mass
properties are the truth. :attr:`bench.sim.vehicle.vehicle.SimVehicle.state` takes one.
"""

from __future__ import annotations

from dataclasses import dataclass

from bench.model.control import Quat, Vec3


@dataclass(frozen=True)
class VehicleSnapshot:
    """Everything about the vehicle at one instant. Estimates (what PX4 reports) unless ``true_``."""

    time_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    q_wxyz: Quat
    rates_body_rad_s: Vec3
    euler_rad: Vec3  # roll, pitch, yaw
    true_pos_ned_m: Vec3
    true_vel_ned_m_s: Vec3
    true_q_wxyz: Quat
    true_rates_body_rad_s: Vec3
    home_pos_ned_m: Vec3
    armed: bool
    landed: bool
    landed_state: int  # MAV_LANDED_STATE: 1 on ground, 2 in air, 3 takeoff, 4 landing
    in_air: bool
    main_mode: int
    sub_mode: int
    mode_name: str
    battery_voltage_v: float
    battery_current_a: float
    battery_remaining: float  # 0..1
    rotor_thrust_n: tuple[float, ...]
    rotor_cmd_n: tuple[float, ...]
    rotor_rpm: tuple[float, ...]
    actuator_output: tuple[float, ...]  # u = sqrt(f / CA_ROTORn_CT), 0..1
    theta_meas_rad: tuple[float, ...]
    theta_goal_rad: tuple[float, ...]
    payload_attached: bool
    payload_mass_kg: float
    payload_pos_body_m: tuple[float, float] | None  # where the payload's centre sits (body x, y)
    crashed: str | None
    mass_kg: float  # true, vehicle + payload
    cog_body_m: Vec3  # true, from the body centre
    inertia_body_kg_m2: tuple[Vec3, Vec3, Vec3]  # true, about the CoG
    controller: str  # "adaptive" | "conventional" (the modified firmware) | "stock"
    f_des_ned_n: Vec3
    q_des_wxyz: Quat
    torque_des_body_n_m: Vec3
    collective_thrust_n: float
    pos_err_ned_m: Vec3  # controller reference minus estimate
    setpoint_pos_ned_m: Vec3  # the target being flown (NaN: velocity-controlled axis)
    setpoint_vel_ned_m_s: Vec3
    setpoint_yaw_rad: float
