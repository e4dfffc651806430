"""Every exception the bench raises on purpose, in one place.

``UserError`` and its subclasses are errors a user can cause (bad input, a bad file, a
device that is not there): the CLI prints their message on one line and exits with
status 2, the service answers 4xx. Anything else escaping is a bug.

Sections are per area; append new exceptions to your area's section.
"""

from __future__ import annotations


class BenchError(Exception):
    """Base of every bench exception."""


class UserError(BenchError):
    """An error the user can fix: shown as one line, CLI exit status 2, HTTP 4xx."""

    #: the offending field or argument, when there is one (used by the service's 4xx body)
    field: str | None = None

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        if field is not None:
            self.field = field


# --- specs and model -------------------------------------------------------------------
class SpecError(UserError):
    """A vehicle, sweep or trial spec file is missing, malformed or out of range."""


class InfeasiblePayload(UserError):
    """No morphology can carry this payload within the rotor thrust limits."""


class InfeasibleResult(UserError):
    """A method's answer needs a hover thrust outside [0, max_thrust] although some morphology
    carries the payload: the method fell short, and its answer is no result."""


class InvalidMorphology(UserError):
    """Arm angles outside the travel, non-finite, or violating the rotor spacing."""


class InvalidPayload(UserError):
    """A payload mass or position that is negative, NaN or infinite."""


# --- telemetry -------------------------------------------------------------------------
class RecordingError(UserError):
    """A recording cannot be opened or decoded."""


class TruncatedRecording(RecordingError):
    """The recording ends early (no footer / summary); `bench recover` can fix it."""


class CorruptRecording(RecordingError):
    """The recording's bytes are damaged beyond what the reader can skip."""


class UnknownTopic(BenchError):
    """A message was written to a topic that is not in the catalogue (a programming error)."""


class RecorderClosed(BenchError):
    """A message was written to a recorder after it was closed (a programming error)."""


# --- devices ---------------------------------------------------------------------------
class DeviceError(UserError):
    """A device cannot be reached or answered wrongly."""


class BadConnectionString(DeviceError):
    """A connection string (serial://, sim://, replay://, udp://) cannot be parsed."""


class DeviceTimeout(DeviceError):
    """A device did not answer within its deadline."""


class LinkLost(DeviceError):
    """The port or link vanished mid-run; what was measured so far is kept."""


class SafetyTrip(BenchError):
    """A safety limit tripped; the motor was cut. ``limit`` names it."""

    def __init__(self, limit: str, value: float, bound: float, message: str | None = None) -> None:
        self.limit, self.value, self.bound = limit, value, bound
        super().__init__(message or f"safety limit {limit} tripped: {value:.4g} beyond {bound:.4g}")


class ServoFault(BenchError):
    """A servo stopped answering or reported a hardware-error bit."""

    def __init__(self, servo_id: int, reason: str) -> None:
        self.servo_id, self.reason = servo_id, reason
        super().__init__(f"servo {servo_id}: {reason}")


class ServoHardwareError(ServoFault):
    """A servo set hardware-error bits (XM430 address 70) in ``bits``; only a reboot clears them."""

    def __init__(self, servo_id: int, bits: int, reason: str) -> None:
        self.bits = bits
        super().__init__(servo_id, reason)


class ServoSilent(ServoFault):
    """A servo stopped answering: every retry of several polls in a row failed."""


class ReplayDivergence(BenchError):
    """Commands issued to a replay backend differ from those in the recording."""


class VehicleCommandFailed(DeviceError):
    """The autopilot refused or did not acknowledge a command (arm, takeoff, offboard ...)."""


class FlightLimitExceeded(UserError):
    """A setpoint or takeoff altitude lies outside the flight script's geofence; nothing was sent."""


# --- calibration and trials ------------------------------------------------------------
class CalibrationError(UserError):
    """A sweep or a fit cannot be done (too few points, bad CSV, ...)."""


class ParamError(UserError):
    """A firmware parameter file or a parameter transfer failed."""


# --- simulation ------------------------------------------------------------------------
class SimStateError(UserError):
    """A simulator command that does not fit the vehicle's state (e.g. grasping with a full gripper)."""
