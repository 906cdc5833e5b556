"""Depth images to organized clouds; reading depth and colour PNGs."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from deixis.errors import DataFormatError, InputError
from deixis.perception.cloud import (
    cloud_from_depth,
    cloud_from_depth_numpy,
    read_color,
    read_depth,
    write_color,
    write_depth,
)
from deixis.perception.intrinsics import Intrinsics

K = Intrinsics(100.0, 110.0, 31.5, 23.5, 64, 48)


def _depth(rng: np.random.Generator) -> np.ndarray:
    d = rng.integers(300, 5000, size=(48, 64)).astype(np.uint16)
    d[rng.random((48, 64)) < 0.1] = 0
    return d


def test_matches_numpy_reference() -> None:
    d = _depth(np.random.default_rng(0))
    fast = cloud_from_depth(d, K)
    ref = cloud_from_depth_numpy(d, K)
    assert fast.shape == (48, 64, 3) and fast.dtype == np.float32
    np.testing.assert_array_equal(np.isnan(fast), np.isnan(ref))
    np.testing.assert_allclose(fast, ref, rtol=1e-6, equal_nan=True)


def test_known_pixel() -> None:
    d = np.zeros((48, 64), dtype=np.uint16)
    d[23, 40] = 2000  # 2 m, row 23 = cy - 0.5
    cloud = cloud_from_depth(d, K)
    np.testing.assert_allclose(cloud[23, 40], [2.0 * (40 - 31.5) / 100, 2.0 * (-0.5) / 110, 2.0], rtol=1e-6)
    assert np.isnan(cloud[0, 0]).all()


def test_float_metres_and_nan() -> None:
    d = np.full((48, 64), 1.5, dtype=np.float32)
    d[0, 0] = np.nan
    d[0, 1] = 0.0
    d[0, 2] = 20.0  # beyond max_depth
    cloud = cloud_from_depth(d, K)
    assert np.isnan(cloud[0, :3]).all()
    assert cloud[5, 5, 2] == pytest.approx(1.5)


def test_buffer_reuse_and_checks() -> None:
    d = _depth(np.random.default_rng(1))
    out = np.empty((48, 64, 3), dtype=np.float32)
    assert cloud_from_depth(d, K, out=out) is out
    with pytest.raises(InputError, match="intrinsics are for 64x48"):
        cloud_from_depth(np.zeros((10, 10), dtype=np.uint16), K)
    with pytest.raises(InputError, match="shape"):
        cloud_from_depth(np.zeros((48, 64, 3), dtype=np.uint16), K)
    with pytest.raises(InputError, match="dtype"):
        cloud_from_depth(np.zeros((48, 64), dtype=bool), K)
    with pytest.raises(InputError, match="out must be"):
        cloud_from_depth(d, K, out=np.empty((48, 64, 3)))


def test_png_round_trips(tmp_path: Path) -> None:
    d = _depth(np.random.default_rng(2))
    write_depth(tmp_path / "d.png", d)
    np.testing.assert_array_equal(read_depth(tmp_path / "d.png", shape=(48, 64)), d)
    c = np.random.default_rng(3).integers(0, 256, size=(48, 64, 3)).astype(np.uint8)
    write_color(tmp_path / "c.png", c)
    np.testing.assert_array_equal(read_color(tmp_path / "c.png"), c)


def test_bad_images(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="not found"):
        read_depth(tmp_path / "missing.png")
    (tmp_path / "junk.png").write_bytes(b"not a png")
    with pytest.raises(DataFormatError, match="not a PNG file"):
        read_depth(tmp_path / "junk.png")
    cv2.imwrite(str(tmp_path / "rgb.png"), np.zeros((4, 4, 3), dtype=np.uint8))
    with pytest.raises(DataFormatError, match="16-bit single-channel") as info:
        read_depth(tmp_path / "rgb.png")
    assert str(info.value).startswith(str(tmp_path / "rgb.png"))
    cv2.imwrite(str(tmp_path / "d16.png"), np.zeros((4, 4), dtype=np.uint16))
    with pytest.raises(DataFormatError, match="expected 64x48"):
        read_depth(tmp_path / "d16.png", shape=(48, 64))
    with pytest.raises(DataFormatError, match="8-bit colour"):
        read_color(tmp_path / "d16.png")
