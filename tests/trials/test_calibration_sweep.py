"""Whole calibrations on the simulated stand through the real driver (pyserial on a pty), and replays.

The sim's clock runs faster than wall time; every decision in the sweep is on the stand's clock.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import pytest

from bench.connect import open_stand
from bench.devices.stand.replay import ReplayStand
from bench.errors import LinkLost, ReplayDivergence, SafetyTrip
from bench.sim.stand.faults import SimFault
from bench.telemetry.reader import open_recording
from bench.trials.calibration.calibrate import CalibrationOutcome, calibrate_stand
from bench.trials.calibration.spec import SweepSpec, load_sweep_spec, parse_sweep_spec

REPO = Path(__file__).resolve().parents[2]
QUICK = load_sweep_spec(REPO / "sweeps" / "quick.toml")
TRUE_GAMMA = 9.3  # not the paper's 8.9: the recovered value must come from the sim


@pytest.fixture(autouse=True)
def store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("BENCH_CALIBRATION_DIR", str(tmp_path / "store"))
    return tmp_path / "store"


def run(connection: str, spec: SweepSpec, out: Path) -> CalibrationOutcome:
    with open_stand(
        connection, limits=spec.limits, slew_us_per_s=spec.slew_us_per_s, watchdog_s=spec.watchdog_s
    ) as stand:
        return calibrate_stand(stand, spec, out, source_path=connection)


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[CalibrationOutcome]:
    out = tmp_path_factory.mktemp("live")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("BENCH_CALIBRATION_DIR", str(out / "store"))
        yield run(f"sim://?seed=11&gamma={TRUE_GAMMA}&time_scale=20", QUICK, out)


def test_a_sweep_on_the_sim_recovers_gamma_within_2_percent(live: CalibrationOutcome) -> None:
    assert live.sweep is not None and live.sweep.complete
    assert live.fit is not None
    assert live.fit.gamma_w_per_n1_5 == pytest.approx(TRUE_GAMMA, rel=0.02)
    assert live.fit.offset.gamma_w_per_n1_5 == pytest.approx(TRUE_GAMMA, rel=0.005)
    assert live.fit.offset.c_w == pytest.approx(3.0, abs=1.0)  # the sim's idle draw
    assert live.fit.exponent is not None and abs(live.fit.exponent.b - 1.5) < 0.05
    assert len(live.plateaus) == 9 and all(p.steady for p in live.plateaus)
    assert live.fit.n_points == 8  # 1200 us (~0.9 N) is below min_thrust_n
    assert live.sweep.link_stats["drops"] == 0 and live.sweep.link_stats["corrupt"] == 0


def test_the_run_leaves_a_recording_a_record_a_plot_and_a_csv(live: CalibrationOutcome) -> None:
    rec = open_recording(live.recording_path)  # type: ignore[arg-type]
    summary = rec.summary()
    assert summary.topics["/stand/plateau"].count == 9
    assert summary.topics["/stand/sample"].count == live.sweep.samples  # type: ignore[union-attr]
    reasons = [m.reason for _, _, m in rec.messages(["/stand/command"])]
    assert reasons[:3] == ["stream 200 Hz", "arm", "tare"] and reasons[-2:] == ["e-stop: end of sweep", "stream off"]
    assert reasons.count("re-tare") == 8
    assert rec.metadata["spec"]["name"] == "quick" and rec.metadata["stand"]["serial"] == "SIM-11"
    assert "spec_toml" in rec.metadata["vehicle"] and "gamma_w_per_n1_5" in rec.metadata["calibration"]
    assert "sweep.toml" in rec.attachments
    assert live.record is not None and live.record.source == "sweep"
    assert live.record.stand_id == "BenchSim/TS-20N#SIM-11"
    assert live.plot_path is not None and live.plot_path.read_bytes()[:4] == b"\x89PNG"
    assert live.plateaus_csv is not None and len(live.plateaus_csv.read_text().splitlines()) == 10


def test_replaying_the_live_recording_gives_the_same_gamma(live: CalibrationOutcome, tmp_path: Path) -> None:
    replay = run(f"replay://{live.recording_path}", QUICK, tmp_path)
    assert replay.divergence_report is None
    assert replay.fit is not None and live.fit is not None
    assert replay.fit.gamma_w_per_n1_5 == pytest.approx(live.fit.gamma_w_per_n1_5, abs=1e-9)
    assert replay.plateaus == live.plateaus
    assert replay.record is not None and replay.record.source == "replay"


def test_a_replay_with_other_commands_reports_them(live: CalibrationOutcome, tmp_path: Path) -> None:
    spec = dataclasses.replace(QUICK, throttle_us=(1200.0, 1350.0, 1400.0))
    replay = run(f"replay://{live.recording_path}", spec, tmp_path)
    assert replay.divergence_report is not None and "1350" in replay.divergence_report
    # whether the recording's data outlast the other commands depends on its timing; either way no fit
    assert replay.sweep is not None and replay.fit is None and replay.record is None
    strict = run(f"replay://{live.recording_path}?strict=1", spec, tmp_path / "strict")
    assert isinstance(strict.sweep.stopped_by, ReplayDivergence)  # type: ignore[union-attr]


def test_the_shipped_recording_replays_to_its_own_plateaus(tmp_path: Path) -> None:
    path = REPO / "recordings" / "stand_sweep.mcap"
    assert path.stat().st_size < 5 * 2**20
    recorded = [m for _, _, m in open_recording(path).messages(["/stand/plateau"])]
    with ReplayStand(str(path)) as stand:
        outcome = calibrate_stand(stand, QUICK, tmp_path)
        assert not stand.commands.divergences and stand.commands.missing == 0
    assert [p.message() for p in outcome.plateaus] == recorded
    assert outcome.fit is not None and outcome.fit.gamma_w_per_n1_5 == pytest.approx(8.9, rel=0.02)


def test_an_over_current_trip_cuts_within_one_sample_and_names_the_limit(tmp_path: Path, store: Path) -> None:
    # slow enough (50 Hz, 4x: 5 ms of wall time per sample) that the host's reaction is inside one sample
    spec = dataclasses.replace(QUICK, rate_hz=50, throttle_us=(1300.0, 1700.0, 1800.0))
    fault = "fault=overcurrent&fault_at_throttle_us=1650&fault_magnitude=37"  # host 45 A < 47 A < stand 49.5 A
    outcome = run(f"sim://?seed=12&time_scale=4&{fault}", spec, tmp_path)
    sweep = outcome.sweep
    assert sweep is not None and isinstance(sweep.stopped_by, SafetyTrip)
    assert sweep.stopped_by.limit == "current_a_max"
    assert sweep.trip_seq is not None and sweep.cut_seq == sweep.trip_seq + 1
    assert len(outcome.plateaus) == 1 and outcome.plateaus[0].throttle_us == 1300  # what was measured is kept
    assert outcome.fit is None and outcome.record is None and not store.exists()
    rec = open_recording(outcome.recording_path)  # type: ignore[arg-type]
    samples = {m.seq: m for _, _, m in rec.messages(["/stand/sample"])}
    assert samples[sweep.trip_seq].current_a > 45.0 and samples[sweep.cut_seq].throttle_us == 1000
    reasons = [m.reason for _, _, m in rec.messages(["/stand/command"])]
    assert "e-stop: stopped: SafetyTrip current_a_max" in reasons and reasons[-1] == "stream off"
    replay = run(f"replay://{outcome.recording_path}", spec, tmp_path / "replay")  # trips again, same sample
    assert replay.sweep is not None and isinstance(replay.sweep.stopped_by, SafetyTrip)
    assert replay.sweep.trip_seq == sweep.trip_seq and replay.divergence_report is None


def test_ctrl_c_mid_sweep_e_stops_and_closes_the_recording(tmp_path: Path) -> None:
    def interrupt(fraction: float, text: str) -> None:
        if fraction > 0.3:
            raise KeyboardInterrupt

    with open_stand("sim://?seed=16&time_scale=20", limits=QUICK.limits, watchdog_s=QUICK.watchdog_s) as stand:
        with pytest.raises(KeyboardInterrupt):
            calibrate_stand(stand, QUICK, tmp_path, progress=interrupt)
        sim = stand.sim  # type: ignore[attr-defined]
        assert sim.fw.estop and sim.fw.throttle_us == 1000 and sim.estop_times_s
    rec = open_recording(tmp_path / "stand_sweep.mcap")
    assert not rec.truncated
    assert [m.reason for _, _, m in rec.messages(["/stand/command"])][-2:] == ["e-stop: interrupted", "stream off"]


def test_noise_bursts_are_waited_out_or_left_out(tmp_path: Path) -> None:
    # a 0.8 s burst at 1500 us is waited out; a 3.6 s one at 1800 us outlasts max_settle_s
    with open_stand(
        "sim://?seed=13&time_scale=20",
        limits=QUICK.limits,
        slew_us_per_s=QUICK.slew_us_per_s,
        watchdog_s=QUICK.watchdog_s,
    ) as stand:
        stand.sim.inject(SimFault("noise_burst", at_throttle_us=1500, duration_s=0.8, magnitude=40))  # type: ignore[attr-defined]
        stand.sim.inject(SimFault("noise_burst", at_throttle_us=1800, duration_s=3.6, magnitude=40))  # type: ignore[attr-defined]
        outcome = calibrate_stand(stand, QUICK, tmp_path)
    by_level = {p.throttle_us: p for p in outcome.plateaus}
    assert by_level[1500.0].steady and by_level[1500.0].thrust_n_std < 0.3
    assert not by_level[1800.0].steady and by_level[1800.0].thrust_n_std > 1.0
    assert outcome.fit is not None and outcome.fit.n_points == 7  # 1200 (too low) and 1800 (unsteady) left out
    assert outcome.fit.gamma_w_per_n1_5 == pytest.approx(8.9, rel=0.02)
    # the recording says which step the fit left out as unsteady
    recorded = {
        m.throttle_us: m.unsteady for _, _, m in open_recording(outcome.recording_path).messages(["/stand/plateau"])
    }
    assert recorded == {p.throttle_us: not p.steady for p in outcome.plateaus} and recorded[1800.0]


def test_a_ramp_sweep_bins_into_plateaus(tmp_path: Path) -> None:
    doc = {
        "name": "ramp",
        "stream": {"rate_hz": 200},
        "timing": {"settle_s": 0.5},
        "ramp": {"start_us": 1200, "stop_us": 2000, "rate_us_per_s": 100, "bin_us": 50, "direction": "up-down"},
        "limits": {"watchdog_s": 10.0},
    }
    outcome = run("sim://?seed=14&time_scale=20", parse_sweep_spec(doc), tmp_path)
    assert outcome.fit is not None, (
        outcome.sweep.stopped_by if outcome.sweep else None,  # type: ignore[union-attr]
        [p for p in outcome.plateaus if not p.steady],
    )
    ups = [p for p in outcome.plateaus if p.direction == "up"]
    downs = [p for p in outcome.plateaus if p.direction == "down"]
    assert len(ups) == len(downs) == 16
    assert outcome.fit.gamma_w_per_n1_5 == pytest.approx(8.9, rel=0.02)


def test_a_lost_link_ends_the_run_and_keeps_what_was_measured(tmp_path: Path) -> None:
    outcome = run("sim://?seed=15&time_scale=20&fault=unplug&fault_at_s=8", QUICK, tmp_path)
    sweep = outcome.sweep
    assert sweep is not None and isinstance(sweep.stopped_by, LinkLost)
    assert 1 <= len(outcome.plateaus) < 9 and outcome.record is None
    rec = open_recording(outcome.recording_path)  # type: ignore[arg-type]
    assert rec.summary().topics["/stand/plateau"].count == len(outcome.plateaus)
    assert rec.summary().topics["/stand/sample"].count == sweep.samples
