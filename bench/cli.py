"""The `bench` command line: one Typer app; each area registers its commands.

Each module in ``bench.commands`` exposes ``register(app)``. Errors the user can cause
(:class:`bench.errors.UserError`) print one line and exit with status 2. The global options:
``--project DIR`` names the project folder (:mod:`bench.project`) for the command it runs;
``--verbose`` shows the libraries' logs too (:mod:`bench.logs`: by default they go to a log file).

Start-up stays light (every ``bench ...``, ``--help`` and a bad flag too, imports every command
module): a command module imports at its top only what its options need, and its heavy dependencies
(the rig, the model, numpy, rich) inside the command, after checking its input. ``tests/test_startup.py``
holds this.
"""

from __future__ import annotations

import functools
import importlib
import sys
from pathlib import Path
from typing import Annotated, NoReturn

import typer

from bench import logs, project
from bench.commands.live_opt import with_bare_live
from bench.errors import UserError

app = typer.Typer(
    name="bench",
    help="Test bench for the morphing quadrotor: model, simulation, calibration, trials, logs.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root(
    ctx: typer.Context,
    project_dir: Annotated[
        Path | None,
        typer.Option(
            "--project",
            metavar="DIR",
            help=f"the lab's project folder: calibrations/, recordings/, default outputs "
            f"(default: ${project.PROJECT_ENV}, else the current directory)",
        ),
    ] = None,
    verbose: Annotated[
        bool,
        typer.Option(
            "--verbose",
            "-v",
            help=f"also show the libraries' logs (MAVSDK, pymavlink, uvicorn) on stderr; they always go "
            f"to the log file (${logs.LOG_ENV}, default ~/.local/state/bench/bench.log)",
        ),
    ] = False,
) -> None:
    """Test bench for the morphing quadrotor: model, simulation, calibration, trials, logs."""
    logs.setup(verbose)
    project.choose(project_dir)
    ctx.call_on_close(lambda: project.choose(None))  # the choice lasts as long as the command
    project.check()


#: command modules in the order their commands appear in `bench --help`
COMMAND_MODULES = (
    "bench.commands.showcase_cmds",  # showcase and demo, its other name (make demo)
    "bench.commands.model_cmds",  # paper-grid, morphology
    "bench.commands.telemetry_cmds",  # info, recover
    "bench.commands.replay_cmds",  # replay
    "bench.commands.ulog_cmds",  # import, estimate
    "bench.commands.sim_cmds",  # sim
    "bench.commands.trial_cmds",  # trial
    "bench.commands.sweep_cmds",  # sweep, mismatch
    "bench.commands.companion_cmds",  # companion
    "bench.commands.params_cmds",  # params
    "bench.commands.arms_cmds",  # arms
    "bench.commands.stand_cmds",  # calibrate, stand
    "bench.commands.serve_cmds",  # serve
)

for _name in COMMAND_MODULES:
    importlib.import_module(_name).register(app)


@functools.cache
def _command() -> typer.core.TyperGroup:
    """``app`` as the click command it runs, built once per process.

    Typer builds it again on every call of ``app(...)``, reading every command's signature and
    evaluating its type hints: about 80 ms for the bench's 40-odd commands, which a process that
    runs several commands (the service's tests, the bad-input suite) paid each time. The command
    holds no state of a run: click makes a new context for each.
    """
    command = typer.main.get_command(app)
    assert isinstance(command, typer.core.TyperGroup)
    return command


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point (``argv``: the arguments, default ``sys.argv[1:]``).

    Exit statuses: 0 done; 1 a comparison found differences (``params diff``, ``params generate
    --check``) or a simulated flight crashed; 2 bad input -- a usage error (unknown option, a
    value that does not parse) or a :class:`UserError` our code raised (a bad file, a number out
    of range, a payload no morphology can carry, a device that is not there), each printed as
    one line ``error: ...`` on stderr, never a traceback; 3 a safety trip (or a strict replay's
    divergence) stopped a stand sweep, its recording kept; 130 Ctrl-C.
    """
    try:
        # not standalone: click's own usage errors come back here, to be printed on one line
        args = with_bare_live(sys.argv[1:] if argv is None else argv)
        status = _command().main(args=args, prog_name="bench", standalone_mode=False)
    except UserError as exc:
        _fail(str(exc))
    except _ClickException as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":  # `bench stand`: the help was the answer
            sys.exit(getattr(exc, "exit_code", 2))
        ctx = getattr(exc, "ctx", None)
        where = f" (see `{ctx.command_path} --help`)" if ctx is not None else ""
        _fail(str(getattr(exc, "format_message", exc.__str__)()) + where, getattr(exc, "exit_code", 2))
    except typer.Abort:
        typer.echo("Aborted!", err=True)
        sys.exit(130)
    sys.exit(status if isinstance(status, int) else 0)


#: click's base of every usage error (click itself, or the copy typer vendors from 0.2x on)
_ClickException: type[Exception] = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")


def _fail(message: str, status: int = 2) -> NoReturn:
    """One line on stderr, ``error: <message>``, and exit with ``status``."""
    typer.echo(f"error: {' '.join(message.split())}", err=True)
    sys.exit(status)


if __name__ == "__main__":
    main()
