"""`bench replay`: every recording the bench writes, converted headlessly and read back with Rerun's
own reader (``rerun.chunk.RrdReader``), checked against what the mcap library reads from the MCAP:
entity paths, sample counts, both timelines; the saved blueprints; two runs compared; bad input.
"""

from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import sys
import urllib.request
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from bench.dashboards import blueprints
from bench.dashboards import layout as L
from bench.dashboards.convert import build_replay, save_rrd
from bench.telemetry import messages as m
from bench.telemetry.recorder import Recorder
from bench.telemetry.recover import recover
from bench.trials.lockstep import fly_lockstep
from bench.trials.spec import TrialSpec

rerun_chunk = pytest.importorskip("rerun.chunk")

RECORDINGS = Path(__file__).resolve().parents[2] / "recordings"
SHIPPED = ("hover.mcap", "grasp_drop.mcap", "stand_sweep.mcap")
EPOCH_CLOCK_MIN_NS = 10**17  # stamps below this count from a device's zero (the stand's clock)
T0_NS = 1_800_000_000_000_000_000

#: entity -> (the topic each of its rows comes from, the component column that holds them): the
#: entities with one row per message. The test's own table, not the converter's.
ONE_ROW_PER_MESSAGE = {
    L.VEHICLE: ("/vehicle/state", "Transform3D:translation"),
    L.THRUST_N: ("/vehicle/rotors", "Scalars:scalars"),
    L.POWER_MODEL: ("/vehicle/rotors", "Scalars:scalars"),
    L.ARM_THETA_MEASURED: ("/arms/state", "Scalars:scalars"),
    L.ARM_THETA_COMMANDED: ("/arms/state", "Scalars:scalars"),
    L.ARMS: ("/arms/state", "LineStrips3D:strips"),
    L.ROTORS: ("/arms/state", "Cylinders3D:centers"),
    L.MASS_TRUTH: ("/sim/truth", "Scalars:scalars"),
    L.COG_XY_TRUTH: ("/sim/truth", "Scalars:scalars"),
    L.COG_TRUTH: ("/sim/truth", "Points3D:positions"),
    L.POSITION_ERROR: ("/vehicle/controller", "Scalars:scalars"),
    L.SETPOINT: ("/vehicle/setpoint", "Points3D:positions"),
    L.FLIGHT_MODE: ("/vehicle/mode", "StateChange:state"),
    L.LANDED_STATE: ("/vehicle/mode", "StateChange:state"),
    L.DECISIONS: ("/companion/morphology", "TextLog:text"),
    L.ARM_THETA_DECIDED: ("/companion/morphology", "Scalars:scalars"),
    L.LOG: ("/log", "TextLog:text"),
    L.STAND_THRUST_N: ("/stand/sample", "Scalars:scalars"),
    L.STAND_POWER_W: ("/stand/sample", "Scalars:scalars"),
    L.STAND_THROTTLE_US: ("/stand/sample", "Scalars:scalars"),
    L.POWER_CURVE_SAMPLES: ("/stand/sample", "Points2D:positions"),
    L.STAND_PLATEAU_THRUST_N: ("/stand/plateau", "Scalars:scalars"),
    L.POWER_CURVE_PLATEAUS: ("/stand/plateau", "Points2D:positions"),
    L.STAND_COMMANDS: ("/stand/command", "TextLog:text"),
}


# --- what the MCAP holds, read with the mcap library ------------------------------------------
@dataclass
class TopicFigures:
    count: int = 0
    log_ns: list[int] = field(default_factory=list)
    stamp_ns: list[int] = field(default_factory=list)


def mcap_figures(path: Path) -> dict[str, TopicFigures]:
    """Per topic: message count, log times and message timestamps (mcap's reader and decoder)."""
    out: dict[str, TopicFigures] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            fig = out.setdefault(channel.topic, TopicFigures())
            fig.count += 1
            fig.log_ns.append(message.log_time)
            fig.stamp_ns.append(decoded.timestamp.seconds * 1_000_000_000 + decoded.timestamp.nanos)
    return out


def expected_sample_ns(figures: dict[str, TopicFigures], topic: str, zero_event_ns: int | None = None) -> np.ndarray:
    """The topic's stamps as sample time: epoch stamps from the recording's first epoch stamp
    (or from ``zero_event_ns``), device-clock stamps as they are."""
    first_epoch = min((s for f in figures.values() for s in f.stamp_ns if s >= EPOCH_CLOCK_MIN_NS), default=0)
    stamps = np.asarray(figures[topic].stamp_ns, dtype=np.int64)
    shifted = np.where(stamps >= EPOCH_CLOCK_MIN_NS, stamps - first_epoch, stamps)
    if zero_event_ns is not None:
        shifted = shifted - (zero_event_ns - first_epoch)
    return shifted


# --- what the .rrd holds, read with Rerun's reader --------------------------------------------
@dataclass
class EntityData:
    #: component column -> non-empty cells, in row order
    cells: dict[str, list[object]] = field(default_factory=dict)
    #: component column -> (log_time ns, sample_time ns) of each non-empty cell
    times: dict[str, list[tuple[int, int]]] = field(default_factory=dict)
    static: dict[str, object] = field(default_factory=dict)


def read_rrd(path: Path) -> dict[str, EntityData]:
    """Entity path (without the leading /) -> its data, from the recording store of ``path``."""
    out: dict[str, EntityData] = {}
    for chunk in rerun_chunk.RrdReader(path).stream():
        batch = chunk.to_record_batch()
        entity = out.setdefault(chunk.entity_path.lstrip("/"), EntityData())
        names = batch.schema.names
        components = [n for n in names if ":" in n]
        if chunk.is_static:
            for name in components:
                entity.static[name] = batch.column(name).to_pylist()[-1]
            continue
        log = batch.column(L.LOG_TIME).cast("int64").to_pylist() if L.LOG_TIME in names else None
        sample = batch.column(L.SAMPLE_TIME).cast("int64").to_pylist() if L.SAMPLE_TIME in names else None
        for name in components:
            for i, cell in enumerate(batch.column(name).to_pylist()):
                if cell is None:
                    continue
                entity.cells.setdefault(name, []).append(cell)
                entity.times.setdefault(name, []).append((log[i] if log else -1, sample[i] if sample else -1))
    for entity in out.values():  # chunks may arrive in any order: sort each column by its times
        for name, times in entity.times.items():
            order = sorted(range(len(times)), key=lambda k: (times[k][1], times[k][0]))
            entity.times[name] = [times[k] for k in order]
            entity.cells[name] = [entity.cells[name][k] for k in order]
    return out


#: name -> (the .rrd file, what it holds)
Shipped = dict[str, tuple[Path, dict[str, EntityData]]]


@pytest.fixture
def bench(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> Callable[..., tuple[int, str, str]]:
    """Run ``bench ARGS`` in this process through the real entry point: (status, stdout, stderr)."""
    from bench.cli import main

    def run(*args: str | Path) -> tuple[int, str, str]:
        monkeypatch.setattr(sys, "argv", ["bench", *map(str, args)])
        capsys.readouterr()
        try:
            main()
            code = 0
        except SystemExit as exc:
            code = int(exc.code or 0)
        out, err = capsys.readouterr()
        return code, out, err

    return run


@pytest.fixture(scope="module")
def shipped(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Shipped]:
    """Each shipped recording converted by ``bench replay REC --save OUT.rrd`` in a subprocess
    (the console entry point, headless), three at a time; name -> (rrd, its contents)."""
    out_dir = tmp_path_factory.mktemp("replay")
    procs = {}
    for name in SHIPPED:
        rrd = out_dir / name.replace(".mcap", ".rrd")
        cmd = [sys.executable, "-m", "bench.cli", "replay", str(RECORDINGS / name), "--save", str(rrd)]
        procs[name] = (rrd, subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    results = {}
    for name, (rrd, proc) in procs.items():
        stdout, stderr = proc.communicate(timeout=120)
        assert proc.returncode == 0, stderr
        assert f"wrote {rrd}" in stdout and "Traceback" not in stderr
        results[name] = (rrd, read_rrd(rrd))
    yield results


# --- every shipped recording ------------------------------------------------------------------
@pytest.mark.parametrize("name", SHIPPED)
def test_sample_counts_and_timelines_match_the_mcap(name: str, shipped: Shipped) -> None:
    _, entities = shipped[name]
    figures = mcap_figures(RECORDINGS / name)
    checked = 0
    for entity, (topic, column) in ONE_ROW_PER_MESSAGE.items():
        if topic not in figures:
            assert entity not in entities or column not in entities[entity].cells, f"{entity}: no {topic}, yet data"
            continue
        fig = figures[topic]
        times = entities[entity].times[column]
        assert len(times) == fig.count, f"{entity}: {len(times)} rows for {fig.count} messages on {topic}"
        assert sorted(t for t, _ in times) == fig.log_ns, f"{entity}: log times differ from the MCAP's"
        assert [s for _, s in times] == sorted(expected_sample_ns(figures, topic)), f"{entity}: sample times"
        checked += 1
    assert checked >= (6 if name == "stand_sweep.mcap" else 12)


@pytest.mark.parametrize("name", ["hover.mcap", "grasp_drop.mcap"])
def test_the_estimate_series_holds_what_the_companion_could_act_on(name: str, shipped: Shipped) -> None:
    """The companion marks each estimate confident and valid or not; the dashboard plots the usable ones."""
    _, entities = shipped[name]
    usable_log_ns = []
    with open(RECORDINGS / name, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, message, decoded in reader.iter_decoded_messages(topics=["/companion/estimate"]):
            if decoded.confident and decoded.valid:
                usable_log_ns.append(message.log_time)
    assert usable_log_ns
    for entity, column in ((L.MASS_ESTIMATE, "Scalars:scalars"), (L.COG_ESTIMATE, "Points3D:positions")):
        assert sorted(t for t, _ in entities[entity].times[column]) == sorted(usable_log_ns), entity


def test_sample_time_comes_from_the_messages_not_the_log(shipped: Shipped) -> None:
    """The stand's clock ran 20x the wall: its samples span ~29 s of sample time in ~1.4 s of log time."""
    _, entities = shipped["stand_sweep.mcap"]
    times = entities[L.STAND_THRUST_N].times["Scalars:scalars"]
    figures = mcap_figures(RECORDINGS / "stand_sweep.mcap")["/stand/sample"]
    assert (times[-1][1], times[0][1]) == (max(figures.stamp_ns), min(figures.stamp_ns))
    log_span = times[-1][0] - times[0][0]
    assert times[-1][1] - times[0][1] > 10 * log_span


def test_flight_entities_hold_the_vehicle_and_leave_out_what_is_absent(
    shipped: Shipped,
) -> None:
    _, entities = shipped["grasp_drop.mcap"]
    drawn = (L.BODY, L.VEHICLE, L.ARMS, L.ROTORS, L.THRUST, L.PAYLOAD, L.TRAJECTORY, L.SETPOINT, L.COMMANDS, L.TRIAL)
    for path in drawn:
        assert path in entities, path
    for path in (L.MASS_ESTIMATE, L.COG_ESTIMATE, L.DECISIONS):  # the companion flew beside the script
        assert path in entities, path
    # arms at the measured angles: each strip runs from a body corner out one arm length
    spec_d, spec_l = 0.120, 0.134  # recordings/*.mcap carry the paper's vehicle
    strips = np.asarray(entities[L.ARMS].cells["LineStrips3D:strips"][600], dtype=float)  # mid-carry, morphed
    assert strips.shape == (4, 2, 3)
    assert np.allclose(np.abs(strips[:, 0, :2]), spec_d / 2)
    assert np.allclose(np.linalg.norm(strips[:, 1] - strips[:, 0], axis=1), spec_l, atol=1e-6)
    # thrust arrows: origins at the rotors (the arms' samples), vectors along -z, one per rotor sample
    thrust = entities[L.THRUST]
    assert len(thrust.cells["Arrows3D:origins"]) == len(entities[L.ARMS].cells["LineStrips3D:strips"])
    vectors = np.asarray(thrust.cells["Arrows3D:vectors"][200], dtype=float)
    assert vectors.shape == (4, 3) and np.all(vectors[:, 2] < 0) and np.allclose(vectors[:, :2], 0)
    # the payload box exists only while the truth says a payload is carried, and the trial lane has grab and drop
    carried = [len(c) for c in entities[L.PAYLOAD].cells["Boxes3D:centers"]]
    assert set(carried) == {0, 1} and 0 < sum(carried) < len(carried)
    states = [c[0] for c in entities[L.TRIAL].cells["StateChange:state"]]
    assert "grab" in states and "drop" in states and states.index("grab") < states.index("drop")


def test_thrust_from_actuator_outputs_uses_the_attached_params(
    shipped: Shipped,
) -> None:
    """The link records u only: thrust = CA_ROTORn_CT u^2 (20 N in the attached params)."""
    _, entities = shipped["hover.mcap"]
    with open(RECORDINGS / "hover.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        outputs = [list(d.actuator_output) for _, _, _, d in reader.iter_decoded_messages(topics=["/vehicle/rotors"])]
    thrust = np.asarray(entities[L.THRUST_N].cells["Scalars:scalars"], dtype=float)
    assert np.allclose(thrust, 20.0 * np.square(outputs))
    hover = thrust[len(thrust) // 2].sum()
    assert 17.0 < hover < 23.0  # about the weight of 2 kg


def test_stand_shows_the_fit_and_its_band(shipped: Shipped) -> None:
    _, entities = shipped["stand_sweep.mcap"]
    report = entities[L.FIT_REPORT].static["TextDocument:text"][0]
    assert "8.9" in report  # the sweep's recorded gamma, 8.944 (README of recordings/)
    fit = entities[L.POWER_CURVE_FIT].static["LineStrips2D:strips"]
    band = entities[L.POWER_CURVE_BAND].static["LineStrips2D:strips"]
    assert len(fit) == 1 and len(band) == 2
    lower, upper = (np.asarray(strip, dtype=float) for strip in band)
    curve = np.asarray(fit[0], dtype=float)
    assert np.all(-upper[1:, 1] >= -curve[1:, 1]) and np.all(-curve[1:, 1] >= -lower[1:, 1])  # power up: -y


@pytest.mark.parametrize("name", SHIPPED)
def test_the_rrd_carries_its_blueprint(name: str, shipped: Shipped) -> None:
    rrd, _ = shipped[name]
    stores = rerun_chunk.RrdReader(rrd).blueprints()
    assert len(stores) == 1 and stores[0].application_id == L.APP_ID
    dashboard = "stand" if name.startswith("stand") else "flight"
    assert views(rrd, stores[0]) == views_of(blueprints.BLUEPRINTS[dashboard]([""]), rrd.parent / f"{name}.rbl")


# --- the saved blueprints ---------------------------------------------------------------------
def views(path: Path, store: object | None = None) -> dict[str, tuple[str, tuple[str, ...]]]:
    """View name -> (view class, entity queries) of the blueprint stored in ``path``."""
    reader = rerun_chunk.RrdReader(path)
    store = store or reader.blueprints()[0]
    kinds: dict[str, tuple[str, str]] = {}
    queries: dict[str, tuple[str, ...]] = {}
    for chunk in reader.stream(store=store):
        batch = chunk.to_record_batch()
        path_ = chunk.entity_path
        if "ViewBlueprint:display_name" in batch.schema.names:
            name = batch.column("ViewBlueprint:display_name").to_pylist()[-1][0]
            kind = batch.column("ViewBlueprint:class_identifier").to_pylist()[-1][0]
            kinds[path_] = (name, kind)
        if "ViewContents:query" in batch.schema.names:
            queries[path_.rsplit("/", 1)[0]] = tuple(batch.column("ViewContents:query").to_pylist()[-1])
    return {name: (kind, queries.get(p, ())) for p, (name, kind) in kinds.items()}


def views_of(blueprint: object, path: Path) -> dict[str, tuple[str, tuple[str, ...]]]:
    blueprint.save(L.APP_ID, str(path))  # type: ignore[attr-defined]
    return views(path)


@pytest.mark.parametrize("name", sorted(blueprints.SAVED))
def test_saved_blueprints_load_and_are_up_to_date(name: str, tmp_path: Path) -> None:
    saved = blueprints.DASHBOARDS_DIR / f"{name}.rbl"
    stores = rerun_chunk.RrdReader(saved).blueprints()
    assert len(stores) == 1 and stores[0].application_id == L.APP_ID
    assert views(saved) == views_of(blueprints.SAVED[name](), tmp_path / "fresh.rbl"), (
        f"{saved} is stale: run `python -m bench.dashboards.blueprints`"
    )


def test_every_converted_entity_is_in_a_view(shipped: Shipped) -> None:
    for name, dashboard in (("grasp_drop.mcap", "flight"), ("stand_sweep.mcap", "stand")):
        _, entities = shipped[name]
        queries = [q for _, qs in views(blueprints.DASHBOARDS_DIR / f"{dashboard}.rbl").values() for q in qs]
        prefixes = [q.removesuffix("/**").lstrip("/") for q in queries]
        hidden = [e for e in entities if e and not e.startswith("__") and not any(e.startswith(p) for p in prefixes)]
        assert hidden == [], f"{name}: not in any view of {dashboard}.rbl"


# --- two runs ---------------------------------------------------------------------------------
def test_compare_holds_both_runs_aligned_on_takeoff(bench: Callable[..., tuple[int, str, str]], tmp_path: Path) -> None:
    rrd = tmp_path / "compare.rrd"
    code, _, err = bench(
        "replay", RECORDINGS / "hover.mcap", RECORDINGS / "grasp_drop.mcap", "--align", "takeoff", "--save", rrd
    )
    assert code == 0, err
    entities = read_rrd(rrd)
    for root, name in zip(L.COMPARE_ROOTS, ("hover", "grasp_drop"), strict=True):
        figures = mcap_figures(RECORDINGS / f"{name}.mcap")
        rows = entities[f"{root}/{L.THRUST_N}"].times["Scalars:scalars"]
        assert len(rows) == figures["/vehicle/rotors"].count
        names = entities[f"{root}/{L.THRUST_N}"].static["SeriesLines:names"]
        assert names == [f"rotor {i} (CT u^2) ({name})" for i in range(1, 5)]
        # sample time 0 is the first mode message that leaves the ground (landed state 3 or 2)
        modes = entities[f"{root}/{L.LANDED_STATE}"]
        first_airborne = next(
            t
            for t, s in zip(modes.times["StateChange:state"], modes.cells["StateChange:state"], strict=True)
            if s[0].startswith(("taking off", "in air"))
        )
        assert first_airborne[1] == 0
        takeoff_stamp = next(
            s
            for s, lt in zip(figures["/vehicle/mode"].stamp_ns, figures["/vehicle/mode"].log_ns, strict=True)
            if lt == first_airborne[0]
        )
        assert [s for _, s in rows] == sorted(expected_sample_ns(figures, "/vehicle/rotors", takeoff_stamp))
    assert views(rrd) == views_of(blueprints.compare(), tmp_path / "compare.rbl")


# --- other recordings the bench writes ----------------------------------------------------------
def test_a_lockstep_sim_recording(tmp_path: Path) -> None:
    """`bench sim --lockstep 2 --record F.mcap`: the log time is the start plus the simulated time."""
    path = tmp_path / "lockstep.mcap"
    flown = fly_lockstep(TrialSpec(seed=3, hover_s=2.0), record=path)
    replay = build_replay([path])
    entities = read_rrd(save_rrd(replay, tmp_path / "lockstep.rrd"))
    figures = mcap_figures(path)
    rows = entities[L.VEHICLE].times["Transform3D:translation"]
    ticks = flown.run.ticks  # 1 ms each
    # a snapshot every 10 ticks (100 Hz of simulated time) and the state the flight ended in
    assert len(rows) == figures["/vehicle/state"].count == (ticks - 1) // 10 + 1 + (ticks % 10 != 0)
    assert rows[0][1] == 0 and rows[-2][1] == (len(rows) - 2) * 10_000_000 and rows[-1][1] == ticks * 1_000_000
    assert L.ROTORS in entities and L.MASS_TRUTH in entities
    # the trial's phases are marked on the trial lane at their own times (the flight's clock from its zero)
    lane = entities[L.TRIAL]
    marked = dict(zip((c[0] for c in lane.cells["StateChange:state"]), lane.times["StateChange:state"], strict=True))
    for moment in flown.summary["moments"]:
        assert marked[moment["moment"]][1] == pytest.approx(moment["t_s"] * 1e9, abs=1e6)
    assert {"takeoff_start", "hold_start", "hold_end"} <= set(marked)


def test_a_recovered_and_a_footer_less_recording(tmp_path: Path) -> None:
    data = (RECORDINGS / "grasp_drop.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    fixed = tmp_path / "fixed.mcap"
    recover(cut, fixed)
    figures = mcap_figures(fixed)
    for path in (cut, fixed):
        replay = build_replay([path])
        entities = read_rrd(save_rrd(replay, tmp_path / f"{path.stem}.rrd"))
        assert len(entities[L.ARM_THETA_MEASURED].times["Scalars:scalars"]) == figures["/arms/state"].count
    assert any("no footer" in note for note in build_replay([cut]).notes)


def write_companion_recording(path: Path) -> None:
    """A short flight without /sim/truth, with the companion's estimate and decisions, and an abort."""
    with Recorder(path) as rec:

        def put(topic: str, msg: object, t_ms: int) -> None:
            t_ns = T0_NS + t_ms * 1_000_000
            msg.timestamp.FromNanoseconds(t_ns)  # type: ignore[attr-defined]
            rec.write(topic, msg, log_time_ns=t_ns + 500_000)  # recorded 0.5 ms after it was measured

        for k in range(50):
            theta = [45.0] * 4 if k < 25 else [70.0, 20.0, 20.0, 70.0]
            put("/vehicle/state", m.VehicleState(pos_ned_m={"z": -1.0}, q_wxyz={"w": 1.0}), 20 * k)
            put("/arms/state", m.ArmState(theta_cmd_rad=np.radians(theta), theta_meas_rad=np.radians(theta)), 20 * k)
            put("/vehicle/rotors", m.RotorState(thrust_n=[5.0, 5.1, 5.2, 5.3], thrust_measured=False), 20 * k)
        for k in range(10):
            put("/companion/estimate", m.MassEstimate(mass_kg=2.0 + 0.05 * k, cog_body_m={"y": 0.004 * k}), 100 * k)
        decisions = ([45.0] * 4, [45.2, 44.9, 45.0, 45.1], [70.0, 20.0, 20.0, 70.0])
        for k, theta in enumerate(decisions):
            decision = m.MorphologyDecision(theta_deg=theta, power_w=210.0 + k, method="exact")
            put("/companion/morphology", decision, 150 + 300 * k)
        put("/vehicle/command", m.VehicleCommand(name="gripper", args=[1.0, 1.0], result="ok"), 300)
        put("/vehicle/command", m.VehicleCommand(name="kill", result="ok"), 900)
        put("/log", m.Log(level=m.Log.ERROR, message="aborted: geofence", name="trial"), 900)


def test_companion_topics_when_present_and_truth_absent(tmp_path: Path) -> None:
    path = tmp_path / "companion.mcap"
    write_companion_recording(path)
    replay = build_replay([path])
    entities = read_rrd(save_rrd(replay, tmp_path / "companion.rrd"))
    figures = mcap_figures(path)
    assert len(entities[L.MASS_ESTIMATE].times["Scalars:scalars"]) == figures["/companion/estimate"].count == 10
    decisions = [c[0] for c in entities[L.DECISIONS].cells["TextLog:text"]]
    assert len(decisions) == 3
    assert decisions[0].startswith("held") and "m = 2.050 kg" in decisions[0]  # the arms were at 45 deg already
    assert decisions[1].startswith("held")
    assert decisions[2].startswith("moved the arms by up to 25.0 deg")
    assert [s for _, s in entities[L.DECISIONS].times["TextLog:text"]] == [150_000_000, 450_000_000, 750_000_000]
    trial = [c[0] for c in entities[L.TRIAL].cells["StateChange:state"]]
    assert trial == ["grab", "abort"]
    levels = [c[0] for c in entities[L.COMMANDS].cells["TextLog:level"]]
    assert levels == ["INFO", "ERROR"]
    assert [c[0] for c in entities[L.LOG].cells["TextLog:text"]] == ["trial: aborted: geofence"]
    for absent in (L.MASS_TRUTH, L.COG_TRUTH, L.POSITION_ERROR, L.SETPOINT, L.FLIGHT_MODE):
        assert absent not in entities, absent
    assert any("/sim/truth" in note for note in replay.notes)
    assert any("/vehicle/controller" in note for note in replay.notes)


def test_align_on_an_event_of_the_run(tmp_path: Path) -> None:
    path = tmp_path / "companion.mcap"
    write_companion_recording(path)
    entities = read_rrd(save_rrd(build_replay([path], align="abort"), tmp_path / "aligned.rrd"))
    rows = entities[L.VEHICLE].times["Transform3D:translation"]
    assert rows[0][1] == -900_000_000 and rows[-1][1] == 80_000_000  # 0 at the kill, 0.9 s in


# --- the web viewer -------------------------------------------------------------------------
def test_web_serves_the_viewer_on_localhost_until_ctrl_c() -> None:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    cmd = [
        sys.executable,
        "-m",
        "bench.cli",
        "replay",
        str(RECORDINGS / "hover.mcap"),
        "--web",
        "--web-port",
        str(port),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("serving flight dashboard"), line
        url = line.split(" at ", 1)[1].split()[0]
        assert url.startswith(f"http://localhost:{port}/?url=rerun%2Bhttp%3A%2F%2F")
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
    assert proc.returncode == 0 and "stopped" in err and "Traceback" not in err, err


# --- bad input --------------------------------------------------------------------------------
def assert_one_line_error(code: int, err: str, *fragments: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines() if not line.startswith("note: ")]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]


def test_bad_input_is_one_line_and_exit_2(bench: Callable[..., tuple[int, str, str]], tmp_path: Path) -> None:
    out = tmp_path / "out.rrd"
    code, _, err = bench("replay", tmp_path / "missing.mcap", "--save", out)
    assert_one_line_error(code, err, "cannot open", "missing.mcap")
    damaged = tmp_path / "damaged.mcap"
    data = bytearray((RECORDINGS / "hover.mcap").read_bytes())
    with open(RECORDINGS / "hover.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunk = max(summary.chunk_indexes, key=lambda c: c.chunk_length)
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle : middle + 64] = bytes(64)  # inside the largest chunk's data; the summary intact
    damaged.write_bytes(bytes(data))
    code, _, err = bench("replay", damaged, "--save", out)
    assert_one_line_error(code, err, "damaged", "bench recover")
    not_mcap = tmp_path / "notes.mcap"
    not_mcap.write_text("not a recording\n")
    code, _, err = bench("replay", not_mcap, "--save", out)
    assert_one_line_error(code, err, "not an MCAP recording")
    unknown = tmp_path / "mavlink_only.mcap"
    with Recorder(unknown) as rec:
        rec.write("/mavlink", m.MavlinkFrame(msg_name="HEARTBEAT"))
    code, _, err = bench("replay", unknown, "--save", out)
    assert_one_line_error(code, err, "has none of the topics")
    code, _, err = bench("replay", RECORDINGS / "hover.mcap", "--align", "grab", "--save", out)
    assert_one_line_error(code, err, "no event 'grab'", "takeoff")
    code, _, err = bench("replay", RECORDINGS / "hover.mcap", "--blueprint", "cockpit", "--save", out)
    assert_one_line_error(code, err, "unknown dashboard 'cockpit'")
    code, _, err = bench("replay", RECORDINGS / "hover.mcap", RECORDINGS / "stand_sweep.mcap", "--save", out)
    assert_one_line_error(code, err, "one kind")
    code, _, err = bench("replay", RECORDINGS / "hover.mcap", "--save", tmp_path / "nowhere" / "x.rrd")
    assert_one_line_error(code, err, "no folder")
    code, _, err = bench("replay", RECORDINGS / "hover.mcap", "--save", out, "--web")
    assert_one_line_error(code, err, "--save")
    assert not out.exists()


def test_no_display_for_the_native_viewer_says_what_to_do(
    bench: Callable[..., tuple[int, str, str]], monkeypatch: pytest.MonkeyPatch
) -> None:
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is Linux's")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code, _, err = bench("replay", RECORDINGS / "hover.mcap")
    assert_one_line_error(code, err, "no display", "--web", "--save")


def test_bad_input_exits_2_from_the_console_script(tmp_path: Path) -> None:
    exe = shutil.which("bench", path=str(Path(sys.executable).parent)) or "bench"
    result = subprocess.run([exe, "replay", str(tmp_path / "gone.mcap")], capture_output=True, text=True, timeout=60)
    assert_one_line_error(result.returncode, result.stderr, "gone.mcap")
