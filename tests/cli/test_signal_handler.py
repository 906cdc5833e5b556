"""The CLI's signal handler: a signal that lands in a native library's callback is sent again instead of
raised there (where the exception would be swallowed and the command would go on); once the command has
ended, a signal is only recorded, and none sent again arrives late."""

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
    cli_app._running.set()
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
