"""The node's camera input: Image and CameraInfo CDR against rosbags', every field checked, the pairing."""

from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds (the 'ros' extra) is not installed")

import math
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

from deixis.perception.intrinsics import Intrinsics
from deixis.ros.camera import (
    ApproximateSync,
    CameraConfig,
    CameraError,
    decode_camera_info,
    decode_image,
    decode_point_cloud,
    encode_camera_info,
    encode_image,
    encode_point_cloud,
    frame_from_cloud,
    frame_from_pair,
    intrinsics_from_info,
    same_camera,
)
from deixis.ros.cdr import CdrError

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
K = Intrinsics(617.25, 617.55, 317.39, 245.98, 8, 6)
STAMP = 1_700_000_000_123_456_789
FRAME = "camera_color_optical_frame"


def _header(stamp: int = STAMP, frame: str = FRAME) -> Any:
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id=frame
    )


def _rosbags_image(pixels: np.ndarray, encoding: str, *, step: int | None = None, **kw: Any) -> bytes:
    h, w = pixels.shape[:2]
    data = np.frombuffer(np.ascontiguousarray(pixels).tobytes(), dtype=np.uint8)
    msg = T["sensor_msgs/msg/Image"](
        header=_header(**kw),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=0,
        step=step if step is not None else pixels.nbytes // h,
        data=data,
    )
    return bytes(STORE.serialize_cdr(msg, "sensor_msgs/msg/Image"))


def _rosbags_info(k: list[float], width: int = 8, height: int = 6) -> bytes:
    msg = T["sensor_msgs/msg/CameraInfo"](
        header=_header(),
        height=height,
        width=width,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=np.array(k, dtype=np.float64),
        r=np.eye(3).ravel(),
        p=np.array([k[0], 0, k[2], 0, 0, k[4], k[5], 0, 0, 0, 1, 0], dtype=np.float64),
        binning_x=0,
        binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )
    return bytes(STORE.serialize_cdr(msg, "sensor_msgs/msg/CameraInfo"))


RNG = np.random.default_rng(0)
RGB = RNG.integers(0, 256, (6, 8, 3), dtype=np.uint8)
DEPTH_MM = RNG.integers(300, 4000, (6, 8), dtype=np.uint16)


@pytest.mark.parametrize(
    ("pixels", "encoding"),
    [(RGB, "rgb8"), (DEPTH_MM, "16UC1"), (DEPTH_MM.astype(np.float32) / 1000, "32FC1")],
)
def test_images_are_the_cdr_rosbags_writes_and_read_back(pixels: np.ndarray, encoding: str) -> None:
    ours = encode_image(STAMP, FRAME, encoding, pixels)
    assert ours == _rosbags_image(pixels, encoding)
    msg = decode_image(ours)
    assert (msg.stamp_ns, msg.frame_id, msg.height, msg.width, msg.encoding) == (STAMP, FRAME, 6, 8, encoding)
    other = DEPTH_MM if pixels.ndim == 3 else RGB
    depth = msg if pixels.ndim == 2 else decode_image(encode_image(STAMP, FRAME, "16UC1", other))
    color = msg if pixels.ndim == 3 else decode_image(encode_image(STAMP, FRAME, "rgb8", other))
    frame = frame_from_pair(color, depth, K, t0_ns=STAMP - 2_000_000_000)
    assert frame.time == pytest.approx(2.0) and frame.name == str(STAMP)
    np.testing.assert_array_equal(frame.color if pixels.ndim == 3 else frame.depth, pixels)


def test_bgr_and_padded_rows_are_read_as_rgb() -> None:
    bgr = RGB[:, :, ::-1]
    padded = np.zeros((6, 8 * 3 + 8), dtype=np.uint8)
    padded[:, :24] = np.ascontiguousarray(bgr).reshape(6, 24)
    cdr = _rosbags_image(padded, "bgr8", step=32)
    msg = decode_image(cdr)
    # the message says 8 pixels wide; the rosbags helper wrote the padded array's width: fix it up
    msg = type(msg)(msg.stamp_ns, msg.frame_id, 6, 8, "bgr8", False, 32, msg.data)
    depth = decode_image(encode_image(STAMP, FRAME, "16UC1", DEPTH_MM))
    np.testing.assert_array_equal(frame_from_pair(msg, depth, K).color, RGB)


def test_camera_info_is_the_cdr_rosbags_writes_and_gives_the_intrinsics() -> None:
    ours = encode_camera_info(STAMP, FRAME, K)
    assert ours == _rosbags_info([K.fx, 0, K.cx, 0, K.fy, K.cy, 0, 0, 1])
    info = decode_camera_info(ours)
    assert (info.stamp_ns, info.frame_id, info.width, info.height, info.d) == (STAMP, FRAME, 8, 6, (0.0,) * 5)
    assert intrinsics_from_info(info) == K


@pytest.mark.parametrize(
    ("k", "size", "match"),
    [
        ([math.nan, 0, 3, 0, 600, 2, 0, 0, 1], (8, 6), "9 finite numbers"),
        ([600, 0, 3, 0, math.inf, 2, 0, 0, 1], (8, 6), "9 finite numbers"),
        ([0, 0, 3, 0, 600, 2, 0, 0, 1], (8, 6), "focal lengths"),
        ([600, 5, 3, 0, 600, 2, 0, 0, 1], (8, 6), "pinhole"),
        ([600, 0, 3, 0, 600, 2, 0, 0, 1], (0, 6), "not an image"),
        ([600, 0, 3, 0, 600, 2, 0, 0, 1], (4_000_000_000, 6), "not an image"),
    ],
)
def test_bad_camera_info_is_one_clear_error(k: list[float], size: tuple[int, int], match: str) -> None:
    with pytest.raises(CameraError, match=match):
        intrinsics_from_info(decode_camera_info(_rosbags_info(k, *size)))


def _image(pixels: np.ndarray, encoding: str, **kw: Any) -> Any:
    return decode_image(_rosbags_image(pixels, encoding, **kw))


@pytest.mark.parametrize(
    ("color", "depth", "match"),
    [
        (lambda: _image(RGB, "yuv422"), lambda: _image(DEPTH_MM, "16UC1"), "encoding 'yuv422'"),
        (lambda: _image(DEPTH_MM, "16UC1"), lambda: _image(DEPTH_MM, "16UC1"), "colour image: encoding"),
        (lambda: _image(RGB, "rgb8"), lambda: _image(RGB, "rgb8"), "depth image: encoding"),
        (lambda: _image(RGB, "rgb8", step=10), lambda: _image(DEPTH_MM, "16UC1"), "shorter than a row"),
        (
            lambda: _image(RGB, "rgb8", step=40),
            lambda: _image(DEPTH_MM, "16UC1"),
            "shorter than height x step",
        ),
        (lambda: _image(RGB[:3], "rgb8"), lambda: _image(DEPTH_MM, "16UC1"), "must be one size"),
        (
            lambda: _image(RGB, "rgb8"),
            lambda: _image(DEPTH_MM, "16UC1", frame="camera_depth_frame"),
            "aligned",
        ),
        (lambda: _image(RGB, "rgb8", frame=""), lambda: _image(DEPTH_MM, "16UC1"), "no frame_id"),
    ],
)
def test_bad_images_are_one_clear_error(color: Any, depth: Any, match: str) -> None:
    with pytest.raises(CameraError, match=match):
        frame_from_pair(color(), depth(), K)


def test_huge_sizes_are_refused_before_any_allocation() -> None:
    tiny = _image(RGB, "rgb8")
    for w, h in ((200_000, 1), (50_000, 50_000)):
        huge = type(tiny)(STAMP, FRAME, h, w, "rgb8", False, 3 * w, tiny.data)
        with pytest.raises(CameraError, match=r"not an image|more than"):
            frame_from_pair(huge, _image(DEPTH_MM, "16UC1"), K)


def test_float_depth_without_a_value_is_zero() -> None:
    depth = DEPTH_MM.astype(np.float32) / 1000
    depth[0, :3] = (math.nan, -1.0, math.inf)
    frame = frame_from_pair(_image(RGB, "rgb8"), _image(depth, "32FC1"), K)
    assert frame.depth.dtype == np.float32 and list(frame.depth[0, :3]) == [0.0, 0.0, 0.0]


def test_damaged_bytes_do_not_decode() -> None:
    good = encode_image(STAMP, FRAME, "rgb8", RGB)
    info = encode_camera_info(STAMP, FRAME, K)
    for bad in (b"", b"\x01\x00\x00\x00" + good[4:], good[:60], good[:-10]):
        with pytest.raises(CdrError):
            decode_image(bad)
    for bad in (info[:100], info[:-3], info[:70] + b"\xff" * 40):
        with pytest.raises(CdrError):
            decode_camera_info(bad)
    # A string that is not UTF-8 in the frame id.
    broken = bytearray(good)
    broken[16] = 0xFF
    with pytest.raises(CdrError, match="UTF-8"):
        decode_image(bytes(broken))
    # A negative stamp.
    with pytest.raises(CameraError, match="not a ROS time"):
        decode_image(b"\x00\x01\x00\x00" + (-1).to_bytes(4, "little", signed=True) + good[8:])


def test_pairs_are_made_within_the_slop_only() -> None:
    sync = ApproximateSync(slop=0.02)
    ms = 1_000_000
    assert sync.add("color", 1000 * ms, "c0") is None
    assert sync.add("depth", 1005 * ms, "d0") == (1000 * ms, "c0", "d0")
    assert sync.add("color", 1033 * ms, "c1") is None
    assert sync.add("depth", 1060 * ms, "d1") is None  # 27 ms: too far
    assert sync.add("color", 1066 * ms, "c2") == (1066 * ms, "c2", "d1")  # c1 can no longer pair
    assert sync.unpaired == 1
    assert sync.add("depth", 1040 * ms, "late") is None  # older than the last pair
    assert sync.unpaired == 2
    # The nearest partner wins.
    assert sync.add("depth", 1100 * ms, "d2") is None
    assert sync.add("depth", 1110 * ms, "d3") is None
    assert sync.add("color", 1108 * ms, "c3") == (1108 * ms, "c3", "d3")
    assert sync.unpaired == 3  # d2
    with pytest.raises(ValueError, match="slop"):
        ApproximateSync(slop=-1)


def test_camera_config_checks() -> None:
    with pytest.raises(ValueError, match="pose model"):
        CameraConfig(skeleton="camera")
    with pytest.raises(ValueError, match="skeleton"):
        CameraConfig(skeleton="kinect", pose_model="x")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="slop"):
        CameraConfig(skeleton="tf", slop=2.0)
    assert CameraConfig(skeleton="tf").pose_model is None


# -- organised point clouds ------------------------------------------------------------------------------


def _cloud_points(depth_mm: np.ndarray, k: Intrinsics) -> np.ndarray:
    z = np.where(depth_mm > 0, depth_mm / 1000.0, np.nan)
    v, u = np.indices(z.shape, dtype=np.float64)
    return np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=2)


def _rosbags_cloud(cdr: bytes) -> bytes:
    """The same cloud serialised by rosbags from its deserialised fields."""
    msg = STORE.deserialize_cdr(cdr, "sensor_msgs/msg/PointCloud2")
    return bytes(STORE.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"))


def test_an_organised_cloud_gives_the_depth_colour_and_intrinsics_it_implies() -> None:
    depth = DEPTH_MM.copy()
    depth[1, 2] = 0  # no depth there: NaN in the cloud
    ours = encode_point_cloud(STAMP, FRAME, _cloud_points(depth, K), RGB)
    assert ours == _rosbags_cloud(ours)
    msg = STORE.deserialize_cdr(ours, "sensor_msgs/msg/PointCloud2")
    assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields] == [
        ("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1), ("rgb", 12, 7, 1),
    ]  # fmt: skip
    cloud = decode_point_cloud(ours)
    assert (cloud.height, cloud.width, cloud.point_step, cloud.row_step) == (6, 8, 16, 128)
    frame, k, colored = frame_from_cloud(cloud, t0_ns=STAMP)
    assert colored and frame.time == 0.0 and frame.name == str(STAMP)
    np.testing.assert_array_equal(frame.color, RGB)
    np.testing.assert_allclose(frame.depth, depth / 1000.0, atol=1e-6)
    assert frame.depth[1, 2] == 0.0
    for a, b in ((k.fx, K.fx), (k.fy, K.fy), (k.cx, K.cx), (k.cy, K.cy)):
        assert a == pytest.approx(b, rel=1e-4)
    assert same_camera(K, k) and not same_camera(K, Intrinsics(K.fx * 1.01, K.fy, K.cx, K.cy, 8, 6))


def test_a_cloud_without_colour_is_grey() -> None:
    frame, _, colored = frame_from_cloud(
        decode_point_cloud(encode_point_cloud(STAMP, FRAME, _cloud_points(DEPTH_MM, K)))
    )
    assert not colored and np.all(frame.color == 128)


def _with(cdr: bytes, **changes: Any) -> Any:
    cloud = decode_point_cloud(cdr)
    fields = {name: getattr(cloud, name) for name in cloud.__slots__}  # type: ignore[attr-defined]
    fields.update(changes)
    return type(cloud)(**fields)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"height": 1, "width": 48}, "unorganised"),
        ({"frame_id": ""}, "no frame_id"),
        ({"fields": (("x", 0, 7, 1), ("y", 4, 7, 1))}, "fields x, y and z"),
        ({"fields": (("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 8, 1))}, "'z' has datatype 8"),
        ({"fields": (("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 14, 7, 1))}, "does not fit a point of 16"),
        ({"row_step": 100}, "do not fit 8 points a row"),
        ({"point_step": 0}, "do not fit"),
        ({"height": 60}, "shorter than height x row_step"),
        ({"width": 200_000}, "not an image's size"),
    ],
)
def test_bad_clouds_are_one_clear_error(changes: dict[str, Any], match: str) -> None:
    cdr = encode_point_cloud(STAMP, FRAME, _cloud_points(DEPTH_MM, K), RGB)
    with pytest.raises(CameraError, match=match):
        frame_from_cloud(_with(cdr, **changes))


def test_a_cloud_that_is_not_a_projection_is_refused() -> None:
    pts = _cloud_points(DEPTH_MM, K)
    # The same points in a body frame (x forward, y left, z up), as a driver's non-optical cloud.
    body = np.stack([pts[:, :, 2], -pts[:, :, 0], -pts[:, :, 1]], axis=2)
    with pytest.raises(CameraError, match="not a pinhole projection"):
        frame_from_cloud(decode_point_cloud(encode_point_cloud(STAMP, FRAME, body)))
    shuffled = RNG.permutation(pts.reshape(-1, 3)).reshape(pts.shape)  # unorganised points in a grid
    with pytest.raises(CameraError, match="not a pinhole projection"):
        frame_from_cloud(decode_point_cloud(encode_point_cloud(STAMP, FRAME, shuffled)))
    empty = np.full(pts.shape, np.nan)
    with pytest.raises(CameraError, match="too few"):
        frame_from_cloud(decode_point_cloud(encode_point_cloud(STAMP, FRAME, empty)))
    with pytest.raises(CdrError):
        decode_point_cloud(encode_point_cloud(STAMP, FRAME, pts)[:200])


@pytest.mark.parametrize("queue", [1, 6])
def test_the_worker_keeps_the_latest_frames_and_counts_the_others(queue: int) -> None:
    from deixis.model import load_model
    from deixis.perception.intrinsics import KINECT_V1
    from deixis.rgbd.sources import RGBDFrame
    from deixis.ros.camera import CameraWorker
    from deixis.sim.render import render, robot_camera, tabletop_scene

    shot = render(tabletop_scene(0.3), robot_camera(), KINECT_V1, supersample=1, rng=0)
    config = CameraConfig(skeleton="tf", sensor="kinect", queue=queue)
    worker = CameraWorker(config, load_model("NI-Head-Hand"), wake=lambda: None, warmup=False)
    try:
        stamps = [STAMP + i * 33_000_000 for i in range(6)]
        for s in stamps:  # faster than the pipeline: some wait
            worker.submit(RGBDFrame(0.0, shot.color, shot.depth, str(s)), KINECT_V1, FRAME)
        assert worker.wait_idle(60.0)
        done = worker.results()
    finally:
        worker.close()
    assert len(done) + worker.dropped == len(stamps) == worker.processed + worker.dropped
    assert done[-1].stamp_ns == stamps[-1]  # the newest frame is never the one dropped
    assert all(r.perception is not None and r.frame_id == FRAME for r in done)
    if queue >= len(stamps):
        assert worker.dropped == 0 and [r.stamp_ns for r in done] == stamps
    else:
        assert worker.dropped >= len(stamps) - 2  # one in the pipeline, one waiting
