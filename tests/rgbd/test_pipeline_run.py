"""``run_pipeline``, the library side of ``deixis run``: frame selection and validation before any work."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from deixis.errors import DataFormatError, InputError
from deixis.perception.intrinsics import Intrinsics
from deixis.rgbd.run import Prefetch, frame_selected, run_pipeline
from deixis.rgbd.sources import RGBDFrame, RGBDSource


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


def _frames(n, fail_at=None):
    for i in range(n):
        if i == fail_at:
            raise DataFormatError(f"frame {i}: damaged")
        yield RGBDFrame(0.1 * i, np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2), np.uint16), f"{i:05d}")


def test_prefetch_yields_every_frame_in_order_with_its_read_time():
    with Prefetch(_frames(20)) as frames:
        got = list(frames)
    assert [f.name for f, _ in got] == [f"{i:05d}" for i in range(20)]
    assert all(s >= 0 for _, s in got)


def test_prefetch_raises_a_read_error_in_order():
    seen = []
    with Prefetch(_frames(5, fail_at=3)) as frames, pytest.raises(DataFormatError, match="frame 3: damaged"):
        for f, _ in frames:
            seen.append(f.name)
    assert seen == ["00000", "00001", "00002"]


def test_prefetch_poll_takes_a_frame_already_read_and_leaves_the_end_and_errors_in_order():
    gate = threading.Event()

    def gated(n, fail_at=None):
        for i, frame in enumerate(_frames(n, fail_at)):
            if i == 1:
                gate.wait(10)
            yield frame

    with Prefetch(gated(4, fail_at=3)) as frames:
        it = iter(frames)
        first, _ = next(it)
        assert first.name == "00000"
        assert frames.poll() is None  # frame 1 is not read yet: no waiting for it
        gate.set()
        deadline = time.monotonic() + 10
        polled = None
        while polled is None and time.monotonic() < deadline:
            polled = frames.poll()
            time.sleep(0.01)
        assert polled is not None and polled[0].name == "00001"
        assert next(it)[0].name == "00002"
        time.sleep(0.1)
        assert frames.poll() is None  # the read error is met by the iteration, after frame 2
        with pytest.raises(DataFormatError, match="frame 3: damaged"):
            next(it)
    with Prefetch(_frames(2)) as frames:
        time.sleep(0.1)
        assert [frames.poll()[0].name for _ in range(2)] == ["00000", "00001"]  # type: ignore[index]
        assert frames.poll() is None and list(frames) == []


def test_prefetch_stops_its_thread_when_the_consumer_stops():
    read = []

    def endless():
        i = 0
        while True:
            read.append(i)
            yield RGBDFrame(float(i), np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2), np.uint16), str(i))
            i += 1

    with pytest.raises(KeyboardInterrupt), Prefetch(endless(), depth=2) as frames:
        for f, _ in frames:
            if f.name == "3":
                raise KeyboardInterrupt
    n = len(read)
    time.sleep(0.2)
    assert len(read) == n <= 4 + 2 + 1  # the thread is gone: no frame read after the stop
    assert not any(t.name == "deixis-read" for t in threading.enumerate())


def _result(**kw):
    from deixis.rgbd.pipeline import FrameResult

    return FrameResult(0.0, "00000", None, None, None, **kw)


def test_the_ray_is_drawn_only_for_a_gesture_pointing_now():
    from deixis.geometry.rays import Ray
    from deixis.gesture.pipeline import GestureResolution
    from deixis.gesture.recognizer import PointingGesture
    from deixis.resolve.decide import Resolution
    from deixis.rgbd.annotate import annotate
    from deixis.skeleton.joints import Joint
    from deixis.skeleton.pose import Pose

    pose = Pose(
        {Joint("right_elbow"): np.array([0.0, 0.0, 1.0]), Joint("right_hand"): np.array([0.1, 0.0, 1.0])}
    )
    ray = Ray(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))

    def gesture(final):
        g = PointingGesture("0", "right", 1.0, 1.5, 2.0 if final else 1.5, pose, np.array([1.0]), final=final)
        return GestureResolution(g, Resolution("none", None, (), 1.0, ray=ray, arm="right"))

    k = Intrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)
    blank = np.zeros((480, 640, 3), np.uint8)
    cyan = (0, 220, 255)

    def has_ray(result):
        img = annotate(blank, result, k)
        return bool(np.any(np.all(img[200:280, 330:640] == cyan, axis=-1)))

    answer, final = gesture(False), gesture(True)
    assert has_ray(_result(gestures=(answer,)))  # fired at this frame
    assert has_ray(_result(held=(answer,)))  # its hold goes on
    assert not has_ray(_result(gestures=(final,)))  # final, after the hold: the arm is down
    assert not has_ray(_result(instant=answer.resolution))  # an every-frame decision
    assert not has_ray(_result())
