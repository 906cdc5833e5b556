"""``deixis.rgbd.realsense`` through pyrealsense2's software device: the capture code a user runs, fed with
the real RGB-D frames (no camera is attached here). Skipped where pyrealsense2 cannot load."""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from deixis.errors import DeixisError
from deixis.perception.cloud import read_color, read_depth
from deixis.perception.intrinsics import Intrinsics, load_intrinsics

from strategies import SHARED

FRAMES = SHARED / "data" / "rgbd-pointing"
MODEL = SHARED / "models" / "pose_landmarker_full.task"


def _rs():
    from deixis.rgbd.realsense import load_pyrealsense2

    try:
        return load_pyrealsense2()
    except DeixisError as err:
        pytest.skip(f"pyrealsense2 cannot load here: {err}")


class SoftwareCamera:
    """A RealSense software device streaming ``frames`` (colour RGB, depth mm), one per request.

    ``demand(frames)`` wraps a source's frame iterator: each frame asked for is injected first, so no
    frame is dropped however slow the consumer.
    """

    def __init__(self, k: Intrinsics, frames: list[tuple[np.ndarray, np.ndarray]], period_ms: float) -> None:
        rs = _rs()
        self.rs, self.frames, self.period_ms = rs, frames, period_ms
        self.device = rs.software_device()
        self.depth_sensor = self.device.add_sensor("Depth")
        self.color_sensor = self.device.add_sensor("Color")
        intr = rs.intrinsics()
        intr.width, intr.height = k.width, k.height
        intr.fx, intr.fy, intr.ppx, intr.ppy = k.fx, k.fy, k.cx, k.cy
        intr.model, intr.coeffs = rs.distortion.none, [0.0] * 5

        def stream(kind, uid, bpp, fmt):
            s = rs.video_stream()
            s.type, s.index, s.uid, s.width, s.height, s.fps, s.bpp, s.fmt = (
                kind, 0, uid, k.width, k.height, 30, bpp, fmt
            )  # fmt: skip
            s.intrinsics = intr
            return s

        self.depth_profile = self.depth_sensor.add_video_stream(stream(rs.stream.depth, 0, 2, rs.format.z16))
        self.color_profile = self.color_sensor.add_video_stream(stream(rs.stream.color, 1, 3, rs.format.rgb8))
        self.depth_sensor.add_read_only_option(rs.option.depth_units, 0.001)
        self.device.register_info(rs.camera_info.name, "software camera")
        self.device.register_info(rs.camera_info.serial_number, "0000")
        ext = rs.extrinsics()
        ext.rotation, ext.translation = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], [0.0, 0.0, 0.0]
        self.depth_profile.register_extrinsics_to(self.color_profile, ext)
        self.device.create_matcher(rs.matchers.default)
        self.sent = 0
        self._lock = threading.Lock()

    def inject(self, i: int) -> None:
        rs = self.rs
        color, depth = self.frames[i]
        for sensor, profile, pixels, bpp in (
            (self.depth_sensor, self.depth_profile, depth, 2),
            (self.color_sensor, self.color_profile, color, 3),
        ):
            f = rs.software_video_frame()
            f.pixels = np.ascontiguousarray(pixels)
            f.bpp, f.stride = bpp, pixels.shape[1] * bpp
            f.timestamp, f.frame_number = i * self.period_ms, i
            f.domain = rs.timestamp_domain.hardware_clock
            f.profile = profile.as_video_stream_profile()
            if bpp == 2:
                f.depth_units = 0.001
            sensor.on_video_frame(f)

    def demand(self, frames: Iterator) -> Iterator:
        for i in range(len(self.frames)):
            self.inject(i)
            yield next(frames)


def _real(n: int) -> tuple[Intrinsics, list[tuple[np.ndarray, np.ndarray]]]:
    k = load_intrinsics(FRAMES / "cam_params_realsense.json")
    out = [
        (read_color(FRAMES / "color" / f"{i:05d}.png"), read_depth(FRAMES / "depth" / f"{i:05d}.png"))
        for i in range(n)
    ]
    return k, out


needs_frames = pytest.mark.skipif(not FRAMES.is_dir(), reason="../shared/data/rgbd-pointing not found")


@needs_frames
def test_camera_frames_are_the_injected_ones_with_the_devices_intrinsics():
    from deixis.rgbd.realsense import open_camera

    k, frames = _real(3)
    cam = SoftwareCamera(k, frames, period_ms=200.0)
    with open_camera(device=cam.device) as src:
        assert src.n_frames is None and src.sensor == "realsense"
        assert src.intrinsics.shape == (480, 640)
        assert np.allclose(
            [src.intrinsics.fx, src.intrinsics.fy, src.intrinsics.cx, src.intrinsics.cy],
            [k.fx, k.fy, k.cx, k.cy], atol=1e-3,
        )  # fmt: skip
        got = list(cam.demand(src.frames))
    assert [f.name for f in got] == ["000000", "000001", "000002"]
    assert np.allclose([f.time for f in got], [0.0, 0.2, 0.4])
    for f, (color, depth) in zip(got, frames, strict=True):
        assert f.color.dtype == np.uint8 and np.array_equal(f.color, color)
        assert f.depth.dtype == np.uint16
        # Aligned to a colour camera with the same intrinsics and no offset: the depth stays where it was.
        valid = (depth > 0) & (f.depth > 0)
        assert valid.mean() > 0.8
        assert np.median(np.abs(f.depth[valid].astype(int) - depth[valid])) <= 1


def test_a_camera_without_frames_times_out_with_one_clear_error():
    from deixis.errors import DataFormatError
    from deixis.rgbd.realsense import open_camera

    k = Intrinsics(500.0, 500.0, 16.0, 12.0, 32, 24)
    cam = SoftwareCamera(k, [], period_ms=33.0)
    with (
        open_camera(width=32, height=24, device=cam.device, timeout=0.3) as src,
        pytest.raises(DataFormatError, match=r"no frames for 0\.3 s"),
    ):
        next(src.frames)


def test_no_camera_is_one_clear_line(capsys):
    _rs()
    from deixis.cli.app import main

    if not MODEL.is_file():
        pytest.skip("../shared/models/pose_landmarker_full.task not found")
    with pytest.raises(SystemExit) as exc:
        main(["run", "--camera", "realsense", "--pose-model", str(MODEL)])
    err = capsys.readouterr().err
    assert exc.value.code == 1, err
    assert err.strip().splitlines()[-1].startswith("deixis: error: cannot start a RealSense camera")


def test_source_and_camera_together_are_refused(tmp_path, capsys):
    from deixis.cli.app import main

    with pytest.raises(SystemExit) as exc:
        main(["run", str(tmp_path), "--camera", "realsense", "--pose-model", str(tmp_path / "m.task")])
    assert exc.value.code == 1
    assert "either SOURCE" in capsys.readouterr().err


@needs_frames
@pytest.mark.skipif(not MODEL.is_file(), reason="../shared/models/pose_landmarker_full.task not found")
def test_live_run_records_a_folder_that_replays_to_the_same_results(tmp_path: Path):
    pytest.importorskip("mediapipe")
    from deixis.gesture.recognizer import GestureConfig
    from deixis.model import load_model
    from deixis.perception.segment import preset
    from deixis.rgbd.realsense import open_camera
    from deixis.rgbd.run import run_pipeline
    from deixis.rgbd.sources import open_rgbd

    k, frames = _real(16)
    cam = SoftwareCamera(k, frames, period_ms=200.0)
    model = load_model("NI-Elbow-Hand")
    options = {"gesture": GestureConfig(hold_time=0.3), "segment": preset("realsense"), "every_frame": True}
    live: list = []
    with open_camera(device=cam.device) as src:
        src = dataclasses.replace(src, frames=cam.demand(src.frames))
        summary = run_pipeline(src, model, MODEL, record=tmp_path / "rec", on_result=live.append, **options)
    assert summary.n_frames == 16
    rec = tmp_path / "rec"
    assert sorted(p.name for p in rec.iterdir()) == [
        ".deixis-output", "color", "depth", "intrinsics.json", "times.csv"
    ]  # fmt: skip
    assert not list(tmp_path.glob(".*"))
    replay_src = open_rgbd(rec)
    assert replay_src.notes == ()  # times.csv: no rate assumed
    replay: list = []
    run_pipeline(replay_src, model, MODEL, on_result=replay.append, **options)

    def digest(results):
        return [
            (r.name, round(r.time, 6), r.end_of_stream, [g.to_dict() for g in r.gestures],
             r.instant.to_dict() if r.instant is not None else None,
             [o.id for o in r.scene.objects] if r.scene is not None else None)
            for r in results
        ]  # fmt: skip

    assert digest(live) == digest(replay)
    assert any(g.arm == "right" and not g.final for r in live for g in r.gestures)
