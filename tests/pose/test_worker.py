"""MediaPipe in its worker process: the same results, and nothing left behind (process, shared memory)."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from deixis.errors import DataFormatError, InputError, WorkerError

from strategies import REPO, SHARED

FRAMES = SHARED / "data" / "rgbd-pointing"
MODEL = SHARED / "models" / "pose_landmarker_full.task"
SHM = Path("/dev/shm")

needs_model = pytest.mark.skipif(
    not (FRAMES.is_dir() and MODEL.is_file()),
    reason="../shared/data/rgbd-pointing or ../shared/models/pose_landmarker_full.task not found",
)
needs_shm = pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm to list shared memory in")


def _colors(n: int) -> list[np.ndarray]:
    from deixis.rgbd.sources import open_rgbd

    return [f.color for f in itertools.islice(open_rgbd(FRAMES, fps=5).frames, n)]


def _blocks(pid: int | None = None) -> set[str]:
    """The pose worker's shared-memory blocks now in /dev/shm (of the process ``pid``, default this one)."""
    from deixis.pose.worker import SHM_PREFIX

    return {p.name for p in SHM.glob(f"{SHM_PREFIX}{os.getpid() if pid is None else pid}_*")}


def _gone(pid: int, timeout: float = 10.0) -> bool:
    """Whether process ``pid`` has exited (and been reaped, or is a zombie) within ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            return True
        if state == "Z":
            return True
        time.sleep(0.05)
    return False


@needs_model
@needs_shm
def test_the_worker_gives_mediapipes_own_results_and_cleans_up():
    pytest.importorskip("mediapipe")
    from deixis.pose.mediapipe import MediaPipePose
    from deixis.pose.worker import PoseWorker

    colors = _colors(12)
    with MediaPipePose(MODEL, masks=True, video=True) as pose:
        expected = [pose.detect(c, timestamp_ms=200 * i) for i, c in enumerate(colors)]
    with PoseWorker(MODEL, shape=colors[0].shape[:2]) as worker:
        assert len(_blocks()) == 2 and worker.shm_names and _blocks() == set(worker.shm_names)
        pid = worker.pid
        got = []
        worker.submit(colors[0], 0)
        for i in range(len(colors)):
            if i + 1 < len(colors):
                worker.submit(colors[i + 1], 200 * (i + 1))  # one ahead: two slots in flight
                assert worker.in_flight == 2
            people, seconds = worker.result()
            assert seconds > 0
            got.append(people)
    assert [len(p) for p in got] == [len(p) for p in expected] and all(len(p) == 1 for p in got)
    for mine, theirs in zip(got, expected, strict=True):
        a, b = mine[0], theirs[0]
        assert np.array_equal(a.pixels, b.pixels) and np.array_equal(a.confidence, b.confidence)
        assert a.mask is not None and b.mask is not None and np.array_equal(a.mask, b.mask)
    assert _blocks() == set() and _gone(pid)
    worker.close()  # again: nothing to do


@needs_model
@needs_shm
def test_bad_input_is_one_clear_error_and_leaves_the_worker_usable():
    pytest.importorskip("mediapipe")
    from deixis.pose.worker import PoseWorker

    color = _colors(1)[0]
    with PoseWorker(MODEL, shape=(480, 640), slots=1) as worker:
        with pytest.raises(InputError, match=r"expected an RGB uint8 image of shape \(480, 640, 3\)"):
            worker.submit(color[:100], 0)
        with pytest.raises(InputError, match="no frame in flight"):
            worker.result()
        worker.submit(color, 0)
        with pytest.raises(InputError, match="all 1 pose slots are in flight"):
            worker.submit(color, 200)
        people, _ = worker.result()
        assert len(people) == 1
    assert _blocks() == set()


@needs_shm
def test_a_model_the_worker_cannot_load_is_its_error_and_leaves_nothing(tmp_path):
    pytest.importorskip("mediapipe")
    from deixis.pose.worker import PoseWorker

    with pytest.raises(DataFormatError, match="no such pose model file"):
        PoseWorker(tmp_path / "none.task", shape=(480, 640))
    bad = tmp_path / "bad.task"
    bad.write_bytes(b"not a model")
    worker = PoseWorker(bad, shape=(480, 640))
    pid = worker.pid
    with pytest.raises(DataFormatError, match="not a usable MediaPipe pose model"):
        worker.wait_ready()
    assert _blocks() == set() and _gone(pid)


@needs_model
@needs_shm
def test_a_killed_worker_is_a_worker_error_and_leaves_nothing():
    pytest.importorskip("mediapipe")
    from deixis.pose.worker import PoseWorker

    color = _colors(1)[0]
    worker = PoseWorker(MODEL, shape=(480, 640))
    worker.wait_ready()
    os.kill(worker.pid, signal.SIGKILL)
    assert _gone(worker.pid)
    with pytest.raises(WorkerError, match="killed by signal 9"):
        worker.submit(color, 0)
        worker.result()
    assert _blocks() == set()
    with pytest.raises(WorkerError, match="closed"):
        worker.result() if worker.in_flight else worker.submit(color, 200)


@needs_model
@needs_shm
def test_an_error_in_the_caller_closes_the_worker():
    pytest.importorskip("mediapipe")
    from deixis.pose.worker import PoseWorker

    color = _colors(1)[0]
    with pytest.raises(KeyboardInterrupt), PoseWorker(MODEL, shape=(480, 640)) as worker:
        pid = worker.pid
        worker.submit(color, 0)  # in flight when the caller gives up
        raise KeyboardInterrupt
    assert _blocks() == set() and _gone(pid)


_HOLDER = """
import sys, time
from deixis.pose.worker import PoseWorker
w = PoseWorker(sys.argv[1], shape=(480, 640))
w.wait_ready()
print(w.pid, flush=True)
time.sleep(60)
"""


@needs_model
@needs_shm
def test_a_parent_killed_outright_leaves_no_worker_and_no_shared_memory():
    pytest.importorskip("mediapipe")
    parent = subprocess.Popen(
        [sys.executable, "-c", _HOLDER, str(MODEL)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert parent.stdout is not None
        worker = int(parent.stdout.readline())
        assert len(_blocks(parent.pid)) == 2
        parent.kill()
        parent.wait(timeout=10)
        # The worker sees its pipe close and exits; the parent's resource tracker unlinks the blocks.
        assert _gone(worker)
        end = time.monotonic() + 10
        while _blocks(parent.pid) and time.monotonic() < end:
            time.sleep(0.05)
        assert _blocks(parent.pid) == set()
    finally:
        if parent.poll() is None:
            parent.kill()
        parent.communicate(timeout=10)


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        with_children = task / "children"
        if with_children.exists():
            found += [int(c) for c in with_children.read_text().split()]
    return found


@needs_model
@needs_shm
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_deixis_run_stopped_by_a_signal_stops_its_worker(tmp_path, sig, code):
    """``deixis run`` interrupted mid-sequence: exit code of the signal, no worker, no shared memory."""
    pytest.importorskip("mediapipe")
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    run = subprocess.Popen(
        [sys.executable, "-m", "deixis", "run", str(FRAMES), "--pose-model", str(MODEL), "--fps", "5",
         "--hold-time", "0.3", "--json", "--every-frame"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        # Started from a background job, the child would inherit SIGINT ignored and never see it.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    try:
        assert run.stdout is not None
        first = json.loads(run.stdout.readline())  # the first frame's result: the worker is running
        assert first["event"] == "frame"
        workers = _children(run.pid)
        assert workers and len(_blocks(run.pid)) == 2
        run.send_signal(sig)
        _, err = run.communicate(timeout=60)
        assert run.returncode == code, err
        assert all(_gone(w) for w in workers)
        assert _blocks(run.pid) == set()
    finally:
        if run.poll() is None:
            run.kill()
            run.communicate(timeout=10)
