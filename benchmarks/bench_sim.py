"""Simulated vehicle: lockstep real-time factor of 60 s of flight at 1 kHz, recorder off and on.

The flight: the morphing vehicle with 1 kg at (0, +0.15 m) body unknown to the firmware, the
adaptive controller, default noise and gusts; arm, take off to 2 m, hold to 60 s. Nobody hands the
firmware the true mass properties: with the companion's decision object in the loop
(:class:`bench.companion.lockstep.LockstepCompanion`) it estimates them, morphs and pushes what it
estimated; without it the firmware's hover-thrust estimator carries the payload at the X arms.

Side by side in one run, each the best of ``ROUNDS`` on a shared machine:

- recorder off, no companion (the bench's baseline);
- recorder on at ``record_every=10``: six topics at 100 Hz each (the catalogue's order of rates);
- recorder on at ``record_every=1``: six topics at 1 kHz, for reference;
- the companion in the loop (50 Hz), recorder off.

Targets: >= 20x real time on one core with the recorder on; >= 80x with the companion in the loop.
With it, the companion's decision cost per estimate (estimate -> morphology -> goals and
parameters), median and worst, and its cost per flight sample.
"""

from __future__ import annotations

import math
import statistics
import tempfile
import time
from pathlib import Path

from bench.companion.decision import Companion, Step
from bench.companion.lockstep import LockstepCompanion
from bench.devices.vehicle.flight_sample import FlightSample
from bench.model.vehicle import Payload, VehicleSpec
from bench.sim.lockstep import run_lockstep
from bench.sim.vehicle.vehicle import SimVehicle
from bench.telemetry.recorder import Recorder
from bench.vehicles import load_vehicle
from benchmarks.report import md_table, write_section

FLIGHT_S = 60.0
ROUNDS = 3
TARGET_RTF = 20.0
#: the companion in the loop, recorder off (issue 24)
TARGET_COMPANION_RTF = 80.0
PAYLOAD = Payload(1.0, (0.0, 0.15))
SPEC = load_vehicle()


class TimedCompanion(Companion):
    """The decision object, timing each :meth:`step` that took an estimate (estimate -> morphology ->
    goals and parameters) and each sample's :meth:`on_flight` (the estimator's filter and window)."""

    def __init__(self, spec: VehicleSpec) -> None:
        super().__init__(spec)
        self.decision_s: list[float] = []
        self.sample_s: list[float] = []

    def on_flight(self, sample: FlightSample) -> None:
        t0 = time.perf_counter()
        super().on_flight(sample)
        self.sample_s.append(time.perf_counter() - t0)

    def step(self, now_s: float) -> Step:
        t0 = time.perf_counter()
        out = super().step(now_s)
        if out.estimate is not None:
            self.decision_s.append(time.perf_counter() - t0)
        return out


#: the companion's decision costs of the last flight with it (s): per estimate, per sample
COSTS: dict[str, list[float]] = {}


def fly(path: Path | None, record_every: int, companion: bool) -> tuple[float, float, int, str | None, str]:
    """One 60 s flight; (wall s, sim s, records, crash, final arms) over the lockstep run only."""
    veh = SimVehicle(payload=PAYLOAD, seed=7)
    veh.arm()
    veh.takeoff(2.0)
    decisions = TimedCompanion(SPEC) if companion else None
    loop = LockstepCompanion(decisions) if decisions is not None else None

    def script(_t_s: float, v: SimVehicle) -> None:
        assert loop is not None
        loop.poll(v)

    rec = Recorder(path) if path is not None else None
    try:
        run = run_lockstep(
            veh,
            FLIGHT_S,
            recorder=rec,
            record_every=record_every,
            script=script if loop is not None else None,
            # as fly_lockstep hooks it: polled at its 50 Hz, the vehicle stepped 20 ticks between
            script_every=round(1.0 / (loop.rate_hz * veh.dt_s)) if loop is not None else 1,
        )
    finally:
        if rec is not None:
            rec.close()
    if decisions is not None:
        COSTS["decision"], COSTS["sample"] = decisions.decision_s, decisions.sample_s
    arms = "/".join(f"{math.degrees(t):.0f}" for t in veh.state.theta_meas_rad)
    return run.wall_time_s, run.sim_time_s, run.records, run.crashed, arms


def main() -> None:
    cases = [
        ("recorder off (baseline)", None, False),
        ("recorder on, every 10 ticks (100 Hz/topic)", 10, False),
        ("recorder on, every tick (1 kHz/topic)", 1, False),
        ("companion in the loop, recorder off", None, True),
    ]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        baseline_s = math.inf
        decision_s: list[float] = []
        sample_s: list[float] = []
        for label, every, companion in cases:
            walls, sims, records, crashed, size = [], [], 0, None, 0
            for r in range(ROUNDS):
                path = Path(tmp) / f"run{every}_{r}.mcap" if every is not None else None
                wall, sim, records, crashed, arms = fly(path, every or 1, companion)
                walls.append(wall)
                sims.append(sim)
                if path is not None:
                    size = path.stat().st_size
                if companion:
                    decision_s += COSTS["decision"]
                    sample_s += COSTS["sample"]
            best = min(walls)
            baseline_s = min(baseline_s, best) if label.startswith("recorder off (baseline)") else baseline_s
            rtf_best, rtf_median = sims[0] / best, sims[0] / statistics.median(walls)
            rows.append(
                [
                    label,
                    f"{rtf_best:.1f}x",
                    f"{rtf_median:.1f}x",
                    f"{1e6 * best / (sims[0] * 1000):.1f}",
                    records * 6 if every else 0,
                    f"{size / 1e6:.1f}" if every else "-",
                    _target(rtf_best, every, companion),
                    crashed or "-",
                    f"{best / baseline_s:.2f}x",
                    arms,
                ]
            )
            print(f"{label:45s} best {rtf_best:6.1f}x  median {rtf_median:6.1f}x  crashed={crashed}", flush=True)
    header = [
        "run",
        "real-time factor (best)",
        "(median)",
        "us per 1 ms tick",
        "messages",
        "file MB",
        "target",
        "crash",
        "wall vs baseline",
        "arms at 60 s (deg)",
    ]
    md = (
        "60 s of flight (1 kg at (0, 0.15) m unknown to the firmware, adaptive controller, default noise and "
        "gusts; take-off, hold; with the companion's decision object in the loop it estimates, morphs and "
        "pushes) at the 1 kHz physics step, lockstep as fast as possible, "
        f"best and median of {ROUNDS} rounds on one core. Recorded topics: /vehicle/state, /vehicle/rotors, "
        "/arms/state, /sim/truth, /vehicle/controller, /vehicle/setpoint (+ /vehicle/mode on change). "
        f"Targets: >= {TARGET_RTF:.0f}x real time with the recorder on; >= {TARGET_COMPANION_RTF:.0f}x with the "
        "companion in the loop (polled at its 50 Hz, as `fly_lockstep` hooks it).\n\n"
        + md_table(header, rows)
        + "\n\n"
        + _costs_md(decision_s, sample_s)
    )
    write_section("sim", "Simulated vehicle: lockstep real-time factor", md)


def _target(rtf: float, every: int | None, companion: bool) -> str:
    if companion:
        return f">= {TARGET_COMPANION_RTF:.0f}x: " + ("yes" if rtf >= TARGET_COMPANION_RTF else "no")
    if every is None:
        return "-"
    return f">= {TARGET_RTF:.0f}x: " + ("yes" if rtf >= TARGET_RTF else "no")


def _costs_md(decision_s: list[float], sample_s: list[float]) -> str:
    """The companion's cost per estimate and per sample over the companion flights' rounds."""
    if not decision_s or not sample_s:
        return ""

    def us(v: float) -> str:
        return f"{1e6 * v:,.0f}"

    rows = [
        [
            "estimate -> morphology -> goals and parameters (`Companion.step` with an estimate, 2 Hz)",
            len(decision_s),
            us(statistics.median(decision_s)),
            us(max(decision_s)),
            f"{1e6 * sum(decision_s) / (ROUNDS * FLIGHT_S * 1000):.2f}",
        ],
        [
            "one flight sample into the estimator (`Companion.on_flight`, 50 Hz)",
            len(sample_s),
            us(statistics.median(sample_s)),
            us(max(sample_s)),
            f"{1e6 * sum(sample_s) / (ROUNDS * FLIGHT_S * 1000):.2f}",
        ],
    ]
    header = ["companion's work", "calls", "median (us)", "worst (us)", "us per 1 ms tick"]
    return (
        f"The companion's decision cost in those flights ({ROUNDS} rounds together; the exact solver): "
        "an estimate whose payload is within the noise of the one the arms are at is not solved again "
        "(`docs/companion.md`), so the worst case is a solve.\n\n" + md_table(header, rows)
    )


if __name__ == "__main__":
    main()
