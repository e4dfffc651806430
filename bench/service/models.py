"""The service's request and response bodies (pydantic), with the examples the OpenAPI page shows.

A trial request is the trial spec's TOML (``trials/*.toml``, :mod:`bench.trials.spec`) as JSON,
with the same ranges (:data:`bench.trials.spec.FIELD_BOUNDS`); unknown fields and NaN are refused
with a 422 naming the field, and the cross-field checks (a take-off above the altitude limit …)
are the spec module's own, answered the same way. Types are strict: a number is not a boolean
(``"seed": true`` is refused, not taken as seed 1), a boolean is ``true``/``false``, an integer is
not ``1.0``. Strings a job would store are checked too (:func:`~bench.service.store.check_storable`,
before a job exists).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from bench.bounds import FLIGHT_PAYLOAD
from bench.checks import MAX_SEED
from bench.companion.decision import SOLVERS
from bench.service.jobs import job_of_recording
from bench.service.store import STATES
from bench.sim.vehicle.gain_sets import GAIN_SETS
from bench.trials.spec import FIELD_BOUNDS
from bench.trials.variants import VARIANTS

if TYPE_CHECKING:
    from bench.telemetry.listing import ListedRecording
    from bench.trials.calibration.store import StoreEntry

#: a name of a shipped spec (``trials/NAME.toml``, ``sweeps/NAME.toml``): no path can be spelled with it
SPEC_NAME = r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$"
#: a recording's file name in the data folder
RECORDING_NAME = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}\.mcap$"


class Strict(BaseModel):
    """Unknown fields, NaN and loose types (``true`` for a number, ``1`` for a boolean, ``"2"`` for
    either) are refused (a subclass's own ``model_config`` is merged with this one)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


def _bounded(key: str, description: str) -> Any:
    lo, hi = FIELD_BOUNDS[key]
    return Field(None, ge=lo, le=hi, description=description)


Offset = Annotated[float, Field(ge=-FLIGHT_PAYLOAD.offset_max_m, le=FLIGHT_PAYLOAD.offset_max_m)]
XY = Annotated[list[Offset], Field(min_length=2, max_length=2, description="body x (forward), y (right), m")]
NED = Annotated[list[Annotated[float, Field(ge=-100.0, le=100.0)]], Field(min_length=3, max_length=3)]


class PayloadIn(Strict):
    """Mounted from the start, unknown to the flight controller."""

    mass_kg: float | None = Field(None, ge=FLIGHT_PAYLOAD.mass_min_kg, le=FLIGHT_PAYLOAD.mass_max_kg)
    at_m: XY | None = None


class FlightIn(Strict):
    takeoff_alt_m: float | None = _bounded("takeoff_alt_m", "take-off altitude, m")
    hover_s: float | None = _bounded("hover_s", "the offboard hold, s")
    settle_hold_s: float | None = _bounded("settle_hold_s", "the hold's first seconds the summary leaves out, s")
    waypoints_ned_m: list[NED] | None = Field(None, max_length=20, description="visited before the hold, NED m")


class GraspIn(Strict):
    """The object within the gripper's reach and the gripper's timing."""

    mass_kg: float | None = Field(None, ge=FLIGHT_PAYLOAD.mass_min_kg, le=FLIGHT_PAYLOAD.mass_max_kg)
    at_m: XY | None = None
    settle_s: float | None = _bounded("settle_s", "hover before the grab, s")
    carry_s: float | None = _bounded("carry_s", "holding the object, s")
    after_s: float | None = _bounded("after_s", "after the release, s")


class LimitsIn(Strict):
    geofence_m: float | None = _bounded("geofence_m", "horizontal, from home, m")
    max_altitude_m: float | None = _bounded("max_altitude_m", "m")
    max_tilt_deg: float | None = _bounded("max_tilt_deg", "a larger tilt aborts the trial (land), deg")


class TrialRequest(Strict):
    """A hover or grasp trial: a shipped spec (``base``) and/or the spec's fields, which override it."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "kind": "hover",
                    "vehicle": "morphing",
                    "seed": 1,
                    "payload": {"mass_kg": 1.0, "at_m": [0.0, 0.15]},
                    "flight": {"takeoff_alt_m": 2.0, "hover_s": 20.0, "settle_hold_s": 8.0},
                },
                {"base": "grasp_drop", "kind": "grasp", "seed": 3},
            ]
        },
    )

    kind: Literal["hover", "grasp"] = "hover"
    base: str | None = Field(None, pattern=SPEC_NAME, description="a spec in trials/ (e.g. hover_offset)")
    vehicle: Literal[tuple(VARIANTS)] | None = None  # type: ignore[valid-type]
    solver: Literal[tuple(SOLVERS)] | None = Field(  # type: ignore[valid-type]
        None, description="the companion's morphology solver: exact, or paper (eq 10 in the loop)"
    )
    gains: Literal[tuple(GAIN_SETS)] | None = Field(  # type: ignore[valid-type]
        None, description="the simulated firmware's rate-loop gain set"
    )
    seed: int | None = Field(None, ge=0, le=MAX_SEED)
    payload: PayloadIn | None = None
    flight: FlightIn | None = None
    grasp: GraspIn | None = None
    limits: LimitsIn | None = None
    live: bool = Field(
        False,
        description="stream the flight to a Rerun web viewer while it flies (the entities and layout of "
        "`bench replay`; the MCAP is still written): its URL is the job's live_url while it runs. Rerun's "
        "servers listen on 127.0.0.1 only (beyond loopback: an SSH tunnel, see the job's live.reach); "
        "at most `bench serve --live-jobs` at once (503 naming live beyond)",
    )

    def spec_doc(self) -> dict[str, Any]:
        """The spec's TOML document (what ``parse_trial_spec`` reads), without ``base`` and ``live``."""
        return self.model_dump(exclude_none=True, exclude={"base", "live"})


class CalibrationRequest(Strict):
    """A stand sweep: a shipped sweep spec (``sweeps/NAME.toml``) or a whole spec as JSON."""

    model_config = ConfigDict(
        json_schema_extra={"examples": [{"sweep": "quick"}, {"sweep": "default", "activate": True}]},
    )

    sweep: str | None = Field(None, pattern=SPEC_NAME, description="a spec in sweeps/ (default: default)")
    spec: dict[str, Any] | None = Field(None, description="a sweep spec's TOML as JSON (instead of sweep)")
    activate: bool = Field(False, description="make the fit the current calibration if it passes the gates")
    drop_outliers: bool = False


class SweepRequest(Strict):
    """The paper's hover grid (or a smaller one) in lockstep simulation."""

    model_config = ConfigDict(
        json_schema_extra={"examples": [{"grid": "paper_hover_grid", "workers": 2}]},
    )

    grid: str | None = Field(None, pattern=SPEC_NAME, description="a grid spec in sweeps/")
    spec: dict[str, Any] | None = Field(None, description="a grid spec's TOML as JSON (instead of grid)")
    workers: int | None = Field(None, ge=1, le=64)


class Problem(BaseModel):
    """Every 4xx: one line, and the field it is about."""

    model_config = ConfigDict(
        json_schema_extra={"examples": [{"detail": "payload.mass_kg: must be <= 3", "field": "payload.mass_kg"}]}
    )

    detail: str
    field: str | None = None


class LiveOut(BaseModel):
    """A running job's Rerun live view (``"live": true``): Rerun's own web viewer and gRPC server, on 127.0.0.1."""

    url: str = Field(description="the web viewer's page, reading the flight's stream (the same as live_url)")
    grpc_url: str = Field(description="the stream itself, for a native viewer: rerun --connect GRPC_URL")
    host: Literal["127.0.0.1"] = Field(description="where both servers listen: always loopback (no auth)")
    web_port: int
    grpc_port: int
    reach: str = Field(description="how to reach it from this machine or another one (an SSH tunnel)")


class JobOut(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "id": 7,
                    "kind": "hover",
                    "device": "vehicle",
                    "status": "running",
                    "created_utc": "2026-12-22T10:00:00.000Z",
                    "started_utc": "2026-12-22T10:00:00.010Z",
                    "finished_utc": None,
                    "request": {"kind": "hover"},
                    "progress": 0.4,
                    "message": "12.0 s  hold",
                    "result": None,
                    "error": None,
                    "recording": "job-7-hover.mcap",
                    "live_url": "http://127.0.0.1:40123/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A40125%2Fproxy",
                    "live": {
                        "url": "http://127.0.0.1:40123/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A40125%2Fproxy",
                        "grpc_url": "rerun+http://127.0.0.1:40125/proxy",
                        "host": "127.0.0.1",
                        "web_port": 40123,
                        "grpc_port": 40125,
                        "reach": "Rerun's servers listen on 127.0.0.1 only (they have no authentication): ...",
                    },
                }
            ]
        }
    )

    id: int
    kind: str
    device: str
    status: Literal[STATES]  # type: ignore[valid-type]
    created_utc: str
    started_utc: str | None
    finished_utc: str | None
    request: dict[str, Any]
    progress: float
    message: str
    result: dict[str, Any] | None
    error: str | None
    recording: str | None
    live_url: str | None = Field(
        None, description="a running live job's Rerun web viewer (on 127.0.0.1); null before it is up and once it ended"
    )
    live: LiveOut | None = None


class RecordingOut(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "name": "job-7-hover.mcap",
                    "size_bytes": 441230,
                    "modified_utc": "2026-12-22T10:00:40+00:00",
                    "job_id": 7,
                    "metadata": {"trial": "hover", "vehicle": "morphing", "seed": "1"},
                    "topics": {"/vehicle/rotors": 795, "/companion/estimate": 60},
                    "duration_s": 15.9,
                    "rrd": False,
                    "truncated": False,
                }
            ]
        }
    )

    name: str
    size_bytes: int
    modified_utc: str
    job_id: int | None = None
    metadata: dict[str, str] = Field(default_factory=dict)
    topics: dict[str, int] = Field(default_factory=dict)
    duration_s: float | None = None
    rrd: bool = False
    truncated: bool = Field(
        False,
        description="no footer: cut by a crash (`bench recover` makes it whole); a recording a running "
        "job is still writing is not marked",
    )

    @classmethod
    def of(cls, listed: ListedRecording, *, rrd: bool, writing: bool = False) -> RecordingOut:
        """A recording of the data folder as the list shows it (``rrd``: its .rrd was made; ``writing``: a
        running job writes it, so its missing footer is not yet a cut)."""
        return cls(
            name=listed.name,
            size_bytes=listed.size_bytes,
            modified_utc=listed.modified_utc,
            job_id=job_of_recording(listed.name),
            metadata=listed.metadata,
            topics=listed.topics,
            duration_s=listed.duration_s,
            rrd=rrd,
            truncated=listed.truncated and not writing,
        )


class CalibrationOut(BaseModel):
    """A record of the calibration store; ``r2`` is None for a record not fitted here (the paper's gamma).
    A record that cannot be read is listed with ``status`` ``damaged``, why in ``damaged``, and no figures."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "name": "20261222T100020Z-SIM-1",
                    "gamma_w_per_n1_5": 8.945,
                    "r2": 0.99994,
                    "n_points": 8,
                    "status": "accepted",
                    "current": False,
                    "created_utc": "2026-12-22T10:00:20Z",
                    "source": "sweep",
                    "stand_id": "BENCH/SIM-1#1",
                }
            ]
        }
    )

    name: str
    gamma_w_per_n1_5: float | None
    r2: float | None
    n_points: int
    status: Literal["accepted", "rejected", "damaged"]
    current: bool
    created_utc: str
    source: str
    stand_id: str
    damaged: str | None = None

    @classmethod
    def unreadable(cls, name: str, why: str) -> CalibrationOut:
        """A record of the store that cannot be read, and why (one line)."""
        return cls(
            name=name,
            gamma_w_per_n1_5=None,
            r2=None,
            n_points=0,
            status="damaged",
            current=False,
            created_utc="",
            source="",
            stand_id="",
            damaged=why,
        )

    @classmethod
    def of(cls, entry: StoreEntry) -> CalibrationOut:
        """A record of the calibration store and whether it is the one in use."""
        r = entry.record
        return cls(
            name=entry.name,
            gamma_w_per_n1_5=r.gamma_w_per_n1_5,
            r2=r.r2,
            n_points=r.n_points,
            status="accepted" if r.status == "accepted" else "rejected",
            current=entry.current,
            created_utc=r.created_utc,
            source=r.source,
            stand_id=r.stand_id,
        )


class EstopOut(BaseModel):
    """What the e-stop did (each device: sent, or why not) and how long the service took to do it."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "elapsed_ms": 1.8,
                    "stand": "throttle to minimum and ESTOP sent",
                    "vehicle": "landing (job 7)",
                    "arms": "holding (job 7)",
                    "jobs": [7],
                }
            ]
        }
    )

    elapsed_ms: float
    stand: str
    vehicle: str
    arms: str
    jobs: list[int]


class ParamDiffOut(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "reference": "morphing_quad.params",
                    "differences": [{"name": "MQ_MASS", "kind": "changed", "reference": "2", "vehicle": "2.2"}],
                    "same": 120,
                }
            ]
        }
    )

    reference: str
    differences: list[dict[str, Any]]
    same: int


class ParamPushOut(BaseModel):
    model_config = ConfigDict(json_schema_extra={"examples": [{"confirmed": 121, "failed": {}}]})

    confirmed: int
    failed: dict[str, str]


class ParamPullOut(BaseModel):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"file": "pulled-20261222T100000Z.params", "count": 121}]}
    )

    file: str
    count: int
