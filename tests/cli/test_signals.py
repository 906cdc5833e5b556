"""Ctrl-C and SIGTERM in the middle of every long-running command: exit 130 / 143, one line, and neither
a temporary file nor a partial output left behind.

Each command runs as a real process (``python -m deixis``), and the signal is sent once it is busy: when
its staged output holds a first file, or when it has used a few seconds of CPU (its imports take less
than one). SIGINT is reset to its default in the child: a process started from a non-interactive shell's
background job inherits SIGINT ignored, and Python then never raises KeyboardInterrupt.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from data.synthetic_trials import constant_errors, make_dataset

from strategies import SHARED

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to see the command busy"),
]

SIGNALS = [(signal.SIGINT, 130, "deixis: interrupted"), (signal.SIGTERM, 143, "deixis: terminated")]
ATHCC = SHARED / "data" / "athcc"
FRAMES = SHARED / "data" / "rgbd-pointing"
POSE_MODEL = SHARED / "models" / "pose_landmarker_full.task"


@pytest.fixture(scope="module", autouse=True)
def _compiled_kernels() -> None:
    """``deixis warmup`` first, as ``make demo`` does: the signal comes while each command works, not while
    numba compiles its kernels for the first time.

    While numba compiles, a signal often lands where Python swallows exceptions (llvmlite's ``__del__``
    and its callbacks from LLVM); that case is tested on purpose in test_signal_handler.py.
    """
    done = subprocess.run(
        [sys.executable, "-m", "deixis", "warmup"], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-2000:]


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _staged_file(root: Path, suffix: str) -> Callable[[], bool]:
    """True once a staged (hidden, temporary) output folder under ``root`` holds a ``suffix`` file."""

    def ready() -> bool:
        return any(f.name.endswith(suffix) for d in root.glob(".*.tmp") if d.is_dir() for f in d.iterdir())

    return ready


def _interrupt(
    args: list[str], sig: int, work: Path, *, ready: Callable[[], bool] | None = None, cpu: float = 2.5
) -> subprocess.CompletedProcess[str]:
    """Run ``deixis ARGS`` in ``work``; send ``sig`` once ``ready()`` or after ``cpu`` seconds of CPU."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "deixis", *args],
        cwd=work,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    try:
        deadline = time.monotonic() + 300
        while proc.poll() is None and time.monotonic() < deadline:
            if (ready is not None and ready()) or _cpu_seconds(proc.pid) >= cpu:
                proc.send_signal(sig)
                break
            time.sleep(0.02)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _check(
    result: subprocess.CompletedProcess[str], code: int, line: str, work: Path, *outputs: Path
) -> None:
    assert result.returncode == code, (result.returncode, result.stderr[-2000:])
    assert result.stderr.strip().splitlines()[-1] == line and "Traceback" not in result.stderr
    assert not [p for p in work.rglob(".*") if p.name.endswith(".tmp")], "a temporary file was left"
    for output in outputs:
        assert not output.exists(), f"a partial output was left: {output}"


@pytest.mark.parametrize(("sig", "code", "line"), SIGNALS)
def test_separation(tmp_path, sig, code, line):
    out = tmp_path / "sep"
    result = _interrupt(["separation", "-o", str(out), "--gestures", "5"], sig, tmp_path)
    _check(result, code, line, tmp_path, out)


@pytest.mark.parametrize(("sig", "code", "line"), SIGNALS)
def test_demo(tmp_path, sig, code, line):
    # Enough gestures that the demo is still busy when the signal comes, even on a loaded machine.
    result = _interrupt(["demo", "--gestures", "20"], sig, tmp_path)  # into ./demo-output
    _check(result, code, line, tmp_path, tmp_path / "demo-output")


@pytest.mark.parametrize(("sig", "code", "line"), SIGNALS)
def test_bench(tmp_path, sig, code, line):
    result = _interrupt(["bench", "resolve", "--repeat", "2000", "--json"], sig, tmp_path)
    _check(result, code, line, tmp_path)
    assert result.stdout == ""  # no half report


@pytest.mark.parametrize(("sig", "code", "line"), SIGNALS)
def test_analyze(tmp_path, sig, code, line):
    from deixis.data.trials import write_trials

    dataset = write_trials(make_dataset(constant_errors(), n_subjects=6, reps=2), tmp_path / "ds")
    out = tmp_path / "report"
    result = _interrupt(
        ["analyze", str(dataset), "-o", str(out)], sig, tmp_path, ready=_staged_file(tmp_path, ".md")
    )
    _check(result, code, line, tmp_path, out)


@pytest.mark.parametrize(("sig", "code", "line"), SIGNALS)
def test_segment_sequence(tmp_path, sig, code, line):
    from deixis.perception.cloud import write_depth
    from deixis.perception.intrinsics import KINECT_V1, save_intrinsics
    from deixis.sim.render import render, robot_camera, tabletop_scene

    frame = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    write_depth(tmp_path / "one.png", frame.depth)
    save_intrinsics(tmp_path / "k.json", KINECT_V1)
    seq = tmp_path / "depth"
    seq.mkdir()
    for i in range(200):
        (seq / f"{i:05d}.png").symlink_to(tmp_path / "one.png")
    out, overlay = tmp_path / "scenes", tmp_path / "overlays"
    args = [
        "segment",
        "-d",
        str(seq),
        "-k",
        str(tmp_path / "k.json"),
        "-o",
        str(out),
        "--overlay",
        str(overlay),
    ]
    result = _interrupt(args, sig, tmp_path, ready=_staged_file(tmp_path, ".npz"))
    _check(result, code, line, tmp_path, out, overlay)


@pytest.mark.shared
@pytest.mark.skipif(not (ATHCC / "raw_data").is_dir(), reason=f"../shared/data/athcc not found: {ATHCC}")
@pytest.mark.parametrize(("sig", "code", "line"), SIGNALS)
def test_convert(tmp_path, sig, code, line):
    out = tmp_path / "athcc"
    result = _interrupt(["convert", "athcc", str(ATHCC), str(out), "--hold", "1"], sig, tmp_path, cpu=2.0)
    _check(result, code, line, tmp_path, out)


@pytest.mark.shared
@pytest.mark.skipif(
    not (FRAMES.is_dir() and POSE_MODEL.is_file()),
    reason="../shared/data/rgbd-pointing or ../shared/models/pose_landmarker_full.task not found",
)
@pytest.mark.parametrize(("sig", "code", "line"), SIGNALS)
def test_run(tmp_path, sig, code, line):
    pytest.importorskip("mediapipe")
    ann, rrd = tmp_path / "ann", tmp_path / "run.rrd"
    args = [
        "run",
        str(FRAMES),
        "--pose-model",
        str(POSE_MODEL),
        "--sensor",
        "realsense",
        "--annotate",
        str(ann),
    ]
    try:
        import rerun  # noqa: F401

        args += ["--rerun", str(rrd)]
    except ImportError:
        pass
    result = _interrupt(args, sig, tmp_path, ready=_staged_file(tmp_path, ".png"), cpu=30.0)
    _check(result, code, line, tmp_path, ann, rrd)
