"""The CLI's signal handler: a signal that lands in a native library's callback is delivered again
instead of raised there (where the exception would be swallowed and the command would go on)."""

from __future__ import annotations

import signal
import sys
import threading

import pytest

from deixis.cli import app as cli_app


def test_a_signal_in_python_code_raises(monkeypatch):
    monkeypatch.setattr(cli_app, "_received", [])
    with pytest.raises(cli_app.Terminated):
        cli_app._on_signal(signal.SIGTERM, sys._getframe())
    with pytest.raises(KeyboardInterrupt):
        cli_app._on_signal(signal.SIGINT, sys._getframe())
    assert cli_app._received == [signal.SIGTERM, signal.SIGINT]


def test_a_signal_in_an_llvmlite_callback_is_sent_again(monkeypatch):
    sent = threading.Event()
    calls = []

    def fake_kill(pid, signum):
        calls.append(signum)
        sent.set()

    monkeypatch.setattr(cli_app, "_received", [])
    monkeypatch.setattr(cli_app.os, "kill", fake_kill)
    namespace: dict[str, object] = {}
    # A frame whose code comes from llvmlite, as its ctypes callbacks' frames do.
    source = "def callback(handler):\n    return handler(sys._getframe())\n"
    exec(compile(source, "/x/llvmlite/ee.py", "exec"), {"sys": sys}, namespace)
    callback = namespace["callback"]
    assert callable(callback)
    assert callback(lambda frame: cli_app._on_signal(signal.SIGTERM, frame)) is None  # did not raise
    assert sent.wait(5)
    assert calls == [signal.SIGTERM] and cli_app._received == [signal.SIGTERM]
