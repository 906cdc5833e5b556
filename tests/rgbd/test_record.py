"""Recording frames in the folder layout ``open_rgbd`` reads, and the fast PNG writer."""

from __future__ import annotations

import numpy as np
import pytest

from deixis.errors import InputError
from deixis.perception.cloud import read_color, read_depth
from deixis.perception.intrinsics import Intrinsics
from deixis.rgbd.record import record_folder, write_png
from deixis.rgbd.sources import RGBDFrame, open_rgbd

K = Intrinsics(100.0, 100.0, 16.0, 12.0, 32, 24)


def _frames(rng, n=3, metres=False):
    out = []
    for i in range(n):
        color = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
        depth = rng.integers(0, 5000, (24, 32), dtype=np.uint16)
        out.append(
            RGBDFrame(0.2 * i + 0.05, color, depth.astype(np.float32) / 1000 if metres else depth, f"{i:06d}")
        )
    return out


@pytest.mark.parametrize("metres", [False, True])
def test_a_recording_reads_back_as_the_frames_written(tmp_path, metres):
    frames = _frames(np.random.default_rng(0), metres=metres)
    with record_folder(tmp_path / "rec", K) as rec:
        for f in frames:
            rec.add(f)
        assert rec.n_frames == 3
        assert not (tmp_path / "rec").exists()  # staged until the end
    src = open_rgbd(tmp_path / "rec")
    assert src.intrinsics == K and src.notes == ()
    back = list(src.frames)
    assert [(f.name, f.time) for f in back] == [(f.name, f.time) for f in frames]
    for a, b in zip(back, frames, strict=True):
        assert np.array_equal(a.color, b.color)
        mm = b.depth if b.depth.dtype == np.uint16 else np.rint(b.depth * 1000).astype(np.uint16)
        assert np.array_equal(a.depth, mm)


def test_an_interrupted_recording_leaves_nothing(tmp_path):
    frames = _frames(np.random.default_rng(1))
    with pytest.raises(KeyboardInterrupt), record_folder(tmp_path / "rec", K) as rec:
        rec.add(frames[0])
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_write_png_is_lossless_and_refuses_other_arrays(tmp_path):
    rng = np.random.default_rng(2)
    rgb = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    depth = rng.integers(0, 65536, (5, 7), dtype=np.uint16)
    write_png(tmp_path / "c.png", rgb)
    write_png(tmp_path / "d.png", depth)
    assert np.array_equal(read_color(tmp_path / "c.png"), rgb)
    assert np.array_equal(read_depth(tmp_path / "d.png"), depth)
    with pytest.raises(InputError, match="expected RGB uint8"):
        write_png(tmp_path / "x.png", np.zeros((5, 7), np.float32))
