"""The ``deixis`` command: a Typer app assembled from one module per command group.

Each module in :data:`COMMAND_MODULES` defines ``register(app)``; modules import their heavy
dependencies inside the command functions, so ``deixis --help`` stays fast. A :class:`DeixisError`
raised by the library becomes one line on stderr and exit code 1, never a traceback.
"""

from __future__ import annotations

import importlib
import sys

import typer

from deixis.errors import DeixisError

__all__ = ["COMMAND_MODULES", "app", "main"]

#: Command-group modules, in help order. A module not (yet) present is skipped.
COMMAND_MODULES = (
    "deixis.cli.resolve",
    "deixis.cli.gestures",
    "deixis.cli.run",
    "deixis.cli.segment",
    "deixis.cli.convert",
    "deixis.cli.fit",
    "deixis.cli.analyze",
    "deixis.cli.evaluate",
    "deixis.cli.separation",
    "deixis.cli.demo",
    "deixis.cli.presets",
    "deixis.cli.bench",
    "deixis.cli.ros",
)

app = typer.Typer(
    name="deixis",
    help="Which object is a person pointing at, and when is it ambiguous? (Cosgun et al. 2015, today.)",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _register_all() -> None:
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name == name:
                continue
            raise
        module.register(app)


_register_all()


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script: run the app, turning library errors into one line."""
    try:
        app(args=argv, standalone_mode=False)
    except DeixisError as err:
        typer.echo(f"deixis: error: {err}", err=True)
        sys.exit(1)
    except typer.Exit as err:
        sys.exit(err.exit_code)
    except typer.Abort:
        typer.echo("deixis: aborted", err=True)
        sys.exit(130)
    except KeyboardInterrupt:
        sys.exit(130)
    except Exception as err:
        # Usage errors (a missing option, a path that does not exist): Typer's click exceptions, which
        # recent Typer releases vendor under their own module, so recognise them by what they offer.
        show, code = getattr(err, "show", None), getattr(err, "exit_code", None)
        if callable(show) and isinstance(code, int):
            show()
            sys.exit(code)
        raise
