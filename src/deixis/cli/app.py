"""The ``deixis`` command: a Typer app assembled from one module per command group.

Each module in :data:`COMMAND_MODULES` defines ``register(app)`` (a missing one fails loudly); modules
import their heavy dependencies inside the command functions, so ``deixis --help`` stays fast. A
:class:`DeixisError` raised by the library becomes one line on stderr and exit code 1, never a traceback.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import threading
from types import FrameType
from typing import Annotated, Any, NoReturn

import typer
from rich.markup import escape
from typer.core import TyperCommand, TyperGroup

from deixis.errors import DeixisError

__all__ = ["COMMAND_MODULES", "DeixisCommand", "DeixisGroup", "Terminated", "app", "main", "one_line"]

#: Command-group modules, in help order. Each must exist: a missing one is a broken install.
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
    "deixis.cli.warmup",
    "deixis.cli.ros",
)


def _literal_help(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Escape the command's own help texts (rich markup) so they print as written."""
    for key in ("help", "short_help", "epilog"):
        if kwargs.get(key):
            kwargs[key] = escape(kwargs[key])
    for param in kwargs.get("params") or ():
        if getattr(param, "help", None):
            param.help = escape(param.help)
    return kwargs


def _untyped_flags(params: list[Any]) -> list[Any]:
    for param in params:
        if getattr(param, "is_flag", False) and param.metavar is None:
            param.metavar = ""
    return params


class DeixisCommand(TyperCommand):
    """A Typer command whose rich help prints flags without a type and help texts literally.

    Typer's rich help puts ``<bool>`` beside every flag (``--json``, ``--help``) and reads help texts as
    rich markup, so ``{joint: [x, y, z]}`` lost its ``[x, y, z]``. No deixis help text is markup.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **_literal_help(kwargs))

    def get_params(self, ctx: Any) -> list[Any]:
        """Typer's parameters, flags given an empty metavar so that no type prints beside them."""
        return _untyped_flags(super().get_params(ctx))


class DeixisGroup(TyperGroup):
    """:class:`DeixisCommand`'s help conventions for a command group."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **_literal_help(kwargs))

    def get_params(self, ctx: Any) -> list[Any]:
        """Typer's parameters, flags given an empty metavar so that no type prints beside them."""
        return _untyped_flags(super().get_params(ctx))


app = typer.Typer(
    name="deixis",
    cls=DeixisGroup,
    help="Which object is a person pointing at, and when is it ambiguous? (Cosgun et al. 2015, today.)",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _adopt(typer_app: typer.Typer) -> None:
    """Build every command and group of ``typer_app`` with :class:`DeixisCommand` / :class:`DeixisGroup`.

    Command modules register with the plain ``@app.command``; the help conventions are the app's.
    """
    for command in typer_app.registered_commands:
        if command.cls is None or command.cls is TyperCommand:
            command.cls = DeixisCommand
    for group in typer_app.registered_groups:
        if not isinstance(group.cls, type):  # unset (Typer's default placeholder)
            group.cls = DeixisGroup
        if group.typer_instance is not None:
            _adopt(group.typer_instance)


def _register_all() -> None:
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(app)
    _adopt(app)


def _print_version(value: bool) -> None:
    if value:
        from deixis import __version__

        typer.echo(f"deixis {__version__}")
        raise typer.Exit


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option("--version", help="Print the version and exit.", is_eager=True, callback=_print_version),
    ] = False,
) -> None:
    """Which object a person is pointing at, and when it is ambiguous (Cosgun et al. 2015, today)."""


_register_all()


class Terminated(BaseException):
    """Raised in the main thread when the process receives SIGTERM.

    It unwinds the stack, so ``with`` blocks and ``finally`` clauses run (temporary files are removed) before
    the process exits with 143.
    """


#: The signals received while a command ran (their exit codes win over whatever happened after).
_received: list[int] = []

#: Code that native libraries call back into (ctypes callbacks): an exception raised there is printed
#: as "ignored" and swallowed, so a signal arriving in it is delivered again a moment later instead. An
#: interrupted numba compilation showed it: llvmlite's object-cache callback swallowed the exception,
#: and the command went on (to exit 0, or to fail on the half-compiled kernel).
_CALLBACK_CODE = ("/llvmlite/",)


def _on_signal(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    where = frame
    while where is not None:
        if any(part in where.f_code.co_filename for part in _CALLBACK_CODE):
            timer = threading.Timer(0.01, os.kill, (os.getpid(), signum))
            timer.daemon = True
            timer.start()
            return
        where = where.f_back
    raise KeyboardInterrupt if signum == signal.SIGINT else Terminated


def _install_signal_handlers() -> dict[int, Any]:
    if threading.current_thread() is not threading.main_thread():
        return {}
    previous: dict[int, Any] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        current = signal.getsignal(sig)
        if sig == signal.SIGINT and current not in (signal.default_int_handler, signal.SIG_DFL):
            continue  # SIGINT ignored (a background job) or handled by an embedding program: leave it
        previous[sig] = signal.signal(sig, _on_signal)
    return previous


def _signal_exit() -> NoReturn:
    if _received[0] == signal.SIGINT:
        _fail("interrupted", EXIT_INTERRUPTED)
    _fail("terminated", EXIT_TERMINATED)


#: Exit codes: 0 success, 1 an error in the input or the data, 2 a usage error (an unknown option, a
#: missing argument), 130 interrupted (SIGINT, Ctrl-C), 143 terminated (SIGTERM).
EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143

_MAX_MESSAGE = 600


def one_line(text: str) -> str:
    """``text`` as one line: whitespace runs (newlines included) collapsed, cut to a readable length."""
    flat = " ".join(str(text).split())
    return flat if len(flat) <= _MAX_MESSAGE else flat[: _MAX_MESSAGE - 1] + "…"


def _fail(message: str, code: int) -> NoReturn:
    sys.stdout.flush()
    typer.echo(f"deixis: {message}", err=True)
    sys.exit(code)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script: run the app; every failure ends in one line and an exit code.

    A :class:`DeixisError` exits 1, a usage error 2 (``deixis: error: ... (see 'deixis CMD --help')``),
    Ctrl-C 130 and SIGTERM 143, after the temporary files of any output being written are removed.
    """
    _received.clear()
    previous = _install_signal_handlers()
    try:
        rv = app(args=argv, standalone_mode=False)
    except (typer.Abort, KeyboardInterrupt, Terminated):
        if not _received:  # a KeyboardInterrupt raised by code, or Typer's Abort (end of input)
            _fail("interrupted", EXIT_INTERRUPTED)
        _signal_exit()
    except BaseException as err:
        if _received:  # whatever a signal broke on its way out, the signal is the reason
            _signal_exit()
        _report(err)
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if _received:
        _signal_exit()
    # Typer returns the code of a KeyboardInterrupt it caught itself (130) instead of raising it.
    if rv == EXIT_INTERRUPTED:
        _fail("interrupted", EXIT_INTERRUPTED)
    sys.exit(rv if isinstance(rv, int) else EXIT_OK)


def _report(err: BaseException) -> None:
    """Exit with one line for the errors a user can cause; return for the others (bugs: a traceback)."""
    if isinstance(err, DeixisError):
        _fail(f"error: {one_line(str(err))}", EXIT_ERROR)
    if isinstance(err, typer.Exit):
        sys.exit(err.exit_code)
    # Usage errors (a missing option, a path that does not exist): Typer's click exceptions, which recent
    # Typer releases vendor under their own module, so recognise them by what they offer.
    format_message, code = getattr(err, "format_message", None), getattr(err, "exit_code", None)
    if isinstance(err, Exception) and callable(format_message) and isinstance(code, int):
        ctx = getattr(err, "ctx", None)
        where = getattr(ctx, "command_path", None)
        hint = f" (see '{where} --help')" if where else ""
        _fail(f"error: {one_line(format_message())}{hint}", code)
