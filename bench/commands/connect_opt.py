"""The ``--connect`` option of the device commands: its help offers exactly what the command takes.

Each command names the schemes it accepts; :func:`connect_option` builds the option's help from
them (so ``bench stand tare --help`` does not offer ``replay://``, which it refuses) and
:func:`accept` refuses any other scheme with one line, before a device or a twin is opened.
"""

from __future__ import annotations

from typing import Any

import typer

from bench.devices.uri import ConnectionString, parse


def connect_help(examples: dict[str, str], schemes: tuple[str, ...]) -> str:
    """``examples[scheme]`` of each accepted scheme, joined: the option's help."""
    return ", ".join(examples[s] for s in schemes)


def connect_option(
    examples: dict[str, str], schemes: tuple[str, ...], default: str | None, envvar: str | None = None
) -> Any:
    """A ``--connect/-c`` option whose help lists the accepted schemes (``default`` None: required)."""
    return typer.Option(
        ... if default is None else default, "--connect", "-c", envvar=envvar, help=connect_help(examples, schemes)
    )


def accept(connect: str, schemes: tuple[str, ...]) -> ConnectionString:
    """The parsed connection string if its scheme is one of ``schemes`` (else one-line BadConnectionString)."""
    return parse(connect, allowed=schemes)
