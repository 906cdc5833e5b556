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


# -- hostile files (issue 8) --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("value", "match"),
    [
        ("NaN", "width must be a whole number of pixels"),
        ("1e400", "out of range"),
        ("1" + "0" * 400, "out of range"),
        ("1e300", "width must be a whole number of pixels in 1..100000"),
        ("0", "width must be a whole number"),
        ("true", "width must be an integer"),
        ("[640]", "width must be an integer"),
    ],
)
def test_width_that_is_no_size(tmp_path: Path, value: str, match: str) -> None:
    # Before: NaN and 1e400 widths raised ValueError and OverflowError from int().
    path = tmp_path / "k.json"
    path.write_text(f'{{"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": {value}, "height": 480}}')
    with pytest.raises(DataFormatError, match=match) as err:
        load_intrinsics(path)
    assert str(err.value).startswith(str(path))


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"intrinsic_matrix": [[1, 0], [0, 1, 0]], "width": 4, "height": 4}, "must hold 9 numbers"),
        ({"intrinsic_matrix": [500, 0, 0, 0, 500, 0, 1e300, 0, 1], "width": 4, "height": 4}, "within"),
        ({"fx": 1e-300, "fy": 1, "cx": 0, "cy": 0, "width": 4, "height": 4}, "focal lengths must be"),
        ({"fx": 1, "fy": 1, "cx": "0", "cy": 0, "width": 4, "height": 4}, "cx must be a number"),
    ],
)
def test_matrices_and_numbers_that_are_no_camera(data: dict, match: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(DataFormatError, match=match):
        Intrinsics.from_dict(data, source="k.json")


def test_deep_nesting_and_bom(tmp_path: Path) -> None:
    path = tmp_path / "k.json"
    path.write_text('{"fx": ' + "[" * 500 + "]" * 500 + "}")
    with pytest.raises(DataFormatError, match="nested deeper"):
        load_intrinsics(path)
    save_intrinsics(path, KINECT_V1)
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert load_intrinsics(path) == KINECT_V1


@given(
    st.floats(1.0, 5000.0),
    st.floats(1.0, 5000.0),
    st.floats(-1000.0, 5000.0),
    st.floats(-1000.0, 5000.0),
    st.integers(1, 8000),
    st.integers(1, 8000),
)
def test_save_load_round_trip(fx: float, fy: float, cx: float, cy: float, w: int, h: int) -> None:
    import tempfile

    k = Intrinsics(fx, fy, cx, cy, w, h)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "k.json"
        save_intrinsics(path, k)
        assert load_intrinsics(path) == k


def test_mutated_intrinsics_are_read_or_refused(tmp_path: Path) -> None:
    from hypothesis import settings

    from strategies import mutated, read_or_refuse

    save_intrinsics(tmp_path / "seed.json", KINECT_V1)
    seed = (tmp_path / "seed.json").read_bytes()

    @settings(max_examples=80, deadline=None)
    @given(data=mutated(seed, ('"width": NaN', '"fx": -1')))
    def check(data: bytes) -> None:
        (tmp_path / "k.json").write_bytes(data)
        read_or_refuse(load_intrinsics, tmp_path / "k.json")

    check()
