"""The stand dashboard's data: a thrust-stand sweep as Rerun entities (paths in :mod:`.layout`).

- the raw samples over time: thrust, electrical power, throttle (/stand/sample), with the
  plateaus (/stand/plateau) as points on them and the commands (/stand/command) as text;
- P against f: every sample and every plateau in the thrust-power plane, the eq (3) fit
  P = gamma f^1.5 of the steady plateaus (``bench.trials.calibration.fit``, the fit
  ``bench calibrate`` makes) and its 95 % confidence band (gamma's interval), with the figures.

Rerun's 2-D view draws y downwards and has no axes, so the P-f plane is drawn on a canvas of
:data:`CANVAS_W` x :data:`CANVAS_H` units: x = f / f_max * CANVAS_W, y = -P / P_max * CANVAS_H
(power up), with its own axes and ticks labelled in N and W.
"""

from __future__ import annotations

import json
import math

import numpy as np
import numpy.typing as npt
import rerun as rr

from bench.dashboards import layout as L
from bench.dashboards import style
from bench.dashboards.columns import Columns, Conversion, Static
from bench.dashboards.run_loader import Run
from bench.dashboards.style import RunStyle
from bench.errors import CalibrationError
from bench.telemetry import messages as m
from bench.telemetry.messages import StandPlateau
from bench.trials.calibration.fit import PowerLawFit, fit_power_law

FloatArray = npt.NDArray[np.float64]

#: topics the stand dashboard draws
TOPICS = frozenset({"/stand/sample", "/stand/plateau", "/stand/command"})
CANVAS_W, CANVAS_H = 400.0, 300.0
SAMPLE_COLOR: style.Rgb = (120, 150, 200)
PLATEAU_COLOR: style.Rgb = (20, 60, 160)
UNSTEADY_COLOR: style.Rgb = (170, 170, 170)
FIT_COLOR: style.Rgb = (230, 120, 0)
#: points of the drawn fit curve
CURVE_POINTS = 100
#: the fit curve runs this far beyond the largest thrust measured
CURVE_OVERSHOOT = 1.05
#: the round numbers an axis ends on (times a power of ten)
ROUND_STEPS = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)


def convert_stand(run: Run, run_style: RunStyle | None = None) -> Conversion:
    """Every stand entity the recording has data for."""
    s = run_style or RunStyle()
    out = Conversion()
    samples = run.messages("/stand/sample", m.StandSample)
    plateaus = run.messages("/stand/plateau", m.StandPlateau)
    thrust = np.array([m.thrust_n for m in samples], dtype=np.float64)
    power = np.array([m.electrical_power_w for m in samples], dtype=np.float64)
    p_thrust = np.array([m.thrust_n_mean for m in plateaus], dtype=np.float64)
    p_power = np.array([m.electrical_power_w_mean for m in plateaus], dtype=np.float64)
    fit = _fit(run, plateaus, out)
    f_top_n = _finite_max(np.r_[thrust, p_thrust]) * CURVE_OVERSHOOT  # the fit is drawn this far
    p_top_w = _finite_max(np.r_[power, p_power])
    if fit is not None:
        p_top_w = max(p_top_w, fit.gamma_ci95[1] * f_top_n**1.5)
    canvas = Canvas(_round_up(f_top_n), _round_up(p_top_w))
    if samples:
        times = run.times("/stand/sample")
        throttle = np.array([m.throttle_us for m in samples], dtype=np.float64)
        out.add(
            Columns(L.STAND_THRUST_N, rr.Scalars, times, {"scalars": thrust}, source="/stand/sample"),
            Columns(L.STAND_POWER_W, rr.Scalars, times, {"scalars": power}, source="/stand/sample"),
            Columns(L.STAND_THROTTLE_US, rr.Scalars, times, {"scalars": throttle}, source="/stand/sample"),
            Columns(
                L.POWER_CURVE_SAMPLES,
                rr.Points2D,
                times,
                {"positions": canvas.xy(thrust, power)},
                source="/stand/sample",
            ),
            Static(
                L.STAND_THRUST_N, rr.SeriesLines(names=[s.name("thrust (samples)")], colors=[s.color(SAMPLE_COLOR)])
            ),
            Static(L.STAND_POWER_W, rr.SeriesLines(names=[s.name("power (samples)")], colors=[s.color(SAMPLE_COLOR)])),
            Static(L.STAND_THROTTLE_US, rr.SeriesLines(names=[s.name("throttle")], colors=[s.color(style.TRUTH)])),
            Static(L.POWER_CURVE_SAMPLES, rr.Points2D.from_fields(colors=[s.color(SAMPLE_COLOR)], radii=[1.0])),
        )
    else:
        out.notes.append("no /stand/sample: the raw samples are left out")
    if plateaus:
        times = run.times("/stand/plateau")
        steady = np.array([not m.unsteady for m in plateaus], dtype=np.bool_)
        labels = [_plateau_label(m) for m in plateaus]
        out.add(
            Columns(L.STAND_PLATEAU_THRUST_N, rr.Scalars, times, {"scalars": p_thrust}, source="/stand/plateau"),
            Columns(L.STAND_PLATEAU_POWER_W, rr.Scalars, times, {"scalars": p_power}, source="/stand/plateau"),
            Columns(
                L.POWER_CURVE_PLATEAUS,
                rr.Points2D,
                times,
                {
                    "positions": canvas.xy(p_thrust, p_power),
                    "labels": labels,
                    "colors": [s.color(PLATEAU_COLOR if ok else UNSTEADY_COLOR) for ok in steady],
                },
                source="/stand/plateau",
            ),
            Static(
                L.STAND_PLATEAU_THRUST_N,
                rr.SeriesPoints(names=[s.name("plateau mean")], colors=[s.color(PLATEAU_COLOR)], marker_sizes=[5.0]),
            ),
            Static(
                L.STAND_PLATEAU_POWER_W,
                rr.SeriesPoints(names=[s.name("plateau mean")], colors=[s.color(PLATEAU_COLOR)], marker_sizes=[5.0]),
            ),
            Static(L.POWER_CURVE_PLATEAUS, rr.Points2D.from_fields(radii=[4.0], show_labels=True)),
        )
        if fit is not None:
            out.add(*_fit_drawn(run, s, canvas, fit, f_top_n))
    else:
        out.notes.append("no /stand/plateau: the plateaus and the fit are left out")
    if run.has("/stand/command"):
        commands = run.messages("/stand/command", m.StandCommand)
        texts = [s.name(f"{m.reason}: throttle {m.throttle_us:.0f} us") for m in commands]
        out.add(
            Columns(
                L.STAND_COMMANDS,
                rr.TextLog,
                run.times("/stand/command"),
                {"text": texts, "level": ["INFO"] * len(texts)},
                source="/stand/command",
            )
        )
    else:
        out.notes.append("no /stand/command: the commands are left out")
    out.add(*canvas.axes(s))
    return out


def _plateau_label(plateau: StandPlateau) -> str:
    return f"{plateau.throttle_us:.0f} us" + (" (unsteady)" if plateau.unsteady else "")


def _min_thrust_n(run: Run, out: Conversion) -> float:
    """The sweep's min_thrust_n (points below it are left out of the fit), from its spec metadata."""
    raw = run.metadata.get("spec", {}).get("min_thrust_n")
    try:
        value = float(json.loads(raw)) if raw is not None else math.nan
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value):
        out.notes.append("no min_thrust_n in the sweep's spec metadata: every steady plateau is fitted")
        return 0.0
    return value


def _fit(run: Run, plateaus: list[StandPlateau], out: Conversion) -> PowerLawFit | None:
    """The eq (3) fit of the steady plateaus, as ``bench calibrate`` makes it (None, noted, without one)."""
    if not plateaus:
        return None
    steady = [p for p in plateaus if not p.unsteady]
    try:
        return fit_power_law(
            [p.thrust_n_mean for p in steady], [p.electrical_power_w_mean for p in steady], _min_thrust_n(run, out)
        )
    except CalibrationError as exc:
        out.notes.append(f"no fit: {exc}")
        return None


def _fit_drawn(run: Run, s: RunStyle, canvas: Canvas, fit: PowerLawFit, f_top_n: float) -> list[Static]:
    """The fitted curve from 0 to ``f_top_n``, its 95 % band (gamma's interval), and its figures."""
    f = np.linspace(0.0, f_top_n, CURVE_POINTS)
    lo, hi = fit.gamma_ci95
    curve = canvas.xy(f, fit.gamma_w_per_n1_5 * f**1.5)  # eq (3)
    band = [canvas.xy(f, lo * f**1.5), canvas.xy(f, hi * f**1.5)]
    return [
        Static(
            L.POWER_CURVE_FIT,
            rr.LineStrips2D(
                [curve],
                colors=[s.color(FIT_COLOR)],
                radii=[1.2],
                labels=[s.name(f"P = {fit.gamma_w_per_n1_5:.3f} f^1.5")],
            ),
        ),
        Static(
            L.POWER_CURVE_BAND, rr.LineStrips2D(band, colors=[s.color(style.lighter(FIT_COLOR))] * 2, radii=[0.6] * 2)
        ),
        Static(L.FIT_REPORT, rr.TextDocument(_fit_report(run, fit), media_type="text/markdown")),
    ]


def _fit_report(run: Run, fit: PowerLawFit) -> str:
    lo, hi = fit.gamma_ci95
    rows = [
        ("gamma (eq 3)", f"{fit.gamma_w_per_n1_5:.4f} W/N^1.5"),
        ("95 % CI", f"{lo:.4f} .. {hi:.4f}"),
        ("R^2", f"{fit.r2:.5f}"),
        ("RMS residual", f"{fit.rmse_w:.2f} W"),
        ("points fitted", f"{fit.n_points} ({fit.n_excluded} below {fit.min_thrust_n:g} N left out)"),
        ("with offset", f"P = {fit.offset.c_w:.2f} W + {fit.offset.gamma_w_per_n1_5:.4f} f^1.5"),
    ]
    if fit.exponent is not None:
        rows.append(("free exponent", f"P = {fit.exponent.a:.3f} f^{fit.exponent.b:.3f}"))
    table = "\n".join(f"| {k} | {v} |" for k, v in rows)
    return f"### {run.label}: P = gamma f^1.5 of the steady plateaus\n\n| | |\n|---|---|\n{table}\n"


class Canvas:
    """Maps thrust (N) and power (W) onto the 2-D view's units, power upwards."""

    def __init__(self, f_max_n: float, p_max_w: float) -> None:
        self.f_max_n, self.p_max_w = f_max_n, p_max_w

    def xy(self, thrust_n: FloatArray, power_w: FloatArray) -> FloatArray:
        """(N, 2) canvas positions."""
        return np.column_stack([thrust_n / self.f_max_n * CANVAS_W, -power_w / self.p_max_w * CANVAS_H])

    def axes(self, s: RunStyle) -> list[Static]:
        """The two axes, their ticks and tick labels (N along x, W up y)."""
        f_ticks = _ticks(self.f_max_n)
        p_ticks = _ticks(self.p_max_w)
        tick = 4.0
        lines = [np.array([[0.0, 0.0], [CANVAS_W, 0.0]]), np.array([[0.0, 0.0], [0.0, -CANVAS_H]])]
        lines += [np.array([[x, 0.0], [x, tick]]) for x in f_ticks / self.f_max_n * CANVAS_W]
        lines += [np.array([[0.0, -y], [-tick, -y]]) for y in p_ticks / self.p_max_w * CANVAS_H]
        label_xy = [(x, 3 * tick) for x in f_ticks / self.f_max_n * CANVAS_W]
        label_xy += [(-3 * tick, -y) for y in p_ticks / self.p_max_w * CANVAS_H]
        labels = [f"{v:g} N" for v in f_ticks] + [f"{v:g} W" for v in p_ticks]
        label_xy += [(CANVAS_W / 2, 8 * tick), (-12 * tick, -CANVAS_H / 2)]
        labels += ["thrust f", "power P"]
        return [
            Static(
                L.POWER_CURVE_AXES + "/lines",
                rr.LineStrips2D(lines, colors=[style.TRUTH] * len(lines), radii=[0.5] * len(lines)),
            ),
            Static(
                L.POWER_CURVE_AXES + "/labels",
                rr.Points2D(
                    label_xy,
                    labels=labels,
                    radii=[0.01] * len(labels),
                    colors=[style.TRUTH] * len(labels),
                    show_labels=True,
                ),
            ),
        ]


def _finite_max(values: FloatArray) -> float:
    """The largest finite value (0 if there is none)."""
    finite = values[np.isfinite(values)]
    return float(finite.max()) if finite.size else 0.0


def _round_up(value: float) -> float:
    """The next round number (:data:`ROUND_STEPS` x 10^k) at or above ``value`` (1 for none)."""
    if not value > 0:
        return 1.0
    scale = 10.0 ** math.floor(math.log10(value))
    return next(step * scale for step in ROUND_STEPS if step * scale >= value * (1 - 1e-12))


def _ticks(top: float) -> FloatArray:
    """Four to ten round ticks from 0 to ``top``."""
    scale = 10.0 ** math.floor(math.log10(top))
    step = next(s * scale for s in (0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 2.5, 5.0) if top / (s * scale) <= 8)
    return np.arange(0.0, top + step / 2, step)
