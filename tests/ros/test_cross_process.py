"""The node proven across processes (issue 11, B1): ``deixis ros play``, ``deixis ros run``, ``deixis ros
record`` and a checking subscriber as separate OS processes on the loopback (:mod:`deixis.bench.ros_graph`).

Waits are "until it happens" with generous limits; a passing run takes the recording's length plus the
processes' start-up.
"""

from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds (the 'ros' extra) is not installed")

import signal
import subprocess
import sys
import time
from pathlib import Path

from rosbags.highlevel import AnyReader

from deixis.bench.ros_graph import GraphRun, Scenario, run_graph

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL and SIGINT of child processes"),
]


def _clean(run: GraphRun, work: Path) -> None:
    """Every result delivered and as deixis resolve --skeleton says; bytes as rosbags writes them."""
    assert run.expected > 0
    assert (run.delivered, run.lost, run.different, run.extra) == (run.expected, 0, [], [])
    assert run.messages_checked == 4 * run.expected and run.cdr_mismatches == []
    assert run.bag_matches and run.bag_counts["/deixis/result"] == run.expected
    assert run.tf_sent == run.tf_taken == run.node_stats["stats"]["tf_messages"]  # nothing lost on the way
    assert run.node_stats["stats"]["overload_dropped"] == 0 and run.node_stats["stats"]["bad_messages"] == 0
    assert (run.exit_codes["node"], run.exit_codes["record"]) == (130, 130)  # stopped by Ctrl-C, not crashed
    assert "Traceback" not in (work / "node.err").read_text()


def test_a_player_killed_mid_recording_and_restarted(domain: int, tmp_path: Path) -> None:
    # --trigger final: the holds the dead player cut short become final from the node's own clock.
    scenario = Scenario("killed", 2, trigger="final", restart_after=6.0, duration=12.0)
    run = run_graph(scenario, tmp_path, domain=domain, limit=60.0)
    _clean(run, tmp_path)
    assert (run.exit_codes["play"], run.exit_codes["play2"]) == (-signal.SIGKILL, 0)
    assert run.frames_played == 12 * 30  # every frame once: the second player resumed after the last one


def test_a_recording_replayed_at_ten_times_its_rate(domain: int, tmp_path: Path) -> None:
    run = run_graph(Scenario("10x", 4, speed=10.0, duration=12.0), tmp_path, domain=domain, limit=60.0)
    _clean(run, tmp_path)
    assert run.frames_played == 12 * 30 and len(run.latencies_ms) == run.expected
    assert run.play_seconds < 12.0 / 2  # a burst: much faster than real time


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_record_keeps_the_bag_when_stopped_by_a_signal(
    tmp_path: Path, domain: int, sig: int, code: int
) -> None:
    out = tmp_path / "bag"
    proc = subprocess.Popen(
        [sys.executable, "-m", "deixis", "ros", "record", str(out), "--domain", str(domain)],
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()  # "recording ... into OUT": the bag is open
        assert line.startswith("recording /deixis/result"), line
        time.sleep(0.3)
        proc.send_signal(sig)
        err = proc.communicate(timeout=60)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == code, err
    assert f"{out}: 0 messages" in err and "Traceback" not in err
    with AnyReader([out]) as reader:
        assert [c.topic for c in reader.connections] == [
            "/deixis/result",
            "/deixis/target",
            "/deixis/markers",
            "/deixis/resolution",
            "/deixis/question",
        ]
