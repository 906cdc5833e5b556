"""``deixis segment`` on a rendered frame; bad inputs give one-line errors naming the file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from deixis.cli.app import app, main
from deixis.outputs import MARKER
from deixis.perception.cloud import write_color, write_depth
from deixis.perception.intrinsics import KINECT_V1, save_intrinsics
from deixis.perception.objects import Scene
from deixis.sim.render import render, robot_camera, tabletop_scene


@pytest.fixture(scope="module")
def frame_files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    d = tmp_path_factory.mktemp("frame")
    frame = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    write_depth(d / "depth.png", frame.depth)
    write_color(d / "color.png", frame.color)
    save_intrinsics(d / "k.json", KINECT_V1)
    return d / "depth.png", d / "color.png", d / "k.json"


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(args)
    out = capsys.readouterr()
    return int(exc.value.code or 0), out.out, out.err


def test_segment_json_and_files(tmp_path: Path, frame_files: tuple[Path, Path, Path]) -> None:
    depth, color, k = frame_files
    out = tmp_path / "scene.npz"
    args = ["segment", "-d", str(depth), "-k", str(k), "-c", str(color), "-o", str(out)]
    result = CliRunner().invoke(app, [*args, "--overlay", str(tmp_path / "o.png"), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["n_objects"] == 2 and data["plane"] is not None
    assert (tmp_path / "o.png").stat().st_size > 0
    scene = Scene.load(out)
    assert len(scene) == 2 and scene.colors is not None


def test_segment_table_output(tmp_path: Path, frame_files: tuple[Path, Path, Path]) -> None:
    depth, _, k = frame_files
    args = ["segment", "-d", str(depth), "-k", str(k), "-o", str(tmp_path / "s.npz"), "--min-points", "50"]
    result = CliRunner().invoke(
        app, [*args, "--plane-threshold", "0.02", "--overlay", str(tmp_path / "o.png")]
    )
    assert result.exit_code == 0, result.output
    assert "obj0" in result.stdout and "obj1" in result.stdout and "plane:" in result.stdout


def test_bad_inputs(
    tmp_path: Path, frame_files: tuple[Path, Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    depth, color, k = frame_files
    out = str(tmp_path / "s.npz")
    code, _, err = _run(["segment", "-d", str(tmp_path / "none.png"), "-k", str(k), "-o", out], capsys)
    assert code == 1 and "none.png" in err and "not found" in err and len(err.strip().splitlines()) == 1
    code, _, err = _run(["segment", "-d", str(color), "-k", str(k), "-o", out], capsys)
    assert code == 1 and "16-bit single-channel" in err and str(color) in err
    bad_k = tmp_path / "k.json"
    bad_k.write_text("{oops")
    code, _, err = _run(["segment", "-d", str(depth), "-k", str(bad_k), "-o", out], capsys)
    assert code == 1 and "invalid JSON" in err and str(bad_k) in err
    zeros = tmp_path / "zeros.png"
    write_depth(zeros, np.zeros((480, 640), np.uint16))
    code, _, err = _run(["segment", "-d", str(zeros), "-k", str(k), "-o", out], capsys)
    assert code == 1 and "no valid depth readings" in err and str(zeros) in err
    junk = tmp_path / "junk.png"
    write_depth(junk, np.random.default_rng(0).integers(500, 4000, size=(480, 640)).astype(np.uint16))
    code, _, err = _run(["segment", "-d", str(junk), "-k", str(k), "-o", out], capsys)
    assert code == 1 and "no plane found" in err and str(junk) in err
    small = tmp_path / "small.png"
    write_depth(small, np.ones((10, 10), np.uint16))
    code, _, err = _run(["segment", "-d", str(small), "-k", str(k), "-o", out], capsys)
    assert code == 1 and "expected 640x480" in err
    code, _, err = _run(["segment", "-d", str(depth), "-k", str(k), "-o", out, "--preset", "lidar"], capsys)
    assert code == 1 and "unknown segmentation preset" in err


def test_segment_sequence_directory(tmp_path: Path, frame_files: tuple[Path, Path, Path]) -> None:
    depth, color, k = frame_files
    seq = tmp_path / "depth"
    seq.mkdir()
    cols = tmp_path / "color"
    cols.mkdir()
    for i in range(3):
        (seq / f"{i:05d}.png").write_bytes(depth.read_bytes())
        (cols / f"{i:05d}.png").write_bytes(color.read_bytes())
    out = tmp_path / "scenes"
    args = ["segment", "-d", str(seq), "-k", str(k), "-c", str(cols), "-o", str(out)]
    result = CliRunner().invoke(app, [*args, "--overlay", str(tmp_path / "ov"), "--overlay-scale", "0.5"])
    assert result.exit_code == 0, result.output
    assert "3 frames; 2 object(s): 3 frame(s)" in result.stdout
    assert "tracked" in result.stdout and "RANSAC" in result.stdout
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "00000.npz", "00001.npz", "00002.npz"]
    import cv2

    assert cv2.imread(str(tmp_path / "ov" / "00001.png")).shape == (240, 320, 3)
    lines = CliRunner().invoke(app, [*args, "--json"]).stdout.strip().splitlines()
    assert [json.loads(line)["n_objects"] for line in lines] == [2, 2, 2]


def test_one_frame_takes_the_numpy_kernels_and_finds_the_same_scene(
    tmp_path: Path, frame_files: tuple[Path, Path, Path]
) -> None:
    """One PNG: numpy's kernels (numba never starts, so the command answers at once), numba's scene."""
    import subprocess
    import sys

    depth, _, k = frame_files
    script = (
        "import sys\n"
        "from deixis.cli.app import main\n"
        "try:\n"
        f"    main(['segment', '-d', {str(depth)!r}, '-k', {str(k)!r}, '-o', {str(tmp_path / 'a.npz')!r}])\n"
        "except SystemExit as exit:\n"
        "    assert not exit.code, exit.code\n"
        "assert 'numba' not in sys.modules, 'numba was imported'\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    args = ["segment", "-d", str(depth), "-k", str(k), "-o", str(tmp_path / "b.npz"), "--backend", "numba"]
    assert CliRunner().invoke(app, args).exit_code == 0
    a, b = Scene.load(tmp_path / "a.npz"), Scene.load(tmp_path / "b.npz")
    assert a.pixels is not None and b.pixels is not None
    assert np.array_equal(a.pixels, b.pixels) and np.array_equal(a.offsets, b.offsets)
    result = CliRunner().invoke(app, [*args[:-1], "cuda"])
    assert result.exit_code == 2 and "expected auto, numpy or numba" in result.output
