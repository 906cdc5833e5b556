"""The command-line interface: a thin Typer app, one module per command group (see :mod:`deixis.cli.app`)."""
