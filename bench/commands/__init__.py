"""CLI command modules; each exposes ``register(app: typer.Typer)``. Keep them thin, and light at the
top: heavy imports go inside the command (the rule is at the top of :mod:`bench.cli`)."""
