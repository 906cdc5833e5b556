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

__all__ = [
    "COMMAND_MODULES",
    "DeixisCommand",
    "DeixisGroup",
    "Interrupted",
    "Terminated",
    "app",
    "main",
    "one_line",
]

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


class Interrupted(KeyboardInterrupt):
    """Raised in the main thread when the process receives SIGINT (Ctrl-C).

    It is a ``KeyboardInterrupt``, so code that cleans up on one cleans up on it too.

    Why not ``KeyboardInterrupt`` itself: CPython remembers a ``KeyboardInterrupt`` that leaves any
    ``exec``/``eval`` of a string (which dataclasses, namedtuples and numba's code generation all do) as
    "unhandled", and under ``python -m deixis`` it then kills the process with SIGINT at exit even though
    the command caught it and asked for 130 (seen in CI as exit -2). It compares the type exactly, so a
    subclass is never taken for an unhandled Ctrl-C.
    """


#: The signals received while a command ran (their exit codes win over whatever happened after).
_received: list[int] = []

#: Where Python swallows an exception (a ``__del__``, a weakref callback, a ctypes callback from native
#: code), it reports it to :data:`sys.unraisablehook` and goes on. A signal raised there would be lost: the
#: command ran on to its end and only then exited 143 (seen in CI, once numba was compiling: llvmlite
#: frees its objects in ``__del__`` and is called back from LLVM). So the hook sends that signal again a
#: moment later, when the main thread is back in code that can raise.
_resend_lock = threading.RLock()  # re-entrant: the handler may run while the main thread holds it
_resend: list[threading.Timer] = []

#: ``[running]``: a command runs, and a signal raises; otherwise it is only recorded (the exit code will
#: say it came), and none sent again may arrive (the default handlers are back by then, and SIGINT would
#: kill). A plain store into a list: a signal handler runs only between bytecodes that may call out,
#: never inside ``_state[0] = False``.
_state = [False]
_SIGNAL_OF = {Interrupted: signal.SIGINT, Terminated: signal.SIGTERM}


def _signal_exception(signum: int) -> BaseException:
    return Interrupted() if signum == signal.SIGINT else Terminated()


def _send_again(signum: int) -> None:
    with _resend_lock:
        _resend.clear()
        if _state[0]:
            os.kill(os.getpid(), signum)


def _send_soon(signum: int) -> None:
    """Send ``signum`` to this process 10 ms from now, unless one is on its way or the command ends."""
    with _resend_lock:
        if _resend:
            return
        timer = threading.Timer(0.01, _send_again, (signum,))
        timer.daemon = True
        timer.start()
        _resend.append(timer)


def _on_unraisable(unraisable: Any) -> None:
    signum = _SIGNAL_OF.get(type(unraisable.exc_value))
    if signum is not None and _state[0]:
        _send_soon(signum)
    else:
        _previous_unraisablehook(unraisable)


_previous_unraisablehook = sys.unraisablehook


def _in_hook(frame: FrameType | None) -> bool:
    """Whether ``frame`` runs inside :func:`_on_unraisable`, where an exception would be lost too.

    Asked of the interrupted frame, not of a flag: a handler may run at the hook's very first bytecode,
    and a flag would also be shared with hooks running in other threads.
    """
    hook = _on_unraisable.__code__
    while frame is not None:
        if frame.f_code is hook:
            return True
        frame = frame.f_back
    return False


def _on_signal(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    if not _state[0]:
        return
    if _in_hook(frame):
        _send_soon(signum)
        return
    raise _signal_exception(signum)


def _install_signal_handlers() -> dict[int, Any]:
    """Install the handlers (they only record until :func:`main` sets ``_state[0]``); the previous ones."""
    previous: dict[int, Any] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        current = signal.getsignal(sig)
        if sig == signal.SIGINT and current not in (signal.default_int_handler, signal.SIG_DFL):
            continue  # SIGINT ignored (a background job) or handled by an embedding program: leave it
        previous[sig] = signal.signal(sig, _on_signal)
    global _previous_unraisablehook
    if sys.unraisablehook is not _on_unraisable:
        _previous_unraisablehook = sys.unraisablehook
        sys.unraisablehook = _on_unraisable
    return previous


def _stop_raising() -> None:
    """The command has ended: from now on a signal is only recorded, and none sent again will arrive."""
    _state[0] = False
    with _resend_lock:
        for timer in _resend:
            timer.cancel()
        _resend.clear()


def _restore_signal_handlers(previous: dict[int, Any]) -> None:
    # signal.signal() runs the pending handlers first, so a signal already on its way meets ours (which
    # only records now), not the default one.
    for sig, handler in previous.items():
        signal.signal(sig, handler)
    if sys.unraisablehook is _on_unraisable:
        sys.unraisablehook = _previous_unraisablehook


def _signal_exit(received: list[int]) -> NoReturn:
    if received[0] == signal.SIGINT:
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
    # Only the outermost call on the main thread owns the signals: a main() run in a worker thread, or
    # from inside a command, neither installs handlers nor touches the running command's state.
    owner = threading.current_thread() is threading.main_thread() and not _state[0]
    received = _received if owner else []
    previous: dict[int, Any] = {}
    if owner:
        _received.clear()
        previous = _install_signal_handlers()
    try:
        try:
            if owner:
                _state[0] = True
                if _received:  # one came while the handlers went in
                    raise _signal_exception(_received[0])
            rv = app(args=argv, standalone_mode=False)
        finally:
            if owner:
                _state[0] = False  # first: no handler raises once this runs
                _stop_raising()
    except (typer.Abort, KeyboardInterrupt, Terminated) as err:
        if not owner and isinstance(err, (Interrupted, Terminated)):
            raise  # the outer command's signal: its main() reports it
        if not received:  # a KeyboardInterrupt raised by code, or Typer's Abort (end of input)
            _fail("interrupted", EXIT_INTERRUPTED)
        _signal_exit(received)
    except BaseException as err:
        if received:  # whatever a signal broke on its way out, the signal is the reason
            _signal_exit(received)
        _report(err)
        raise
    finally:
        if owner:  # the inner finally has stopped the raising and the timers
            _restore_signal_handlers(previous)
    if received:
        _signal_exit(received)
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
