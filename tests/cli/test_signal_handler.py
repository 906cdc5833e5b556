"""The CLI's signal handler.

A signal raised where Python swallows the exception (a ``__del__``, a native library's callback, the
unraisable hook itself) is sent again, so the command stops instead of going on; a signal that comes
while the handlers go in stops the command at once; once the command has ended, a signal is only
recorded, and none sent again arrives late. Only the outermost ``main()`` on the main thread owns them.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from types import SimpleNamespace

import pytest

from deixis.cli import app as cli_app


@pytest.fixture
def running(monkeypatch) -> Iterator[list[int]]:
    """A command running, as :func:`deixis.cli.app.main` sets it up; yields the signals ``os.kill`` sent."""
    sent: list[int] = []
    monkeypatch.setattr(cli_app, "_received", [])
    monkeypatch.setattr(cli_app.os, "kill", lambda pid, signum: sent.append(signum))
    cli_app._state[0] = True
    yield sent
    cli_app._stop_raising()


def test_a_signal_in_python_code_raises(running):
    with pytest.raises(cli_app.Terminated):
        cli_app._on_signal(signal.SIGTERM, sys._getframe())
    with pytest.raises(KeyboardInterrupt) as caught:
        cli_app._on_signal(signal.SIGINT, sys._getframe())
    assert type(caught.value) is cli_app.Interrupted  # a subclass: see Interrupted's docstring
    assert cli_app._received == [signal.SIGTERM, signal.SIGINT] and running == []


def _wait_for(sent: list[int], timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while not sent and time.monotonic() < deadline:
        time.sleep(0.005)


def test_a_swallowed_signal_is_sent_again(running):
    cli_app._on_unraisable(SimpleNamespace(exc_value=cli_app.Terminated()))
    _wait_for(running)
    assert running == [signal.SIGTERM]


def test_other_unraisable_errors_go_to_the_previous_hook(running, monkeypatch):
    seen: list[object] = []
    monkeypatch.setattr(cli_app, "_previous_unraisablehook", seen.append)
    other = SimpleNamespace(exc_value=ValueError("in a __del__"))
    cli_app._on_unraisable(other)
    assert seen == [other] and running == []


def test_no_signal_is_sent_again_after_the_command_ended(running):
    cli_app._on_unraisable(SimpleNamespace(exc_value=cli_app.Interrupted()))
    (timer,) = cli_app._resend
    cli_app._stop_raising()  # before the 10 ms are up
    timer.join(5)
    time.sleep(0.05)
    assert running == [] and not timer.is_alive() and cli_app._resend == []
    cli_app._on_signal(signal.SIGTERM, sys._getframe())  # after the end: recorded, not raised
    assert cli_app._received == [signal.SIGTERM]


def test_a_timer_that_fires_after_the_end_sends_nothing(running):
    cli_app._send_soon(signal.SIGTERM)
    cli_app._state[0] = False  # the command ended, but the timer was not cancelled (yet)
    cli_app._resend[0].join(5)
    assert running == []


def test_a_signal_inside_the_unraisable_hook_is_sent_again(running, monkeypatch):
    # Python prints and drops an exception raised inside sys.unraisablehook (pytest's hook is Python).
    def previous(unraisable: object) -> None:
        cli_app._on_signal(signal.SIGTERM, sys._getframe())  # the signal lands in the previous hook

    monkeypatch.setattr(cli_app, "_previous_unraisablehook", previous)
    cli_app._on_unraisable(SimpleNamespace(exc_value=ValueError("in a __del__")))  # did not raise
    _wait_for(running)
    assert running == [signal.SIGTERM]


def test_a_signal_at_the_hooks_first_bytecode_is_sent_again(running):
    # The handler may run at the hook's first bytecode, before any statement of it ran: the frame
    # (the hook's own, as there) still says where it is.
    frame = SimpleNamespace(f_code=cli_app._on_unraisable.__code__, f_back=None)
    cli_app._on_signal(signal.SIGTERM, frame)  # type: ignore[arg-type]  # did not raise
    _wait_for(running)
    assert running == [signal.SIGTERM]


def test_main_puts_everything_back(monkeypatch):
    before = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM), sys.unraisablehook)
    with pytest.raises(SystemExit) as done:
        cli_app.main(["--version"])
    assert done.value.code == 0
    after = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM), sys.unraisablehook)
    assert after == before and cli_app._state == [False] and cli_app._resend == []


def test_main_in_a_worker_thread_leaves_the_command_alone(running):
    import threading

    cli_app._received.append(signal.SIGTERM)
    codes: list[object] = []

    def run() -> None:
        try:
            cli_app.main(["--version"])
        except SystemExit as exit:
            codes.append(exit.code)

    worker = threading.Thread(target=run)
    worker.start()
    worker.join(30)
    assert codes == [0]
    assert cli_app._state[0] is True and cli_app._received == [signal.SIGTERM]  # untouched


def test_main_in_a_worker_thread_with_no_command_running():
    import threading

    codes: list[object] = []

    def run() -> None:
        try:
            cli_app.main(["--version"])
        except SystemExit as exit:  # not "signal only works in main thread"
            codes.append(exit.code)

    worker = threading.Thread(target=run)
    worker.start()
    worker.join(30)
    assert codes == [0] and cli_app._state == [False]


# Commands that a test registers, run through ``python -m`` as a user's ``python -m deixis`` would be.
MODULE = """
import ctypes
import os
import signal
import sys
import time

from deixis.cli import app as cli


def _busy(seconds):
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        pass


@cli.app.command("exec-sigint")
def _exec_sigint() -> None:
    # Ctrl-C inside an exec() of a string, as when a dataclass or numba code is generated.
    exec("import os, signal\\nos.kill(os.getpid(), signal.SIGINT)\\nwhile True: pass")


class _SendsOnDelete:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        _busy(0.05)  # the handler runs here, inside __del__, where Python cannot raise


@cli.app.command("term-in-del")
def _term_in_del() -> None:
    _SendsOnDelete()
    _busy(3)
    print("finished")


@cli.app.command("term-in-callback")
def _term_in_callback() -> None:
    calls = []

    @ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int))
    def compare(a, b):  # called back from C's qsort, as LLVM calls llvmlite
        if not calls:
            os.kill(os.getpid(), signal.SIGTERM)
            _busy(0.05)
        calls.append(1)
        return a[0] - b[0]

    values = (ctypes.c_int * 2000)(*range(2000, 0, -1))
    ctypes.CDLL(None).qsort(values, len(values), ctypes.sizeof(ctypes.c_int), compare)
    _busy(3)
    print("finished")


@cli.app.command("ran")
def _ran() -> None:
    print("ran")


if sys.argv[1] == "ran":  # a SIGTERM while the handlers go in: the command must not run
    install = cli._install_signal_handlers

    def installing():
        previous = install()
        os.kill(os.getpid(), signal.SIGTERM)
        return previous

    cli._install_signal_handlers = installing


@cli.app.command("stop-window")
def _stop_window() -> None:
    # A swallowed SIGTERM, sent again in 10 ms; then a Ctrl-C just as the command's end is handled.
    cli._received.append(signal.SIGTERM)
    cli._send_soon(signal.SIGTERM)
    print("scheduled")
    stop = cli._stop_raising

    def stopping():
        os.kill(os.getpid(), signal.SIGINT)
        stop()

    cli._stop_raising = stopping


@cli.app.command("sleepy")
def _sleepy() -> None:
    os.kill(os.getpid(), signal.SIGTERM)
    _busy(3)
    print("finished")


@cli.app.command("nested")
def _nested() -> None:
    # A main() inside a command (as a tool embedding deixis might run one) owns no signals.
    try:
        cli.main(["--version"])
    except SystemExit:
        pass
    print("outer running", cli._state[0])
    cli.main(["sleepy"])


cli.main(sys.argv[1:])
"""


def _run_module(tmp_path, command: str) -> subprocess.CompletedProcess[str]:
    (tmp_path / "signal_cases.py").write_text(MODULE)
    return subprocess.run(
        [sys.executable, "-m", "signal_cases", command],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def test_ctrl_c_inside_exec_under_python_m_exits_130(tmp_path):
    """CPython kills a ``python -m`` process with SIGINT at exit when a plain ``KeyboardInterrupt`` left
    an ``exec`` of a string, even one caught afterwards: exit -2 instead of 130, as seen in CI."""
    done = _run_module(tmp_path, "exec-sigint")
    assert done.returncode == 130, (done.returncode, done.stderr[-2000:])
    assert done.stderr.strip().splitlines()[-1] == "deixis: interrupted"


@pytest.mark.parametrize("command", ["term-in-del", "term-in-callback"])
def test_a_signal_where_python_cannot_raise_still_stops_the_command(tmp_path, command):
    """Raised in a ``__del__`` or a ctypes callback, the exception is swallowed; the command used to run on
    to its end and exit 143 only then (the late SIGTERM of ``deixis bench`` on fresh clones)."""
    done = _run_module(tmp_path, command)
    assert done.returncode == 143, (done.returncode, done.stderr[-2000:])
    assert "finished" not in done.stdout, "the command ran on after the signal"
    assert done.stderr.strip().splitlines() == ["deixis: terminated"]


def test_a_signal_while_the_handlers_go_in_stops_the_command(tmp_path):
    done = _run_module(tmp_path, "ran")
    assert done.returncode == 143, (done.returncode, done.stderr[-2000:])
    assert done.stdout == "" and done.stderr.strip().splitlines() == ["deixis: terminated"]


def test_no_signal_arrives_after_the_end(tmp_path):
    """A Ctrl-C while the end is handled, with a SIGTERM on its way: exit 143, and no kill after."""
    done = _run_module(tmp_path, "stop-window")
    assert done.returncode == 143, (done.returncode, done.stderr[-2000:])
    assert done.stdout.strip() == "scheduled"
    assert done.stderr.strip().splitlines() == ["deixis: terminated"]


def test_a_main_inside_a_command_leaves_the_signals_to_the_outer_one(tmp_path):
    done = _run_module(tmp_path, "nested")
    assert done.returncode == 143, (done.returncode, done.stderr[-2000:])
    assert "outer running True" in done.stdout and "finished" not in done.stdout
    assert done.stderr.strip().splitlines() == ["deixis: terminated"]  # one line, not "interrupted" too
