"""The calibration sweep: drive a stand through a :class:`SweepSpec` and measure one plateau per step.

Every decision is made on the samples' own timestamps and throttle echo (reached = the stand
reports the target; settle and averaging windows on stand time), so the same samples give
the same plateaus: a replayed recording reproduces the live run exactly.

Per step: aim the throttle (the stand's driver slews it), wait until the stand reports it,
wait ``settle_s``, average ``average_s``; a window whose thrust spread is too large is dropped
and the next one tried until ``max_settle_s`` (then the plateau is kept but marked unsteady and
left out of the fit). Then optional cooldown and re-tare. A safety trip, a lost link, a stalled
stream or a replay divergence stops the run: the e-stop goes out at once and everything
measured so far is returned (``SweepResult.stopped_by``). Ctrl-C e-stops and re-raises.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from bench.devices.stand.base import THROTTLE_MIN_US, Sample, Stand, StandInfo
from bench.errors import BenchError, CalibrationError, SafetyTrip
from bench.trials.calibration.plateau import Plateau, is_steady, plateau_from_series
from bench.trials.calibration.spec import Step, SweepSpec

#: wall-clock wait for one sample before the stream counts as stalled, s
SAMPLE_TIMEOUT_S = 2.0
#: stand time allowed for the stand to report a throttle target: the slew time, times this
#: (commands may reach a fast simulated stand late: at 10x a host stalled for 1 s of wall time loses
#: 10 s of stand time), plus the margin, s
REACH_SLACK = 2.0
REACH_MARGIN_S = 10.0
#: samples recorded after a trip, to show the cut (stand time, s)
TRIP_TAIL_S = 0.25
#: fewest samples in a ramp bin for it to count as a plateau
MIN_BIN_SAMPLES = 5

ProgressFn = Callable[[float, str], None]
PlateauFn = Callable[[Plateau], None]


@dataclass
class SweepResult:
    """What a sweep measured; ``stopped_by`` is None when it ran to the end."""

    spec: SweepSpec
    info: StandInfo
    plateaus: list[Plateau] = field(default_factory=list)
    samples: int = 0
    t_start_s: float = float("nan")
    t_end_s: float = float("nan")
    stopped_by: BenchError | None = None
    #: seq of the sample that tripped, and of the first sample after it with the ESC at minimum
    trip_seq: int | None = None
    cut_seq: int | None = None
    link_stats: dict[str, int] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return self.stopped_by is None

    def fit_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Thrust and power means of the steady plateaus (the fit applies min_thrust_n)."""
        steady = [p for p in self.plateaus if p.steady]
        return (
            np.array([p.thrust_n_mean for p in steady], dtype=float),
            np.array([p.electrical_power_w_mean for p in steady], dtype=float),
        )


class _Sweep:
    def __init__(self, stand: Stand, spec: SweepSpec, progress: ProgressFn | None, on_plateau: PlateauFn | None):
        self.stand, self.spec = stand, spec
        self.progress = progress or (lambda fraction, text: None)
        self.on_plateau = on_plateau or (lambda p: None)
        self.result = SweepResult(spec, stand.info)
        self.last: Sample | None = None

    # --- sample primitives (all on stand time) ---------------------------------------------
    def next(self) -> Sample:
        s = self.stand.next_sample(SAMPLE_TIMEOUT_S)
        self.last = s
        r = self.result
        r.samples += 1
        if r.samples == 1:
            r.t_start_s = s.t_s
        r.t_end_s = s.t_s
        return s

    def now_s(self) -> float:
        return (self.last or self.next()).t_s

    def wait(self, duration_s: float) -> None:
        end = self.now_s() + duration_s
        while self.next().t_s < end:
            pass

    def aim(self, throttle_us: float, reason: str) -> float:
        """Command a target and wait until the stand reports it; return that sample's time."""
        start_us = self.last.throttle_us if self.last else THROTTLE_MIN_US
        self.stand.set_throttle(throttle_us, reason)
        target = round(throttle_us)
        deadline = self.now_s() + REACH_SLACK * abs(throttle_us - start_us) / self.spec.slew_us_per_s + REACH_MARGIN_S
        while True:
            s = self.next()
            if s.throttle_us == target:
                return s.t_s
            if s.t_s > deadline:
                raise CalibrationError(
                    f"the stand did not reach {target} us by stand time {deadline:.2f} s (reports {s.throttle_us} us)"
                )

    def tare(self) -> None:
        self.aim(THROTTLE_MIN_US, "re-tare")
        self.wait(self.spec.spin_down_s)
        self.stand.tare()

    # --- the sweep -------------------------------------------------------------------------
    def run(self) -> None:
        st, sp = self.stand, self.spec
        st.set_limits(sp.limits)
        st.set_watchdog(sp.watchdog_s)
        st.set_slew_limit(sp.slew_us_per_s)
        st.start_stream(sp.rate_hz)
        st.arm()
        self.wait(sp.spin_down_s)
        if sp.tare_initial:
            st.tare()
        if sp.mode == "steps":
            self.run_steps()
        else:
            self.run_ramp()
        self.aim(THROTTLE_MIN_US, "end")
        self.progress(1.0, "done")

    def run_steps(self) -> None:
        sp = self.spec
        steps = sp.schedule()
        for k, step in enumerate(steps):
            self.progress(k / len(steps), f"step {k + 1}/{len(steps)}: {step.throttle_us:.0f} us {step.direction}")
            if k and sp.retare_between_steps:
                self.tare()
            plateau = self.measure(step)
            self.result.plateaus.append(plateau)
            self.on_plateau(plateau)
            if sp.cooldown_s > 0:
                self.aim(sp.cooldown_throttle_us, "cooldown")
                self.wait(sp.cooldown_s)

    def measure(self, step: Step) -> Plateau:
        sp = self.spec
        t_reach = self.aim(step.throttle_us, f"step {step.index} {step.direction} r{step.repeat}")
        start = t_reach + sp.settle_s
        window: list[Sample] = []
        while True:
            s = self.next()
            if s.t_s < start:
                continue
            window.append(s)
            if s.t_s < start + sp.average_s:
                continue
            p = _plateau(
                window, step.throttle_us, step_index=step.index, repeat_index=step.repeat, direction=step.direction
            )
            steady = is_steady(p, sp.max_thrust_std_n, sp.max_thrust_std_rel)
            if steady or s.t_s - t_reach + sp.average_s > sp.max_settle_s:
                return p if steady else _unsteady(p)
            start, window = s.t_s, []

    def run_ramp(self) -> None:
        sp = self.spec
        ramp = sp.ramp
        assert ramp is not None
        legs = {
            "up": [("up", ramp.start_us, ramp.stop_us)],
            "down": [("down", ramp.stop_us, ramp.start_us)],
            "up-down": [("up", ramp.start_us, ramp.stop_us), ("down", ramp.stop_us, ramp.start_us)],
        }[sp.direction]
        total = len(legs) * sp.repeats
        for repeat in range(sp.repeats):
            for k, (direction, begin, end) in enumerate(legs):
                self.progress((repeat * len(legs) + k) / total, f"ramp {direction} {begin:.0f} -> {end:.0f} us")
                self.aim(begin, f"ramp start {direction} r{repeat}")
                self.wait(sp.settle_s)
                self.stand.set_slew_limit(ramp.rate_us_per_s)
                try:
                    samples = self.collect_ramp(end, f"ramp {direction} r{repeat}")
                finally:
                    self.stand.set_slew_limit(sp.slew_us_per_s)
                for p in _bins(samples, ramp.start_us, ramp.bin_us, repeat, direction, sp):
                    self.result.plateaus.append(p)
                    self.on_plateau(p)

    def collect_ramp(self, end_us: float, reason: str) -> list[Sample]:
        _sp, ramp = self.spec, self.spec.ramp
        assert ramp is not None
        begin = self.last.throttle_us if self.last else THROTTLE_MIN_US
        self.stand.set_throttle(end_us, reason)
        deadline = self.now_s() + REACH_SLACK * abs(end_us - begin) / ramp.rate_us_per_s + REACH_MARGIN_S
        samples: list[Sample] = []  # only while the ramp moves: not at its start level, not at its end
        while True:
            s = self.next()
            if s.throttle_us == round(end_us):
                return samples
            if s.throttle_us != begin:
                samples.append(s)
            if s.t_s > deadline:
                raise CalibrationError(f"the ramp did not reach {end_us:.0f} us by stand time {deadline:.2f} s")

    def tail(self) -> None:
        """After a trip: record a short tail (the cut) and note the first sample at minimum."""
        r = self.result
        r.trip_seq = self.last.seq if self.last else None
        end = (self.last.t_s if self.last else 0.0) + TRIP_TAIL_S
        for _ in range(int(self.spec.rate_hz * TRIP_TAIL_S) + 5):
            try:
                s = self.next()
            except BenchError:
                return
            if r.cut_seq is None and s.throttle_us == THROTTLE_MIN_US:
                r.cut_seq = s.seq
            if s.t_s >= end:
                return


def _plateau(
    window: list[Sample], throttle_us: float, *, step_index: int, repeat_index: int, direction: str
) -> Plateau:
    t = np.fromiter((s.t_s for s in window), float, len(window))
    return plateau_from_series(
        throttle_us,
        t,
        np.fromiter((s.thrust_n for s in window), float, len(window)),
        np.fromiter((s.electrical_power_w for s in window), float, len(window)),
        np.fromiter((s.voltage_v for s in window), float, len(window)),
        np.fromiter((s.current_a for s in window), float, len(window)),
        np.fromiter((s.rpm for s in window), float, len(window)),
        step_index=step_index,
        repeat_index=repeat_index,
        direction=direction,
    )


def _unsteady(p: Plateau) -> Plateau:
    return replace(p, steady=False)


def _bins(
    samples: list[Sample], start_us: float, bin_us: float, repeat: int, direction: str, spec: SweepSpec
) -> list[Plateau]:
    """Ramp samples binned by throttle; a bin is steady when the thrust's spread about its linear
    trend (the ramp itself) passes the plateau test."""
    groups: dict[int, list[Sample]] = {}
    for s in samples:
        groups.setdefault(int((s.throttle_us - start_us) // bin_us), []).append(s)
    out = []
    for i, k in enumerate(sorted(groups, reverse=direction == "down")):
        group = groups[k]
        if len(group) < MIN_BIN_SAMPLES:
            continue
        p = _plateau(group, start_us + (k + 0.5) * bin_us, step_index=i, repeat_index=repeat, direction=direction)
        t = np.array([s.t_s for s in group])
        f = np.array([s.thrust_n for s in group])
        detrended = f - np.polyval(np.polyfit(t - t[0], f, 1), t - t[0])
        trend_free = replace(p, thrust_n_std=float(np.std(detrended, ddof=2)))
        out.append(p if is_steady(trend_free, spec.max_thrust_std_n, spec.max_thrust_std_rel) else _unsteady(p))
    return out


def run_sweep(
    stand: Stand, spec: SweepSpec, *, progress: ProgressFn | None = None, on_plateau: PlateauFn | None = None
) -> SweepResult:
    """Run the sweep; always ends with the throttle at minimum, the stand e-stopped, the stream off."""
    sweep = _Sweep(stand, spec, progress, on_plateau)
    reason = "end of sweep"
    try:
        sweep.run()
    except BenchError as exc:
        reason = (
            f"stopped: {type(exc).__name__} {exc.limit}"
            if isinstance(exc, SafetyTrip)
            else f"stopped: {type(exc).__name__}"
        )
        stand.estop(reason)
        sweep.result.stopped_by = exc
        if isinstance(exc, SafetyTrip):
            sweep.tail()
    except BaseException:
        stand.estop("interrupted")
        raise
    else:
        stand.estop(reason)
    finally:
        with contextlib.suppress(BenchError):
            stand.stop_stream()
        sweep.result.link_stats = stand.stats.as_dict()
    return sweep.result
