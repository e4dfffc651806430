"""The simulated morphing quadrotor: its physics and PX4-like firmware stepped together at 1 kHz.

:class:`SimVehicle` ties the room's models together: :mod:`~bench.sim.vehicle.dynamics` (the rigid
body), :mod:`~bench.sim.vehicle.flight_controller` (eq 15-22), :mod:`~bench.sim.vehicle.commander`
(modes and failsafes), :mod:`~bench.sim.vehicle.land_detector`, :mod:`~bench.sim.vehicle.noise`,
:mod:`~bench.sim.vehicle.battery`, :mod:`~bench.sim.vehicle.servos` (the arms) and
:mod:`~bench.sim.vehicle.payload` (the gripper). It has no clock of its own:
:meth:`SimVehicle.step` advances it by whole 1 ms ticks (the MAVLink face paces it in real time,
:mod:`bench.sim.lockstep` as fast as it can). Every public method takes one internal lock, so
commands may come from another thread than the one stepping.

What the firmware sees (its *estimate*, in the snapshot as ``pos_ned_m``, ``q_wxyz`` ...) is the
truth plus seeded noise (:class:`~bench.sim.vehicle.noise.NoiseSpec`); the truth is in the
``true_*`` fields of the :class:`~bench.sim.vehicle.snapshot.VehicleSnapshot`.

Two vehicle specs: the ``plant`` is the physics (mass split, payload height, rotor positions,
thrust limits and spread, the rotor power law the battery pays, the servos), the truth the
snapshot reports; the ``model`` is what the firmware was configured with (its parameters'
defaults, the conventional controller's nominal airframe, the gravity it assumes). Both default
to the paper's vehicle; a plant file (``bench sim --plant``) makes them differ.

Firmware: ``modified`` (the default) is the PX4 with the ``MQ_*`` contract, whose controller takes
the companion's model at once (``MQ_CTRL_MODE``); ``stock`` is PX4 as it ships: no ``MQ_*`` name,
the allocation of ``CA_ROTORn_PX/PY`` (:func:`~bench.sim.vehicle.flight_controller.stock_model`), and
a change of those made while armed held back until the vehicle disarms, as PX4's control allocator
does (``src/modules/control_allocator/ControlAllocator.cpp``, ``ControlAllocator::Run``: ``if
(_parameter_update_sub.updated() && !_armed)`` in PX4 v1.13-v1.15: the update stays unread while
armed, so the first run after the disarm takes it). Rate gains and ``MPC_*`` limits apply at once in
both, as PX4's controllers re-read them on every parameter update.

Arms: :meth:`SimVehicle.command_arms` sets goals for the internal servo model (each arm moves at
<= ``spec.servo.max_speed_rad_s``). An external servo simulation takes over with
:meth:`SimVehicle.set_arm_source`: a callable returning the measured angles (rad, 4 values),
polled at 250 Hz; the goals then only appear in the snapshot (``theta_goal_rad``). The mass
properties and rotor positions follow the measured angles (recomputed at 250 Hz while they move).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np

from bench.devices.vehicle.firmware import FIRMWARES, Firmware
from bench.errors import InvalidMorphology, ParamError
from bench.model.control import Quat, Vec3, quat_from_euler, quat_to_euler, yaw_of
from bench.model.geometry import X_CONFIG_RAD, rotor_positions_body_m
from bench.model.mass import mass_properties
from bench.model.vehicle import Payload, VehicleSpec
from bench.sim.vehicle.battery import Battery
from bench.sim.vehicle.commander import (
    SEV_INFO,
    SEV_WARNING,
    Commander,
    CommandResult,
    OffboardSetpoint,
    Reply,
)
from bench.sim.vehicle.dynamics import RigidBody
from bench.sim.vehicle.flight_controller import (
    ATTITUDE_EVERY,
    POSITION_EVERY,
    FlightController,
    Limits,
    control_model,
    gains_from_params,
    output_scale,
)
from bench.sim.vehicle.gain_sets import airframe_rate_scale
from bench.sim.vehicle.land_detector import LandDetector
from bench.sim.vehicle.mission import MissionStatus, PlanItem
from bench.sim.vehicle.noise import NoiseSpec, SensorNoise
from bench.sim.vehicle.param_defs import ParamStore
from bench.sim.vehicle.payload import Gripper, check_payload
from bench.sim.vehicle.servos import ArmServos, ArmSource
from bench.sim.vehicle.setpoints import position_target
from bench.sim.vehicle.snapshot import VehicleSnapshot
from bench.vehicles import load_vehicle

NAN = float("nan")
DT_S = 0.001
#: PX4 SITL's default home
HOME_LAT_LON_ALT = (47.397742, 8.545594, 488.0)
#: motor output when armed on the ground (PX4 idle), normalised u
IDLE_OUTPUT = 0.1
#: the arms / external source are polled and the mass properties rebuilt every this many ticks
ARM_EVERY = 4
#: on the ground, a collective below this fraction of the model weight freezes the integrators
LOW_THRUST_FRACTION = 0.3


class SimVehicle:
    """The simulated vehicle and its firmware. See the module docstring and ``docs/sim.md``.

    :param plant: the vehicle's physics, the truth (default: the paper's, ``bench/vehicles/paper.toml``)
    :param model: the vehicle the firmware's defaults and nominal model are of (default: the paper's)
    :param params: firmware parameter values over
        :data:`bench.sim.vehicle.param_defs.DEFAULT_PARAMS` (unknown names or bad values raise
        :class:`bench.errors.ParamError`)
    :param vehicle: ``morphing``, or ``fixed`` (a conventional quadrotor: arms stay at 45 deg)
    :param controller: ``adaptive`` / ``conventional``, or None to follow ``MQ_CTRL_MODE``
        (when given, it sets that parameter); the stock firmware has only its own (None or
        ``conventional``)
    :param firmware: ``modified`` (the ``MQ_*`` contract) or ``stock`` (PX4 as it ships)
    :param payload: carried (attached) from the start
    :param seed: seeds every random process
    :param noise: True for the default :class:`NoiseSpec`, False for none, or a NoiseSpec
    """

    dt_s = DT_S
    home_lat_lon_alt = HOME_LAT_LON_ALT

    def __init__(
        self,
        plant: VehicleSpec | None = None,
        *,
        model: VehicleSpec | None = None,
        params: Mapping[str, float] | None = None,
        vehicle: Literal["morphing", "fixed"] = "morphing",
        controller: Literal["adaptive", "conventional"] | None = None,
        firmware: Firmware = "modified",
        payload: Payload | None = None,
        seed: int = 0,
        noise: bool | NoiseSpec = True,
    ) -> None:
        if vehicle not in ("morphing", "fixed"):
            raise ParamError(f"vehicle must be 'morphing' or 'fixed', got {vehicle!r}")
        if controller not in (None, "adaptive", "conventional"):
            raise ParamError(f"controller must be 'adaptive' or 'conventional', got {controller!r}")
        if firmware not in FIRMWARES:
            raise ParamError(f"firmware must be one of {', '.join(FIRMWARES)}, got {firmware!r}")
        if firmware == "stock" and controller == "adaptive":
            raise ParamError(
                "the stock firmware has no adaptive controller (MQ_CTRL_MODE): it flies its CA_ROTOR* "
                "allocation with the nominal mass; use firmware 'modified' for eq (15)-(21)"
            )
        #: the physics (truth) and the firmware's nominal vehicle
        self.plant = plant if plant is not None else load_vehicle()
        self.model = model if model is not None else load_vehicle()
        self.kind = vehicle
        self._lock = threading.RLock()
        self.firmware: Firmware = firmware
        self._params = ParamStore(self.model, params, firmware=firmware)
        #: stock firmware: a parameter update that came while armed, waiting for the disarm to reach the allocator
        self.allocation_pending = False
        if controller is not None and firmware == "modified":
            self._params.set("MQ_CTRL_MODE", 1.0 if controller == "adaptive" else 0.0)
        self._noise = SensorNoise(
            NoiseSpec.of(noise), seed, dt_position_s=DT_S * POSITION_EVERY, dt_attitude_s=DT_S * ATTITUDE_EVERY
        )

        rotor = self.plant.rotor
        self.body = RigidBody(
            dt_s=DT_S,
            gravity_m_s2=self.plant.gravity_m_s2,
            max_thrust_n=rotor.max_thrust_n,
            time_constant_s=rotor.time_constant_s,
            yaw_coeff_m=rotor.yaw_coeff_m,
            # the seeded spread and the plant's fixed one
            thrust_scale=[n * p for n, p in zip(self._noise.thrust_scale, rotor.thrust_scale, strict=True)],
        )
        self._arms = ArmServos(
            X_CONFIG_RAD,
            self.plant.theta_bounds_rad,
            self.plant.servo.max_speed_rad_s,
            warn=lambda text: self.commander.emit(SEV_WARNING, text),
        )
        self._fixed_warned = False
        self._gripper = Gripper(payload)
        self._rebuild_mass(internal=True)
        self.body.place(self.body.rest_position((0.0, 0.0)))

        self.commander = Commander(self._params.view, home_ned_m=self.body.pos_ned_m)
        self.commander.on_gripper = self.gripper  # a mission's DO_GRIPPER
        self._battery = Battery(self.plant)
        params = self._params.view
        #: S per axis: the MC_* rate parameters (PX4's normalized torque) -> rad/s^2 (gain_sets)
        self.rate_scale = airframe_rate_scale(self.model)
        self.fc = FlightController(
            control_model(self.model, params),
            Limits.from_params(params),
            gravity_m_s2=self.model.gravity_m_s2,
            dt_s=DT_S,
            gains=gains_from_params(params, self.rate_scale),
        )
        self.fc.use_hte = int(params["MPC_USE_HTE"]) == 1
        self._out_scale = output_scale(self.fc.model, rotor.max_thrust_n)
        self._tick = 0
        self._flying = False
        self._land = LandDetector()
        # estimates
        self._pos_est: Vec3 = self.body.pos_ned_m
        self._vel_est: Vec3 = (0.0, 0.0, 0.0)
        self._q_est: Quat = self.body.q_wxyz
        self._gyro: Vec3 = (0.0, 0.0, 0.0)
        self._cmd_n = [0.0, 0.0, 0.0, 0.0]
        self._idle_n = IDLE_OUTPUT * IDLE_OUTPUT * rotor.max_thrust_n
        #: per-rotor command when not flying: idle when armed on the ground, else 0
        self._ground_cmd_n = 0.0
        self.crashed: str | None = None

    # --- time -----------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Simulated time since start (s)."""
        return self._tick * DT_S

    def step(self, n: int = 1) -> None:
        """Advance ``n`` ticks of 1 ms. A crashed vehicle's time still advances; nothing moves."""
        with self._lock:
            for _ in range(n):
                self._step_one()

    # --- commands (MAVLink face) -------------------------------------------------------------------
    def arm(self, force: bool = False) -> Reply:
        """Arm (denied when crashed, not landed or the battery is critical; ``force`` skips checks)."""
        with self._lock:
            self._sync_commander()
            return self.commander.arm(force)

    def disarm(self, force: bool = False) -> Reply:
        """Disarm (denied in the air unless ``force``: the motors stop and the vehicle falls)."""
        with self._lock:
            self._sync_commander()
            return self.commander.disarm(force)

    def takeoff(self, alt_m: float | None = None) -> Reply:
        """AUTO.TAKEOFF to ``alt_m`` above home (None/NaN: MIS_TAKEOFF_ALT), then AUTO.LOITER."""
        with self._lock:
            self._sync_commander()
            return self.commander.takeoff(alt_m)

    def terminate(self, engage: bool = True) -> Reply:
        """MAV_CMD_DO_FLIGHTTERMINATION: the motors stop now, in the air too (:meth:`Commander.terminate`)."""
        with self._lock:
            self._sync_commander()
            return self.commander.terminate(engage)

    def land(self) -> Reply:
        """AUTO.LAND: descend at MPC_LAND_SPEED; disarm COM_DISARM_LAND s after touchdown."""
        with self._lock:
            self._sync_commander()
            return self.commander.land()

    def set_mode(self, main: int, sub: int = 0) -> Reply:
        """PX4 main/sub mode; OFFBOARD needs a setpoint newer than COM_OF_LOSS_T."""
        with self._lock:
            self._sync_commander()
            return self.commander.set_mode(int(main), int(sub))

    def set_position_setpoint(
        self,
        pos_ned_m: Sequence[float],
        yaw_rad: float = NAN,
        vel_ned_m_s: Sequence[float] | None = None,
        type_mask: int = 0,
    ) -> bool:
        """An offboard SET_POSITION_TARGET_LOCAL_NED; False (ignored) if a used field is bad.

        Mask bits set = ignored: 1/2/4 position x/y/z, 8/16/32 velocity, 1024 yaw; the rules are
        :func:`bench.sim.vehicle.setpoints.position_target`'s.
        """
        target = position_target(pos_ned_m, yaw_rad, vel_ned_m_s, type_mask)
        if target is None:
            return False
        with self._lock:
            sp = OffboardSetpoint(self.time_s, target.pos_ned_m, target.vel_ned_m_s, target.yaw_rad)
            self.commander.offboard_setpoint(sp)
            return True

    def gcs_heartbeat(self, t_s: float | None = None) -> None:
        """A ground-station heartbeat arrived (at sim time ``t_s``, default now)."""
        with self._lock:
            self.commander.gcs_heartbeat(self.time_s if t_s is None else float(t_s))

    def gripper(self, grab: bool) -> Reply:
        """Grab the object within reach (:meth:`set_pickup`) or release the payload."""
        with self._lock:
            gripper = self._gripper
            if grab:
                if gripper.held is not None:
                    return CommandResult.ACCEPTED, ""
                if gripper.within_reach is None:
                    self.commander.emit(SEV_WARNING, "Gripper: nothing within reach")
                    return CommandResult.FAILED, "Gripper: nothing within reach"
                self.grasp(gripper.within_reach)
                gripper.within_reach = None
            elif gripper.held is not None:
                self.release()
            return CommandResult.ACCEPTED, ""

    # --- missions (commander + bench.sim.vehicle.mission) ---------------------------------------
    def upload_mission(self, plan: Sequence[PlanItem], current: int = 0) -> None:
        """Replace the mission (items in local NED); an empty plan clears it."""
        with self._lock:
            self.commander.upload_mission(plan, current)

    def mission_start(self, first: int | None = None) -> Reply:
        """MAV_CMD_MISSION_START: AUTO.MISSION (from item ``first``) and arm."""
        with self._lock:
            self._sync_commander()
            return self.commander.mission_start(first)

    def set_mission_current(self, seq: int) -> bool:
        """Go on from item ``seq`` (False if the mission has none)."""
        with self._lock:
            return self.commander.set_mission_current(int(seq))

    def return_to_launch(self) -> Reply:
        """AUTO.RTL: climb to RTL_RETURN_ALT, fly home, descend to RTL_DESCEND_ALT, land."""
        with self._lock:
            self._sync_commander()
            return self.commander.return_to_launch()

    def mission_status(self) -> MissionStatus:
        """The mission's progress, as MISSION_CURRENT / MISSION_ITEM_REACHED report it."""
        with self._lock:
            c = self.commander
            m = c.mission
            return MissionStatus(
                count=len(m.plan),
                current=m.current,
                reached=m.reached,
                reached_log=tuple(m.reached_log),
                state=m.state(c.mission_active(), c.mission_paused()),
                finished=m.finished,
            )

    def set_pickup(self, payload: Payload | None) -> None:
        """The object the gripper would grab now (None: nothing within reach)."""
        with self._lock:
            self._gripper.within_reach = payload

    def grasp(self, payload: Payload) -> None:
        """Attach ``payload`` now: mass, CoG and inertia change at once (it was at rest)."""
        check_payload(payload)
        with self._lock:
            if not self._gripper.attach(payload):
                return
            self._rebuild_mass(internal=False, captured_kg=payload.mass_kg)
            self.commander.emit(SEV_INFO, f"Gripper: holding {payload.mass_kg:.2f} kg")

    def release(self) -> None:
        """Drop the payload (if any) now."""
        with self._lock:
            if not self._gripper.detach():
                return
            self._rebuild_mass(internal=False)
            self.commander.emit(SEV_INFO, "Gripper: released")

    def command_arms(self, theta_rad: Sequence[float]) -> None:
        """Arm goal angles (rad), clamped to the travel; the servos move at <= their max speed.

        Raises :class:`bench.errors.InvalidMorphology` for anything but four finite numbers.
        The ``fixed`` vehicle ignores the command (one warning event).
        """
        goal = [float(t) for t in theta_rad]
        if len(goal) != 4 or not all(math.isfinite(t) for t in goal):
            raise InvalidMorphology(f"arm goals must be 4 finite angles in rad, got {list(theta_rad)!r}")
        with self._lock:
            if self.kind == "fixed":
                if not self._fixed_warned:
                    self._fixed_warned = True
                    self.commander.emit(SEV_WARNING, "Fixed airframe: arm command ignored")
                return
            self._arms.set_goal(goal)

    def set_arm_source(self, source: ArmSource | None) -> None:
        """Measured arm angles from outside (e.g. the simulated Dynamixel bus), polled at 250 Hz.

        ``source()`` returns four angles in rad (clamped to the travel). If it raises or returns
        garbage the last good angles are kept and one warning event is queued. None restores the
        internal servo model (starting from the current angles).
        """
        with self._lock:
            self._arms.set_source(source)

    def set_battery_remaining(self, fraction: float) -> None:
        """Set the charge (0..1): a sim hook for battery failsafe trials."""
        with self._lock:
            self._battery.set_remaining(float(fraction))
            self.commander.battery_set(self._battery.remaining)

    def place(
        self,
        pos_ned_m: Sequence[float],
        *,
        vel_ned_m_s: Sequence[float] = (0.0, 0.0, 0.0),
        euler_rad: Sequence[float] = (0.0, 0.0, 0.0),
        rates_body_rad_s: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Teleport the body centre (a sim hook for tests and scenario starts).

        Placed in the air, the land detector says airborne at once; an armed vehicle holds there.
        """
        with self._lock:
            roll, pitch, yaw = (float(a) for a in euler_rad)
            q = quat_from_euler(roll, pitch, yaw)
            px, py, pz = (float(v) for v in pos_ned_m)
            vx, vy, vz = (float(v) for v in vel_ned_m_s)
            wx, wy, wz = (float(v) for v in rates_body_rad_s)
            self.body.place((px, py, pz), (vx, vy, vz), q, (wx, wy, wz))
            self._land.reset(self.body.in_contact)
            self._pos_est, self._vel_est, self._q_est = self.body.pos_ned_m, self.body.vel_ned_m_s, q
            if self._flying:
                self.fc.reset(self._pos_est, self._vel_est, yaw_of(q))

    # --- params -----------------------------------------------------------------------------------
    @property
    def allocation_rotors_m(self) -> tuple[tuple[float, float], ...]:
        """The rotor positions (m, body FRD, from the CoG it assumes) the controller's allocation flies."""
        with self._lock:
            return self.fc.model.rotor_xy_m

    @property
    def params(self) -> Mapping[str, float]:
        """Read-only live view of the parameters (change them with :meth:`set_param`)."""
        return self._params.view

    def get_param(self, name: str) -> float | None:
        with self._lock:
            return self._params.get(name)

    def set_param(self, name: str, value: float) -> bool:
        """Set a parameter; applies at once (the controller rebuilds its model and A, its rate gains).

        False for an unknown name or an out-of-range value. A model that cannot be built (inertia
        not positive definite, singular geometry) keeps the previous one and queues a warning.
        """
        with self._lock:
            if not self._params.set(name, value):
                return False
            self._apply_params()
            return True

    def why_invalid(self, name: str, value: float) -> str | None:
        """Why :meth:`set_param` would refuse ``value`` for ``name`` (e.g. its range), or None."""
        with self._lock:
            return self._params.why_invalid(name, value)

    # --- reading ----------------------------------------------------------------------------------
    def pop_events(self) -> list[tuple[int, str]]:
        """(MAV_SEVERITY, text) events since the last call: modes, failsafes, denials, crash."""
        with self._lock:
            return self.commander.pop_events()

    @property
    def payload(self) -> Payload | None:
        return self._gripper.held

    @property
    def state(self) -> VehicleSnapshot:
        """A consistent snapshot of everything (see :class:`VehicleSnapshot`)."""
        with self._lock:
            return self._snapshot()

    # --- internals: one tick -------------------------------------------------------------------------
    def _step_one(self) -> None:
        k = self._tick
        self._tick = k + 1
        if self.crashed is not None:
            return
        body = self.body
        if k % POSITION_EVERY == 0:
            self._slow_tick(k * DT_S)
        if k % ATTITUDE_EVERY == 0:
            self._attitude_tick()
        w = self._noise.gyro(body.rates_body_rad_s)
        self._gyro = w
        cmd = self._cmd_n
        if self._flying:
            f = self.fc.rate_step(w)
            s = self._out_scale
            cmd[0], cmd[1], cmd[2], cmd[3] = f[0] * s[0], f[1] * s[1], f[2] * s[2], f[3] * s[3]
        else:
            cmd[0] = cmd[1] = cmd[2] = cmd[3] = self._ground_cmd_n
        body.step(cmd)
        if body.crashed is not None:
            self.crashed = body.crashed
            cmd[0] = cmd[1] = cmd[2] = cmd[3] = 0.0
            self._flying = False
            self.commander.crash(body.crashed)

    def _slow_tick(self, t_s: float) -> None:
        """100 Hz: estimates, wind, battery, land detector, commander, position loop."""
        body = self.body
        noise = self._noise
        self._pos_est = noise.position(body.pos_ned_m)
        self._vel_est = noise.velocity(body.vel_ned_m_s)
        body.wind_ned_m_s = noise.gust()
        dt = DT_S * POSITION_EVERY
        self._battery.update(body.rotor_thrust_n, dt)
        self._land.update(body.in_contact, body.vel_cog_ned_m_s, dt)
        landed = self._land.landed
        target = self.commander.update(t_s, self._pos_est, yaw_of(self._q_est), landed, self._battery.remaining)
        if self.allocation_pending and not self.commander.armed:
            self._apply_model()  # stock PX4's allocator takes the held-back geometry once disarmed
        fly = target.kind == "fly"
        if fly and not self._flying:
            self.fc.reset(self._pos_est, self._vel_est, yaw_of(self._q_est))
        self._flying = fly
        self._ground_cmd_n = self._idle_n if target.kind == "idle" else 0.0
        # PX4 freezes the integrators while landed, and counts a vehicle spooling up for takeoff
        # (collective above a low-throttle fraction of the model weight) as not landed
        fc = self.fc
        fc.frozen = landed and fc.thrust_n < LOW_THRUST_FRACTION * fc.model.mass_kg * self.model.gravity_m_s2
        if fly:
            self.fc.position_step(
                self._pos_est, self._vel_est, target.pos_ned_m, target.vel_ned_m_s, target.yaw_rad, target.climb_max_m_s
            )

    def _attitude_tick(self) -> None:
        """250 Hz: attitude estimate, arms, attitude loop."""
        q = self._noise.attitude(self.body.q_wxyz)
        self._q_est = q
        self._update_arms(ARM_EVERY * DT_S)
        if self._flying:
            self.fc.attitude_step(q)

    def _update_arms(self, dt_s: float) -> None:
        if self.kind == "fixed":
            return
        if self._arms.update(dt_s):
            self._rebuild_mass(internal=True)

    def _rebuild_mass(self, *, internal: bool, captured_kg: float = 0.0) -> None:
        """Mass properties (eq 13) and rotor positions (eq 1) at the measured angles, into the body."""
        theta = np.asarray(self._arms.theta_rad)
        mp = mass_properties(self.plant, theta, self._gripper.held)
        rotors = rotor_positions_body_m(theta, self.plant.body.width_m, self.plant.arm.length_m)
        self.body.set_mass(mp, rotors.tolist(), internal=internal, captured_mass_kg=captured_kg)

    def _sync_commander(self) -> None:
        """Give the commander the current status before a command (between its 100 Hz updates)."""
        landed, charge = self._land.landed, self._battery.remaining
        self.commander.observe(self.time_s, self._pos_est, yaw_of(self._q_est), landed, charge)

    def _apply_params(self) -> None:
        self.fc.limits = Limits.from_params(self._params.view)
        # PX4's mc_rate_control on parameter_update: new gains at once, the integrators kept
        self.fc.gains = gains_from_params(self._params.view, self.rate_scale, self.fc.gains)
        self.fc.use_hte = int(self._params.view["MPC_USE_HTE"]) == 1
        if self.firmware == "stock" and self.commander.armed:
            # PX4's allocator reads its parameters only while disarmed (see the module docstring):
            # the update waits, and the first allocator run after the disarm takes it
            self.allocation_pending = True
            return
        self._apply_model()

    def _apply_model(self) -> None:
        """Rebuild the controller's model from the parameters (a bad one keeps the previous)."""
        self.allocation_pending = False
        try:
            model = control_model(self.model, self._params.view)
        except ValueError as exc:
            self.commander.emit(SEV_WARNING, f"Controller model not rebuilt: {exc}; keeping the previous one")
            return
        self.fc.model = model
        self._out_scale = output_scale(model, self.plant.rotor.max_thrust_n)

    def _snapshot(self) -> VehicleSnapshot:
        body, fc, c = self.body, self.fc, self.commander
        q = self._q_est
        thrust = body.rotor_thrust_n
        rpm_per_sqrt_n = 60.0 / (2.0 * math.pi * math.sqrt(self.plant.rotor.mu_n_per_rad2_s2))
        cmd, scale, ct = self._cmd_n, self._out_scale, fc.model.thrust_full_n
        cmd_model = [cmd[i] / scale[i] for i in range(4)]
        u = [min(1.0, math.sqrt(f / ct[i])) if f > 0.0 else 0.0 for i, f in enumerate(cmd_model)]
        tgt = c.target
        pa = self._gripper.held
        flying = self._flying
        landed = self._land.landed
        zero = (0.0, 0.0, 0.0)
        return VehicleSnapshot(
            time_s=self.time_s,
            pos_ned_m=self._pos_est,
            vel_ned_m_s=self._vel_est,
            q_wxyz=q,
            rates_body_rad_s=self._gyro,
            euler_rad=quat_to_euler(q),
            true_pos_ned_m=body.pos_ned_m,
            true_vel_ned_m_s=body.vel_ned_m_s,
            true_q_wxyz=body.q_wxyz,
            true_rates_body_rad_s=body.rates_body_rad_s,
            home_pos_ned_m=c.home_ned_m,
            armed=c.armed,
            landed=landed,
            landed_state=c.landed_state(landed),
            in_air=not landed,
            main_mode=c.main_mode,
            sub_mode=c.sub_mode,
            mode_name=c.mode_name,
            battery_voltage_v=self._battery.voltage_v,
            battery_current_a=self._battery.current_a,
            battery_remaining=self._battery.remaining,
            rotor_thrust_n=tuple(thrust),
            rotor_cmd_n=tuple(cmd_model),
            rotor_rpm=tuple([math.sqrt(f) * rpm_per_sqrt_n if f > 0.0 else 0.0 for f in thrust]),
            actuator_output=tuple(u),
            theta_meas_rad=tuple(self._arms.theta_rad),
            theta_goal_rad=tuple(self._arms.goal_rad),
            payload_attached=pa is not None,
            payload_mass_kg=pa.mass_kg if pa is not None else 0.0,
            payload_pos_body_m=(float(pa.pos_body_m[0]), float(pa.pos_body_m[1])) if pa is not None else None,
            crashed=self.crashed,
            mass_kg=body.mass_kg,
            cog_body_m=body.cog_body_m,
            inertia_body_kg_m2=body.inertia_kg_m2,
            controller=fc.model.name,
            f_des_ned_n=fc.f_des_ned_n if flying else zero,
            q_des_wxyz=fc.q_des,
            torque_des_body_n_m=fc.torque_des_n_m if flying else zero,
            collective_thrust_n=fc.thrust_n if flying else 0.0,
            pos_err_ned_m=fc.pos_err_ned_m if flying else zero,
            setpoint_pos_ned_m=tgt.pos_ned_m,
            setpoint_vel_ned_m_s=tgt.vel_ned_m_s,
            setpoint_yaw_rad=tgt.yaw_rad,
        )
