"""The camera path proven across processes (issue 11): ``deixis ros play-rgbd`` replaying the real RGB-D
frames, ``deixis ros run --camera`` and a checking subscriber as separate OS processes on the loopback,
every result checked against ``deixis run`` on the same frames
(:func:`deixis.bench.ros_graph.run_camera_graph`).

The first 40 frames of the sequence at the 5 frames a second its page assumes (docs/RGBD.md) hold two
gestures, answered at frames 8 and 35. A passing run takes some 30 s: ``deixis run`` on the frames, the
node's start-up and warm-up, 8 s of replay.
"""

from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds (the 'ros' extra) is not installed")
pytest.importorskip("mediapipe", reason="mediapipe is not installed")

import sys
from pathlib import Path

from deixis.bench.ros_graph import run_camera_graph

from strategies import SHARED

FRAMES = SHARED / "data" / "rgbd-pointing"
MODEL = SHARED / "models" / "pose_landmarker_full.task"

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(sys.platform == "win32", reason="SIGINT of child processes"),
    pytest.mark.skipif(
        not (FRAMES.is_dir() and MODEL.is_file()),
        reason="../shared/data/rgbd-pointing or ../shared/models/pose_landmarker_full.task not found",
    ),
]


def test_the_node_answers_the_real_camera_frames_as_deixis_run_does(domain: int, tmp_path: Path) -> None:
    # --camera-queue 8: a replay must see every frame, so a frame that comes while the pipeline is
    # busy (on a loaded machine) waits instead of replacing the one waiting (the live default).
    run = run_camera_graph(FRAMES, MODEL, tmp_path, max_frames=40, domain=domain, limit=120.0, queue=8)
    assert run.frames_played == 40
    stats = run.node_stats["stats"]
    # Every frame reached the pipeline.
    assert (stats["camera_pairs"], stats["camera_frames"], run.dropped) == (40, 40, 0), stats
    assert stats["camera_unpaired"] == stats["camera_errors"] == stats["bad_messages"] == 0
    # The two answers deixis run gives, at the same frames, with the same decisions and candidates.
    assert run.expected == 2
    assert (run.delivered, run.lost, run.different, run.extra) == (2, 0, [], [])
    assert run.max_distance_difference < 1e-6
    assert len(run.latencies_ms) == 2
    assert run.messages_checked >= 3 * 2 and run.cdr_mismatches == []
    assert run.exit_codes == {"node": 130, "play": 0}
    assert "Traceback" not in (tmp_path / "node.err").read_text()
