"""The dashboards' layouts as Rerun blueprints, built here and saved in the top-level ``dashboards/``.

``bench replay`` sends the blueprint of its dashboard with the data; the saved ``.rbl`` files are
the same blueprints, for a recording converted elsewhere (``rerun RUN.rrd dashboards/flight.rbl``),
and ship with the package (:data:`bench.shipped.DASHBOARDS`). Rewrite them after changing a layout
with ``python -m bench.dashboards.blueprints``: in a checkout that writes the top-level files (the
shipped folder is a link to them), or ``--dir`` elsewhere (a test checks they hold the views built here).

- ``flight``: the vehicle in 3-D, the flight series, the state lanes, commands and decisions;
- ``stand``: P against f with the fit, the raw samples over time, the plateaus;
- ``compare``: ``flight`` for two runs (roots ``a`` and ``b``) on one timeline.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from pathlib import Path

import rerun.blueprint as rrb

from bench import shipped
from bench.dashboards import layout as L

#: the saved blueprints: the checkout's dashboards/ in a checkout, the installed copies in a wheel
DASHBOARDS_DIR = shipped.DASHBOARDS


def _paths(roots: Sequence[str], *paths: str) -> list[str]:
    """Entity-path expressions for ``paths`` (and everything under them) in every run."""
    return [f"/{L.under(root, p)}/**" for root in roots for p in paths]


def _plot(name: str, roots: Sequence[str], *paths: str) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(
        name=name, origin="/", contents=_paths(roots, *paths), plot_legend=rrb.PlotLegend(visible=True)
    )


def _panels() -> list[rrb.BlueprintPart]:
    """Time panel on the sample time; the blueprint and selection panels folded away."""
    return [
        rrb.TimePanel(timeline=L.SAMPLE_TIME, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    ]


def flight(roots: Sequence[str] = ("",)) -> rrb.Blueprint:
    """The flight dashboard for the runs under ``roots``."""
    scene = rrb.Spatial3DView(
        name="vehicle (world NED, body FRD): CoG truth grey, estimate orange; setpoint pink",
        origin="/",
        contents=_paths(roots, L.WORLD),
        # from behind-left and above the hover point (NED: up is -z), following the first run's vehicle
        eye_controls=rrb.EyeControls3D(
            position=(-0.75, -0.6, -2.5),
            look_target=(0.0, 0.0, -2.0),
            eye_up=(0.0, 0.0, -1.0),
            tracking_entity=f"/{L.under(roots[0], L.VEHICLE)}",
        ),
    )
    lanes = rrb.StateTimelineView(
        name="flight mode, landed state, trial, payload",
        origin="/",
        contents=_paths(roots, L.FLIGHT_MODE, L.LANDED_STATE, L.TRIAL, L.PAYLOAD_STATE),
    )
    text = rrb.Tabs(
        rrb.TextLogView(name="commands and log", origin="/", contents=_paths(roots, L.COMMANDS, L.LOG)),
        rrb.TextLogView(name="companion decisions", origin="/", contents=_paths(roots, L.DECISIONS)),
        rrb.TextDocumentView(name="notes", origin="/", contents=_paths(roots, L.RUN_NOTES)),
    )
    series = rrb.Grid(
        _plot("rotor thrust (N)", roots, L.THRUST_N),
        _plot("arm angle theta (deg): commanded, measured, decided", roots, "plots/arm_theta_deg"),
        _plot("mass (kg): estimate vs truth", roots, "plots/mass_kg"),
        _plot("CoG x, y (m, body): estimate vs truth", roots, "plots/cog_body_m"),
        _plot("position error (m, NED)", roots, L.POSITION_ERROR),
        _plot("electrical power (W)", roots, "plots/electrical_power_w"),
        grid_columns=2,
    )
    layout = rrb.Horizontal(rrb.Vertical(scene, lanes, text, row_shares=[4, 2, 2]), series, column_shares=[2, 3])
    return rrb.Blueprint(layout, *_panels())


def stand(roots: Sequence[str] = ("",)) -> rrb.Blueprint:
    """The stand dashboard for the runs under ``roots``."""
    until_cursor = [
        rrb.VisibleTimeRange(
            timeline, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
        )
        for timeline in (L.SAMPLE_TIME, L.LOG_TIME)
    ]
    curve = rrb.Spatial2DView(
        name="P against f: samples up to the cursor, plateaus, fit P = gamma f^1.5 with its 95 % band",
        origin="/",
        contents=_paths(roots, L.POWER_CURVE),
        time_ranges=until_cursor,
    )
    series = rrb.Vertical(
        _plot("thrust (N): samples and plateaus", roots, L.STAND_THRUST_N, L.STAND_PLATEAU_THRUST_N),
        _plot("electrical power (W): samples and plateaus", roots, L.STAND_POWER_W, L.STAND_PLATEAU_POWER_W),
        _plot("throttle (us)", roots, L.STAND_THROTTLE_US),
    )
    text = rrb.Tabs(
        rrb.TextDocumentView(name="fit", origin="/", contents=_paths(roots, L.FIT_REPORT)),
        rrb.TextLogView(name="commands", origin="/", contents=_paths(roots, L.STAND_COMMANDS)),
        rrb.TextDocumentView(name="notes", origin="/", contents=_paths(roots, L.RUN_NOTES)),
    )
    layout = rrb.Horizontal(rrb.Vertical(curve, text, row_shares=[3, 1]), series, column_shares=[1, 1])
    return rrb.Blueprint(layout, *_panels())


def compare(roots: Sequence[str] = L.COMPARE_ROOTS) -> rrb.Blueprint:
    """Two flights on one timeline."""
    return flight(roots)


#: dashboard name -> blueprint builder (taking the run roots)
BLUEPRINTS: dict[str, Callable[[Sequence[str]], rrb.Blueprint]] = {"flight": flight, "stand": stand}
#: the files in dashboards/: name -> blueprint
SAVED: dict[str, Callable[[], rrb.Blueprint]] = {"flight": flight, "stand": stand, "compare": compare}


def save_all(directory: Path = DASHBOARDS_DIR) -> list[Path]:
    """Write every saved blueprint as ``directory/NAME.rbl``."""
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name, build in SAVED.items():
        path = directory / f"{name}.rbl"
        build().save(L.APP_ID, str(path))
        written.append(path)
    return written


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dir", type=Path, default=None, help=f"where to write the .rbl files [{DASHBOARDS_DIR}]")
    args = parser.parse_args(argv)
    if args.dir is None and not shipped.IN_CHECKOUT:
        parser.error(f"{DASHBOARDS_DIR} belongs to the installed package: give --dir DIR (or run from a checkout)")
    for path in save_all(args.dir or DASHBOARDS_DIR):
        print(path)


if __name__ == "__main__":
    main()
