"""The vehicle link device: the autopilot over MAVLink.

- :mod:`.base` — :class:`~.base.Vehicle`, the protocol flight scripts use (met by the link and the replay);
- :mod:`.open` — :func:`~.open.open_vehicle` picks the backend from a connection string
  (``udpin://``, ``udpout://``, ``tcp://``, ``serial://``, ``replay://``; :func:`bench.connect.open_vehicle`
  adds ``sim://``, which starts the SITL in-process);
- :mod:`.hw` — :class:`~.hw.VehicleLink`, MAVSDK-based, for flight scripts (arm, takeoff,
  offboard, land, gripper, parameters, telemetry) with the geofence and e-stop in our code;
- :mod:`.mavlink_session` — :class:`~.mavlink_session.MavlinkSession`, the one pymavlink session
  (identity, heartbeat, the wait for the autopilot, stream rates, parameter reads and writes
  confirmed by their echo) that the two clients below stand on;
- :mod:`.param_client` — :class:`~.param_client.ParamClient`, parameter pull / push against any
  PX4-like vehicle (``bench params``);
- :mod:`.companion_link` — :class:`~.companion_link.CompanionLink`, the companion computer's link
  (streams in, non-blocking parameter pushes out), returning :mod:`.flight_sample`'s
  :class:`~.flight_sample.FlightSample`;
- :mod:`.params_file` — QGC ``.params`` files: read, write, diff;
- :mod:`.param_codec` — PX4's bytewise INT32 encoding in the float field;
- :mod:`.mavlink_dialect` — pymavlink's MAVLink 2 ``common`` dialect plus ESC_STATUS;
- :mod:`.recording` — what the link writes to MCAP (``/vehicle/command``, state, mode, rotors);
- :mod:`.replay` — :class:`~.replay.ReplayVehicle`, the recorded-log backend.
"""
