"""``run_pipeline``, the library side of ``deixis run``: frame selection and validation before any work."""

from __future__ import annotations

from pathlib import Path

import pytest

from deixis.errors import InputError
from deixis.perception.intrinsics import Intrinsics
from deixis.rgbd.run import frame_selected, run_pipeline
from deixis.rgbd.sources import RGBDSource


@pytest.mark.parametrize(
    ("name", "wanted", "selected"),
    [
        ("00008", {"00008"}, True),
        ("00008", {"8"}, True),  # --annotate-frames 8 used to write nothing
        ("000008", {"8"}, True),  # a bag's frame names have six digits
        ("00008", {"08", "9"}, True),
        ("00018", {"8"}, False),
        ("00080", {"8"}, False),
        ("left_8", {"8"}, False),
        ("left_8", {"left_8"}, True),
        ("8", {"00008"}, True),
        ("00008", {"٨"}, False),  # not an ASCII digit: no number
    ],
)
def test_frame_selected_by_name_or_number(name, wanted, selected):
    assert frame_selected(name, wanted) is selected


def _source() -> RGBDSource:
    def frames():  # never iterated: everything is refused first
        raise AssertionError("frames were read before the options were checked")
        yield

    return RGBDSource(Intrinsics(500.0, 500.0, 320.0, 240.0, 640, 480), frames(), 0, "nothing")


@pytest.mark.parametrize("scale", [10.0, 0.0, float("nan"), 0.01])
def test_a_bad_scale_is_refused_before_anything_is_created(tmp_path: Path, scale: float) -> None:
    with pytest.raises(InputError, match="annotate scale"):
        run_pipeline(_source(), None, tmp_path / "none.task", annotate=tmp_path / "ann", annotate_scale=scale)  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


def test_empty_frame_names_are_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="annotate frames"):
        run_pipeline(
            _source(), None, tmp_path / "none.task", annotate=tmp_path / "ann", annotate_frames=[" "]
        )  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []
