"""Where things go in a bench Rerun recording: the timelines and every entity path, in one place.

The converters write to these paths and the blueprints show them, so a path is spelled once.
Paths are relative to a run's root: ``""`` for a single recording, ``"a"`` and ``"b"`` when two
are compared (:func:`under`). Frames: ``world`` is NED (x north, y east, z down), the vehicle's
children are in its body frame FRD (x forward, y right, z down), as everywhere in the bench.
"""

from __future__ import annotations

#: the Rerun application id of every recording and blueprint the bench writes (a viewer applies
#: a blueprint only to recordings of the same application id)
APP_ID = "morphing-bench"

#: timestamp timeline: the MCAP log time of each message (when it was recorded)
LOG_TIME = "log_time"
#: duration timeline: each message's own ``timestamp`` (when it was measured), in seconds from the
#: start of the run, or from the alignment event (``--align``). On a simulated run it is the
#: simulated clock: the lockstep sim's time, the stand twin's clock (which runs faster than the wall).
SAMPLE_TIME = "sample_time"

#: the dashboards, each with its blueprint (bench.dashboards.blueprints) and converter
DASHBOARDS = ("flight", "stand")
#: the roots of compared runs, in the order given
COMPARE_ROOTS = ("a", "b")

# --- the 3-D scene ---------------------------------------------------------------------------
WORLD = "world"
#: Transform3D world NED <- body FRD, from /vehicle/state
VEHICLE = "world/vehicle"
BODY = "world/vehicle/body"
#: one line strip per arm, pivot to rotor centre, at the measured angles (/arms/state)
ARMS = "world/vehicle/arms"
#: one disc per rotor, centred on the rotor
ROTORS = "world/vehicle/rotors"
#: one arrow per rotor, along -z body, its length proportional to the thrust (/vehicle/rotors)
THRUST = "world/vehicle/thrust"
PAYLOAD = "world/vehicle/payload"
COG_TRUTH = "world/vehicle/cog/truth"
COG_ESTIMATE = "world/vehicle/cog/estimate"
#: the whole flown path, in world NED
TRAJECTORY = "world/trajectory"
SETPOINT = "world/setpoint"

# --- time series (flight) --------------------------------------------------------------------
THRUST_N = "plots/rotor_thrust_n"
ARM_THETA_COMMANDED = "plots/arm_theta_deg/commanded"
ARM_THETA_MEASURED = "plots/arm_theta_deg/measured"
ARM_THETA_DECIDED = "plots/arm_theta_deg/decided"
MASS_TRUTH = "plots/mass_kg/truth"
MASS_ESTIMATE = "plots/mass_kg/estimate"
COG_XY_TRUTH = "plots/cog_body_m/truth"
COG_XY_ESTIMATE = "plots/cog_body_m/estimate"
POSITION_ERROR = "plots/position_error_ned_m"
#: sum over the rotors of P = gamma f^1.5 (eq 3) at the recorded thrusts
POWER_MODEL = "plots/electrical_power_w/rotors"
#: the hover power the companion predicted for its chosen morphology
POWER_DECIDED = "plots/electrical_power_w/decided"

# --- events and decisions (flight) -----------------------------------------------------------
FLIGHT_MODE = "events/flight_mode"
LANDED_STATE = "events/landed_state"
PAYLOAD_STATE = "events/payload"
#: the trial's moments as a lane: arm, takeoff, grab, drop, land, abort ... (the latest one holds)
TRIAL = "events/trial"
#: grab, drop, abort, and every other command the vehicle link sent, with its outcome
COMMANDS = "events/commands"
#: foxglove.Log lines of /log
LOG = "events/log"
#: what the companion decided and what it based it on
DECISIONS = "companion/decisions"

# --- the rotor stand -------------------------------------------------------------------------
STAND_THRUST_N = "stand/samples/thrust_n"
STAND_POWER_W = "stand/samples/electrical_power_w"
STAND_THROTTLE_US = "stand/samples/throttle_us"
STAND_PLATEAU_THRUST_N = "stand/plateaus/thrust_n"
STAND_PLATEAU_POWER_W = "stand/plateaus/electrical_power_w"
STAND_COMMANDS = "stand/commands"
#: the P-against-f plane: x = thrust, y = power (scaled; see bench.dashboards.stand)
POWER_CURVE = "stand/power_vs_thrust"
POWER_CURVE_SAMPLES = "stand/power_vs_thrust/samples"
POWER_CURVE_PLATEAUS = "stand/power_vs_thrust/plateaus"
POWER_CURVE_FIT = "stand/power_vs_thrust/fit"
POWER_CURVE_BAND = "stand/power_vs_thrust/fit_ci95"
POWER_CURVE_AXES = "stand/power_vs_thrust/axes"
FIT_REPORT = "stand/fit"

#: a text document per run: which file, what was shown, what was left out and why
RUN_NOTES = "run"

#: where ``--live`` streams a flight: the native viewer spawned here, or the web viewer served on loopback
LIVE_MODES = ("spawn", "web")


def under(root: str, path: str) -> str:
    """``path`` inside a run's root (``""`` for a single run)."""
    return f"{root}/{path}" if root else path
