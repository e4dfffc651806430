"""The moments of a run a dashboard marks, and that ``--align`` can put at time zero.

- ``start``: the run's zero (its first sample);
- ``takeoff``: the first /vehicle/mode whose landed state is "taking off" or "in air", else the
  first accepted ``takeoff`` command;
- one per /vehicle/command, named after the command, except the gripper (``grab``, ``drop``) and
  ``kill`` (``abort``); set_param and setpoint commands are too many to be moments and are left out;
- ``mode:NAME`` the first time the autopilot enters a mode (``mode:OFFBOARD``);
- ``arms`` per /arms/command, ``decision`` per /companion/morphology;
- the trial's phases, from /log lines of the part ``trial.phases`` (``NAME: detail``, written after the
  flight by :func:`bench.trials.recording.record_moments`): ``takeoff_start``, ``morph_start``,
  ``morph_end``, ``hold_start``, ``hold_end``, ``crash``, ``abort``;
- on the stand, one per /stand/command, named by its reason (``tare``, ``step 3 up r0`` ...).
"""

from __future__ import annotations

from dataclasses import dataclass

from bench.dashboards.run_loader import Run
from bench.errors import UserError
from bench.telemetry import messages as m
from bench.trials.phases import MOMENTS_LOG_NAME

#: MAV_LANDED_STATE values that mean the vehicle has left the ground
AIRBORNE_LANDED_STATES = (2, 3)
#: vehicle commands that are not moments of a trial (there is one per parameter or setpoint)
ROUTINE_COMMANDS = frozenset({"set_param", "setpoint"})


@dataclass(frozen=True)
class Event:
    name: str
    #: the message's own timestamp, ns (not yet shifted by an alignment)
    stamp_ns: int
    detail: str = ""


def command_event_name(name: str, args: list[float]) -> str:
    """The moment a vehicle command marks: grab / drop for the gripper, abort for kill and terminate."""
    if name == "gripper":
        return "grab" if args and args[0] >= 0.5 else "drop"
    if name in ("kill", "terminate"):
        return "abort"
    return name


def trial_moment(line: m.Log) -> Event | None:
    """The phase moment a /log line of the trial marks (its stamp), None for any other line."""
    if line.name != MOMENTS_LOG_NAME:
        return None
    name, _, detail = line.message.partition(":")
    return Event(name.strip(), line.timestamp.ToNanoseconds(), detail.strip())


def run_events(run: Run) -> list[Event]:
    """Every event of the run, in time order."""
    found = [Event("start", run.zero_ns)]
    mode_stamps = run.stamps_ns("/vehicle/mode")
    modes = run.messages("/vehicle/mode", m.FlightMode)
    airborne = [i for i, mode in enumerate(modes) if mode.landed_state in AIRBORNE_LANDED_STATES]
    takeoff_found = bool(airborne)
    if takeoff_found:
        found.append(Event("takeoff", int(mode_stamps[airborne[0]]), "landed state left the ground"))
    seen_modes: set[str] = set()
    for stamp, mode in zip(mode_stamps, modes, strict=True):
        name = mode.name
        if name not in seen_modes:
            seen_modes.add(name)
            found.append(Event(f"mode:{name}", int(stamp)))
    commands = run.messages("/vehicle/command", m.VehicleCommand)
    for stamp, cmd in zip(run.stamps_ns("/vehicle/command"), commands, strict=True):
        if cmd.name in ROUTINE_COMMANDS:
            continue
        if cmd.name == "takeoff":  # the takeoff is when the vehicle left the ground, if the modes say so
            if not takeoff_found and cmd.result == "ok":
                takeoff_found = True
                found.append(Event("takeoff", int(stamp), "takeoff command accepted"))
            continue
        found.append(Event(command_event_name(cmd.name, list(cmd.args)), int(stamp), cmd.result))
    for topic, name in (("/arms/command", "arms"), ("/companion/morphology", "decision")):
        found += [Event(name, int(stamp)) for stamp in run.stamps_ns(topic)]
    found += [e for e in map(trial_moment, run.messages("/log", m.Log)) if e is not None]
    stand_commands = run.messages("/stand/command", m.StandCommand)
    found += [
        Event(c.reason, int(stamp)) for stamp, c in zip(run.stamps_ns("/stand/command"), stand_commands, strict=True)
    ]
    return sorted(found, key=lambda e: run.sample_time_ns_of(e.stamp_ns))


def alignment_stamp_ns(run: Run, event: str) -> int:
    """The stamp of the first ``event`` in the run (``UserError`` listing the events if there is none)."""
    events = run_events(run)
    for e in events:
        if e.name.lower() == event.lower():
            return e.stamp_ns
    names = sorted({e.name for e in events})
    raise UserError(f"{run.path} has no event {event!r} to align on; its events: {', '.join(names)}", field="align")
