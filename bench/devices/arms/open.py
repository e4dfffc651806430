"""Open the arms from a connection string: the device's own backends.

    serial:///dev/ttyUSB0?baud=1000000     the XM430 bus on a U2D2 (options: baud, retries, latency_ms)
    replay://run.mcap?timing=recorded       a recording (options: timing=fast|recorded, speed, strict=1)

Every backend also takes ``calibration=PATH`` (default: the project folder's ``calibrations/arms.toml``,
which real servos must have; ``calibration=reference`` is the reference mounting). ``sim://``
(a simulated bus on a new pty, reached through the same driver) is the rig's job:
:func:`bench.connect.open_arms`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bench.devices.arms.base import ArmSet, FaultCallback
from bench.devices.arms.calibration import ArmsCalibration, load_calibration
from bench.devices.arms.hw import DxlArms
from bench.devices.arms.replay import ReplayArms
from bench.devices.uri import ConnectionString, parse
from bench.model.vehicle import VehicleSpec
from bench.telemetry.reader import open_recording
from bench.telemetry.recorder import Recorder

#: options of a Dynamixel bus, real or simulated
BUS_OPTIONS = ("baud", "retries", "latency_ms", "calibration")
_OPTIONS = {"serial": BUS_OPTIONS, "replay": ("timing", "speed", "strict", "calibration")}


def open_arms(
    connection: str,
    *,
    spec: VehicleSpec | None = None,
    calibration: ArmsCalibration | str | Path | None = None,
    recorder: Recorder | None = None,
    on_fault: FaultCallback | None = None,
) -> ArmSet:
    """The arm set named by ``connection`` (``BadConnectionString`` / ``DeviceError`` if not)."""
    cs = parse(connection, allowed=tuple(_OPTIONS))
    cs.check_options(_OPTIONS[cs.scheme])
    cal = resolve_calibration(cs, calibration)
    if cs.scheme == "replay":
        timing = cs.option("timing", "fast")
        return ReplayArms(
            open_recording(cs.target),
            spec=spec,
            calibration=cal,
            timing=timing,  # type: ignore[arg-type]  # ReplayArms checks it
            speed=cs.float_option("speed", 1.0),
            strict=cs.int_option("strict", 0) != 0,
        )
    return DxlArms(cs.target, **bus_arguments(cs, cal, spec, recorder, on_fault))


def bus_arguments(
    cs: ConnectionString,
    calibration: ArmsCalibration,
    spec: VehicleSpec | None,
    recorder: Recorder | None,
    on_fault: FaultCallback | None,
) -> dict[str, Any]:
    """The :class:`DxlArms` keyword arguments a bus connection string gives (real or simulated port)."""
    latency = cs.float_option("latency_ms", -1.0)  # absent: the driver's own
    if latency != -1.0:
        latency = cs.float_option("latency_ms", 0.0, ge=0.0, le=1000.0)
    return {
        "baud": cs.baud(57600),
        "spec": spec,
        "calibration": calibration,
        "retries": cs.int_option("retries", 3, ge=0, le=100),
        "latency_ms": latency if latency >= 0 else None,
        "recorder": recorder,
        "on_fault": on_fault,
    }


def resolve_calibration(cs: ConnectionString, given: ArmsCalibration | str | Path | None) -> ArmsCalibration:
    """The calibration given, else the ``calibration=`` option's file (``reference``: the reference
    mounting), else the project folder's ``calibrations/arms.toml``, which real servos (``serial://``)
    must have (CalibrationError otherwise); a twin or a replay falls back to the reference mounting."""
    if isinstance(given, ArmsCalibration):
        return given
    path = given if given is not None else cs.option("calibration")
    return load_calibration(path, required=cs.scheme == "serial")
