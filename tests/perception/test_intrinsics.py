"""Intrinsics: both JSON forms, validation, projection round trips."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from deixis.errors import DataFormatError, InputError
from deixis.perception.intrinsics import KINECT_V1, Intrinsics, load_intrinsics, save_intrinsics


def test_simple_form_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "k.json"
    save_intrinsics(path, KINECT_V1)
    assert load_intrinsics(path) == KINECT_V1


def test_open3d_column_major(tmp_path: Path) -> None:
    path = tmp_path / "k.json"
    data = {"width": 640, "height": 480, "intrinsic_matrix": [617.25, 0, 0, 0, 617.5, 0, 317.4, 246.0, 1]}
    path.write_text(json.dumps(data))
    k = load_intrinsics(path)
    assert (k.fx, k.fy, k.cx, k.cy, k.width, k.height) == (617.25, 617.5, 317.4, 246.0, 640, 480)


def test_flat_row_major_is_recognised(tmp_path: Path) -> None:
    path = tmp_path / "k.json"
    path.write_text(
        json.dumps({"width": 64, "height": 48, "intrinsic_matrix": [50, 0, 31, 0, 51, 23, 0, 0, 1]})
    )
    k = load_intrinsics(path)
    assert (k.fx, k.fy, k.cx, k.cy) == (50, 51, 31, 23)


def test_nested_matrix_is_row_major() -> None:
    k = Intrinsics.from_dict(
        {"width": 64, "height": 48, "intrinsic_matrix": [[50, 0, 31], [0, 51, 23], [0, 0, 1]]}
    )
    assert (k.cx, k.cy) == (31, 23)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("{not json", "invalid JSON at line 1"),
        ("[1, 2]", "expected a JSON object"),
        ('{"fx": 1, "fy": 1}', "missing key"),
        ('{"fx": -1, "fy": 1, "cx": 0, "cy": 0, "width": 4, "height": 4}', "focal lengths must be positive"),
        ('{"fx": 1, "fy": 1, "cx": 0, "cy": 0, "width": 4.5, "height": 4}', "whole number of pixels"),
        ('{"fx": "a", "fy": 1, "cx": 0, "cy": 0, "width": 4, "height": 4}', "must be a number"),
        ('{"width": 4, "height": 4, "intrinsic_matrix": [1, 2]}', "9 numbers"),
        ('{"width": 4, "height": 4, "intrinsic_matrix": [1, 0, 0, 0, 1, 0, 0, 0, 2]}', "pinhole"),
        ('{"intrinsic_matrix": [1, 0, 0, 0, 1, 0, 0, 0, 1]}', "missing key 'width'"),
    ],
)
def test_malformed_files_name_the_file(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(DataFormatError, match=match) as info:
        load_intrinsics(path)
    assert str(info.value).startswith(str(path))


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="not found"):
        load_intrinsics(tmp_path / "nope.json")


def test_bad_pixels_shape() -> None:
    with pytest.raises(InputError, match=r"\(\.\.\., 2\)"):
        KINECT_V1.pixel_rays(np.zeros((3, 3)))


@given(
    st.floats(-300, 900, allow_nan=False),
    st.floats(-300, 700, allow_nan=False),
    st.floats(0.2, 8.0, allow_nan=False),
)
def test_project_inverts_pixel_rays(u: float, v: float, z: float) -> None:
    ray = KINECT_V1.pixel_rays([u, v])
    assert ray[2] == 1.0
    np.testing.assert_allclose(KINECT_V1.project(ray * z), [u, v], atol=1e-9)


def test_scaled_keeps_the_image_centre() -> None:
    half = KINECT_V1.scaled(0.5)
    assert (half.width, half.height) == (320, 240)
    assert half.cx == pytest.approx((KINECT_V1.cx + 0.5) * 0.5 - 0.5)
