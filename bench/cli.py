"""The `bench` command line: one Typer app; each area registers its commands.

Each module in ``bench.commands`` exposes ``register(app)``. Errors the user can cause
(:class:`bench.errors.UserError`) print one line and exit with status 2.
"""

from __future__ import annotations

import importlib
import sys

import typer

from bench.errors import UserError

app = typer.Typer(
    name="bench",
    help="Test bench for the morphing quadrotor: model, simulation, calibration, trials, logs.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

#: command modules in the order their commands appear in `bench --help`
COMMAND_MODULES = (
    "bench.commands.model_cmds",  # demo, morphology
    "bench.commands.telemetry_cmds",  # info, recover
    "bench.commands.sim_cmds",  # sim
    "bench.commands.trial_cmds",  # trial
    "bench.commands.sweep_cmds",  # sweep
    "bench.commands.companion_cmds",  # companion
    "bench.commands.params_cmds",  # params
    "bench.commands.arms_cmds",  # arms
    "bench.commands.stand_cmds",  # calibrate, stand
)

for _name in COMMAND_MODULES:
    importlib.import_module(_name).register(app)


def main() -> None:
    """Console-script entry point.

    Typer/click in standalone mode print usage errors on one line with exit status 2 and
    turn Ctrl-C into "Aborted!"; errors our code raises for bad input (:class:`UserError`)
    get the same treatment here: one line on stderr, exit status 2, no traceback.
    """
    try:
        app()  # standalone mode: exits by itself (SystemExit) with the command's status
    except UserError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
