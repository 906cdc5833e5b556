"""The node's camera: ``sensor_msgs`` images, depth and intrinsics in, the RGB-D pipeline on them.

What ROS 2 camera drivers publish (RealSense, Orbbec, ZED, Kinect wrappers):

``sensor_msgs/msg/Image`` colour
    ``rgb8``, ``bgr8``, ``rgba8``, ``bgra8`` or ``mono8`` (:data:`COLOR_ENCODINGS`).
``sensor_msgs/msg/Image`` depth, aligned to the colour image
    ``16UC1`` (or ``mono16``) in millimetres, ``32FC1`` in metres (:data:`DEPTH_ENCODINGS`); NaN,
    infinite and negative depths are "no depth" (0).
``sensor_msgs/msg/CameraInfo`` of the colour camera
    ``k`` (the 3x3 matrix, row by row) and the size. Distortion is not applied: drivers publish the
    aligned depth rectified or nearly so, and the pipeline reads ``k`` only.
or ``sensor_msgs/msg/PointCloud2``, organised, instead of the three
    ``FLOAT32`` ``x``, ``y``, ``z`` in the optical frame and an optional packed ``rgb``: its depth image
    and the intrinsics its points imply (:func:`frame_from_cloud`), one frame per cloud.

Colour and depth are paired by stamp (:class:`ApproximateSync`, as ``message_filters``'
``ApproximateTime`` with two inputs: a pair's stamps at most ``slop`` apart, 20 ms by default), each
pair with the latest ``CameraInfo``. The pair's time is the colour image's stamp, its frame the
colour image's ``frame_id`` (an optical frame: x right, y down, z forward, REP 103; see
:mod:`deixis.geometry`).

The messages are decoded from their bytes here (:func:`decode_image`, :func:`decode_camera_info`,
:func:`decode_point_cloud`,
the layout of plain CDR as in :mod:`deixis.ros.cdr`), not by cyclonedds' Python decoder, which
builds a Python list of every byte of an image (a 640x480 colour image is 921 600 of them), and the
player writes them the same way (:func:`encode_image`, :func:`encode_camera_info`,
:func:`encode_point_cloud`);
``tests/ros/test_camera.py`` checks both against rosbags' CDR. Every field is checked where it
enters (:func:`frame_from_pair`, :func:`intrinsics_from_info`): encodings, ``step`` against the
width, the data's length against ``height * step``, sizes beyond
:data:`~deixis.perception.intrinsics.MAX_IMAGE_SIZE` a side or :data:`MAX_PIXELS` in all, non-finite
or non-pinhole ``k``, colour, depth and intrinsics of different sizes, depth in another frame than
the colour. A bad message raises :class:`CameraError` (an :class:`~deixis.errors.InputError`) with
one line naming the problem; the node rejects it and counts it (topic ``camera``) and goes on.

The pipeline runs in a worker thread (:class:`CameraWorker`), so that TF and the other topics flow
while it works: it holds at most ``queue`` pairs waiting (by default one, the latest: a new pair
replaces a waiting one, counted as dropped, as a keep-last queue of 1 would), and hands each
:class:`~deixis.rgbd.pipeline.Perception` back to the node's thread, which gives the session the
objects (:class:`~deixis.ros.session.CandidatesReceived`) and then the person
(:class:`~deixis.ros.session.SkeletonReceived`, ``complete``, with the plane's normal as ``up``):
the session's recogniser and resolution are the functions :meth:`RGBDPipeline.decide
<deixis.rgbd.pipeline.RGBDPipeline.decide>` calls, so the node answers as ``deixis run`` does on
the same frames. With skeletons from TF, the pipeline runs without a pose model and gives the
objects only, in the camera frame; the session transforms them through the TF tree as it does the
objects topic's.
"""

from __future__ import annotations

import struct
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from deixis.errors import DeixisError, InputError
from deixis.perception.intrinsics import MAX_IMAGE_SIZE, Intrinsics
from deixis.rgbd.sources import RGBDFrame, image_pixels
from deixis.ros.cdr import CdrError

if TYPE_CHECKING:
    from deixis.gesture.recognizer import GestureConfig
    from deixis.model.base import PointingModel
    from deixis.resolve.decide import ResolverConfig
    from deixis.rgbd.pipeline import Perception, RGBDPipeline

__all__ = [
    "COLOR_ENCODINGS",
    "DEPTH_ENCODINGS",
    "MAX_PIXELS",
    "ApproximateSync",
    "CameraConfig",
    "CameraError",
    "CameraInfoMessage",
    "CameraResult",
    "CameraWorker",
    "CloudMessage",
    "ImageMessage",
    "decode_camera_info",
    "decode_image",
    "decode_point_cloud",
    "encode_camera_info",
    "encode_image",
    "encode_point_cloud",
    "frame_from_cloud",
    "frame_from_pair",
    "intrinsics_from_info",
    "same_camera",
]

#: Colour image encodings the node takes.
COLOR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8")
#: Depth image encodings the node takes: millimetres (``16uc1``, ``mono16``) or metres (``32fc1``).
DEPTH_ENCODINGS = ("16uc1", "mono16", "32fc1")
#: Pixels an image may have in all (64 Mpx; a side is at most ``MAX_IMAGE_SIZE``).
MAX_PIXELS = 1 << 26
_HEADER = 4


class CameraError(InputError):
    """A camera message whose fields do not fit (one line naming the problem)."""


# -- CDR ------------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ImageMessage:
    """A decoded ``sensor_msgs/msg/Image``; ``data`` is a view of the sample's bytes (not checked yet)."""

    stamp_ns: int
    frame_id: str
    height: int
    width: int
    encoding: str
    is_bigendian: bool
    step: int
    data: memoryview = field(repr=False)


@dataclass(frozen=True, slots=True)
class CameraInfoMessage:
    """A decoded ``sensor_msgs/msg/CameraInfo`` (the fields the node reads)."""

    stamp_ns: int
    frame_id: str
    height: int
    width: int
    distortion_model: str
    d: tuple[float, ...]
    k: tuple[float, ...]


class _Reader:
    """Plain CDR, field by field: primitives aligned to their size from the end of the 4-byte header."""

    def __init__(self, cdr: bytes | memoryview) -> None:
        data = memoryview(cdr)
        if len(data) < _HEADER or data[0] != 0 or data[1] not in (0, 1):
            raise CdrError(f"not plain CDR: encapsulation {bytes(data[:2]).hex() or 'missing'}")
        self.data = data
        self.order = "<" if data[1] == 1 else ">"
        self.pos = _HEADER

    def _take(self, fmt: str, size: int) -> tuple[Any, ...]:
        self.pos += -(self.pos - _HEADER) % size
        try:
            values = struct.unpack_from(self.order + fmt, self.data, self.pos)
        except struct.error as err:
            raise CdrError(f"truncated: {err}") from None
        self.pos += struct.calcsize(self.order + fmt)
        return values

    def u32(self) -> int:
        return int(self._take("I", 4)[0])

    def i32(self) -> int:
        return int(self._take("i", 4)[0])

    def u8(self) -> int:
        return int(self._take("B", 1)[0])

    def f64s(self, n: int) -> tuple[float, ...]:
        if n == 0:
            return ()
        return tuple(float(v) for v in self._take(f"{n}d", 8))

    def octets(self) -> memoryview:
        n = self.u32()
        end = self.pos + n
        if end > len(self.data):
            raise CdrError(f"a sequence of {n} bytes does not fit in {len(self.data)}")
        out = self.data[self.pos : end]
        self.pos = end
        return out

    def string(self) -> str:
        raw = self.octets()
        if len(raw) < 1 or raw[-1] != 0:
            raise CdrError("a string without its final NUL")
        try:
            return bytes(raw[:-1]).decode("utf-8")
        except UnicodeDecodeError as err:
            raise CdrError(f"a string that is not UTF-8: {err}") from None

    def stamp(self) -> int:
        sec, nanosec = self.i32(), self.u32()
        if sec < 0 or nanosec >= 1_000_000_000:
            raise CameraError(f"stamp {sec} s {nanosec} ns is not a ROS time")
        return sec * 1_000_000_000 + nanosec


def decode_image(cdr: bytes | memoryview) -> ImageMessage:
    """A ``sensor_msgs/msg/Image`` from its CDR; :class:`~deixis.ros.cdr.CdrError` if it is not one."""
    r = _Reader(cdr)
    stamp = r.stamp()
    frame = r.string()
    height, width = r.u32(), r.u32()
    encoding = r.string()
    big = r.u8()
    step = r.u32()
    data = r.octets()
    return ImageMessage(stamp, frame, height, width, encoding, bool(big), step, data)


def decode_camera_info(cdr: bytes | memoryview) -> CameraInfoMessage:
    """A ``sensor_msgs/msg/CameraInfo`` from its CDR; :class:`~deixis.ros.cdr.CdrError` if not one."""
    r = _Reader(cdr)
    stamp = r.stamp()
    frame = r.string()
    height, width = r.u32(), r.u32()
    model = r.string()
    n = r.u32()
    if n > (len(r.data) - r.pos) // 8:
        raise CdrError(f"{n} distortion coefficients announced in {len(r.data)} bytes")
    d = r.f64s(n)
    k = r.f64s(9)
    r.f64s(9 + 12)  # r, p
    r.u32(), r.u32()  # binning
    r.u32(), r.u32(), r.u32(), r.u32(), r.u8()  # roi
    return CameraInfoMessage(stamp, frame, height, width, model, d, k)


class _Writer:
    def __init__(self) -> None:
        self.out = bytearray(b"\x00\x01\x00\x00")

    def align(self, n: int) -> None:
        self.out.extend(b"\x00" * (-(len(self.out) - _HEADER) % n))

    def pack(self, fmt: str, *values: Any) -> None:
        self.align(struct.calcsize("<" + fmt.lstrip("0123456789")[0]))
        self.out.extend(struct.pack("<" + fmt, *values))

    def string(self, text: str) -> None:
        data = text.encode("utf-8")
        self.pack("I", len(data) + 1)
        self.out.extend(data)
        self.out.append(0)

    def header(self, stamp_ns: int, frame_id: str) -> None:
        ns = int(stamp_ns)
        if ns < 0:
            raise InputError(f"ROS 2 time must not be negative, got {ns} ns")
        self.pack("iI", ns // 1_000_000_000, ns % 1_000_000_000)
        self.string(frame_id)


def encode_image(stamp_ns: int, frame_id: str, encoding: str, pixels: NDArray[Any]) -> bytes:
    """A ``sensor_msgs/msg/Image`` as little-endian CDR: ``pixels`` ``(h, w)`` or ``(h, w, c)``, rows packed.

    ``encoding`` must describe ``pixels`` (``rgb8`` for ``(h, w, 3)`` uint8, ``16UC1`` for ``(h, w)``
    uint16...); the bytes are what rosbags writes for the same message.
    """
    arr = np.ascontiguousarray(pixels)
    if arr.ndim not in (2, 3) or arr.size == 0:
        raise InputError(f"expected an image of shape (h, w) or (h, w, c), got {arr.shape}")
    h, w = arr.shape[:2]
    little = arr.astype(arr.dtype.newbyteorder("<"), copy=False)
    w_ = _Writer()
    w_.header(stamp_ns, frame_id)
    w_.pack("II", h, w)
    w_.string(encoding)
    w_.pack("B", 0)
    w_.pack("I", little.nbytes // h)
    w_.pack("I", little.nbytes)
    w_.out.extend(little.tobytes())
    return bytes(w_.out)


def encode_camera_info(stamp_ns: int, frame_id: str, intrinsics: Intrinsics) -> bytes:
    """A ``sensor_msgs/msg/CameraInfo`` of a pinhole camera without distortion (``plumb_bob``, five zeros)."""
    k = intrinsics
    w = _Writer()
    w.header(stamp_ns, frame_id)
    w.pack("II", k.height, k.width)
    w.string("plumb_bob")
    w.pack("I", 5)
    w.pack("5d", *(0.0,) * 5)
    w.pack("9d", k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0)
    w.pack("9d", 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    w.pack("12d", k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0)
    w.pack("II", 0, 0)
    w.pack("IIII", 0, 0, 0, 0)
    w.pack("B", 0)
    return bytes(w.out)


# -- checks ---------------------------------------------------------------------------------------------


def intrinsics_from_info(info: CameraInfoMessage) -> Intrinsics:
    """The pinhole intrinsics of a ``CameraInfo``; :class:`CameraError` naming what is wrong."""
    k = np.asarray(info.k, dtype=np.float64)
    if k.shape != (9,) or not np.all(np.isfinite(k)):
        raise CameraError(f"camera info: k must be 9 finite numbers, got {[float(v) for v in k][:9]}")
    if not (0 < info.width <= MAX_IMAGE_SIZE and 0 < info.height <= MAX_IMAGE_SIZE):
        raise CameraError(f"camera info: a size of {info.width}x{info.height} pixels is not an image's")
    try:
        return Intrinsics.from_matrix(k.reshape(3, 3), info.width, info.height)
    except InputError as err:
        raise CameraError(f"camera info: {err}") from None


def _pixels(msg: ImageMessage, what: str, allowed: tuple[str, ...]) -> NDArray[Any]:
    enc = msg.encoding.lower()
    if enc not in allowed:
        raise CameraError(f"{what} image: encoding {msg.encoding[:40]!r} is not one of {', '.join(allowed)}")
    if msg.width * msg.height > MAX_PIXELS:
        raise CameraError(f"{what} image: {msg.width}x{msg.height} pixels, more than {MAX_PIXELS}")
    try:
        return image_pixels(enc, msg.height, msg.width, msg.step, msg.data, bigendian=msg.is_bigendian)
    except InputError as err:
        raise CameraError(f"{what} image: {err}") from None


def frame_from_pair(
    color: ImageMessage, depth: ImageMessage, intrinsics: Intrinsics, *, t0_ns: int = 0
) -> RGBDFrame:
    """The :class:`~deixis.rgbd.sources.RGBDFrame` of a synchronised pair, every field checked.

    Its time is the colour stamp minus ``t0_ns`` (s), its name the colour stamp in nanoseconds.
    Raises :class:`CameraError` for encodings, sizes and data that do not fit (module docstring).
    """
    if not color.frame_id.strip("/"):
        raise CameraError("colour image: no frame_id (the camera's optical frame)")
    if depth.frame_id.strip("/") and depth.frame_id.strip("/") != color.frame_id.strip("/"):
        raise CameraError(
            f"depth image in frame {depth.frame_id[:60]!r}, colour in {color.frame_id[:60]!r}: "
            "expected depth aligned to the colour image"
        )
    rgb = _pixels(color, "colour", COLOR_ENCODINGS)
    d = _pixels(depth, "depth", DEPTH_ENCODINGS)
    if rgb.shape[:2] != intrinsics.shape or d.shape != intrinsics.shape:
        raise CameraError(
            f"colour {rgb.shape[1]}x{rgb.shape[0]}, depth {d.shape[1]}x{d.shape[0]} and camera info "
            f"{intrinsics.width}x{intrinsics.height} must be one size (depth aligned to colour)"
        )
    if d.dtype == np.float32:
        d = np.where(np.isfinite(d) & (d > 0), d, np.float32(0.0)).astype(np.float32)
    return RGBDFrame((color.stamp_ns - t0_ns) * 1e-9, rgb, d, str(color.stamp_ns))


# -- organised point clouds ----------------------------------------------------------------------------

#: ``sensor_msgs/PointField`` datatypes the cloud's fields may have: ``FLOAT32`` (7) for x, y, z and a
#: packed ``rgb``/``rgba``, ``UINT32`` (6) for a packed ``rgb``/``rgba``.
_FLOAT32, _UINT32 = 7, 6


@dataclass(frozen=True, slots=True)
class CloudMessage:
    """A decoded ``sensor_msgs/msg/PointCloud2``: ``fields`` are ``(name, offset, datatype, count)``."""

    stamp_ns: int
    frame_id: str
    height: int
    width: int
    fields: tuple[tuple[str, int, int, int], ...]
    is_bigendian: bool
    point_step: int
    row_step: int
    data: memoryview = field(repr=False)
    is_dense: bool = False


def decode_point_cloud(cdr: bytes | memoryview) -> CloudMessage:
    """A ``sensor_msgs/msg/PointCloud2`` from its CDR; :class:`~deixis.ros.cdr.CdrError` if it is not one."""
    r = _Reader(cdr)
    stamp = r.stamp()
    frame = r.string()
    height, width = r.u32(), r.u32()
    n = r.u32()
    if n > (len(r.data) - r.pos) // 13:  # a field is at least 4 + 1 (name) + 4 + 1 + 4 - alignment
        raise CdrError(f"{n} point fields announced in {len(r.data)} bytes")
    fields = []
    for _ in range(n):
        name = r.string()
        offset = r.u32()
        datatype = r.u8()
        count = r.u32()
        fields.append((name, offset, datatype, count))
    big = r.u8()
    point_step, row_step = r.u32(), r.u32()
    data = r.octets()
    dense = r.u8()
    return CloudMessage(
        stamp, frame, height, width, tuple(fields), bool(big), point_step, row_step, data, bool(dense)
    )


def encode_point_cloud(
    stamp_ns: int, frame_id: str, xyz: NDArray[Any], rgb: NDArray[np.uint8] | None = None
) -> bytes:
    """An organised ``PointCloud2`` (``xyz`` ``(h, w, 3)`` metres; ``rgb`` ``(h, w, 3)`` packed as PCL does).

    Fields ``x``, ``y``, ``z`` (``FLOAT32``) and, with ``rgb``, ``rgb`` (``FLOAT32`` holding the bytes
    ``b, g, r, 0``), 16 bytes a point, little endian, rows packed.
    """
    pts = np.asarray(xyz, dtype="<f4")
    if pts.ndim != 3 or pts.shape[2] != 3 or pts.size == 0:
        raise InputError(f"expected points of shape (h, w, 3), got {pts.shape}")
    h, w = pts.shape[:2]
    packed = np.zeros((h, w, 4), dtype="<f4")
    packed[:, :, :3] = pts
    if rgb is not None:
        col = np.asarray(rgb, dtype=np.uint8)
        if col.shape != (h, w, 3):
            raise InputError(f"expected colours of shape {(h, w, 3)}, got {col.shape}")
        word = (col[:, :, 0].astype("<u4") << 16) | (col[:, :, 1].astype("<u4") << 8) | col[:, :, 2]
        packed[:, :, 3] = word.view("<f4")
    names = ["x", "y", "z"] + (["rgb"] if rgb is not None else [])
    wr = _Writer()
    wr.header(stamp_ns, frame_id)
    wr.pack("II", h, w)
    wr.pack("I", len(names))
    for i, name in enumerate(names):
        wr.string(name)
        wr.pack("I", 4 * i)
        wr.pack("B", _FLOAT32)
        wr.pack("I", 1)
    wr.pack("B", 0)
    wr.pack("II", 16, 16 * w)
    wr.pack("I", packed.nbytes)
    wr.out.extend(packed.tobytes())
    wr.pack("B", 0)
    return bytes(wr.out)


def _cloud_field(cloud: CloudMessage, names: tuple[str, ...], types: tuple[int, ...]) -> int | None:
    """The byte offset of the first field named one of ``names``; checked to fit a point."""
    for name, offset, datatype, count in cloud.fields:
        if name in names:
            if datatype not in types or count != 1:
                raise CameraError(
                    f"point cloud: field {name!r} has datatype {datatype} x {count}, expected "
                    f"{' or '.join(('FLOAT32', 'UINT32')[: len(types)])} x 1"
                )
            if offset + 4 > cloud.point_step:
                raise CameraError(
                    f"point cloud: field {name!r} at byte {offset} does not fit a point of {cloud.point_step}"
                )
            return int(offset)
    return None


def frame_from_cloud(cloud: CloudMessage, *, t0_ns: int = 0) -> tuple[RGBDFrame, Intrinsics, bool]:
    """The depth image, the colour (grey without ``rgb``) and the intrinsics an organised cloud implies.

    The cloud must be organised (``height > 1``: one point per pixel, as ``depth_image_proc`` and
    RGB-D drivers publish it) and in an optical frame (z forward): the depth is ``z`` (NaN and
    non-positive: no depth), and the pinhole intrinsics are fitted to the points, ``u = fx x / z + cx``
    and ``v = fy y / z + cy`` over every valid pixel by least squares. A cloud they do not fit within a
    pixel (not a projection: an unorganised cloud, another frame than the optical one) is refused, as
    are fields, sizes and data that do not fit. Returns the frame (named by the stamp, timed from
    ``t0_ns``), the intrinsics and whether the cloud had colour.
    """
    h, w, step, row = cloud.height, cloud.width, cloud.point_step, cloud.row_step
    if not cloud.frame_id.strip("/"):
        raise CameraError("point cloud: no frame_id (the camera's optical frame)")
    if h == 1 and w > 0:
        raise CameraError(
            f"point cloud: unorganised (height 1, {w} points); an organised one (a point a pixel) is needed"
        )
    if not (0 < h <= MAX_IMAGE_SIZE and 0 < w <= MAX_IMAGE_SIZE) or w * h > MAX_PIXELS:
        raise CameraError(f"point cloud: {w}x{h} points is not an image's size")
    if not (0 < step <= 1024 and row >= w * step):
        raise CameraError(f"point cloud: point_step {step} and row_step {row} do not fit {w} points a row")
    if len(cloud.data) < h * row:
        raise CameraError(
            f"point cloud: data of {len(cloud.data)} bytes is shorter than height x row_step = {h * row}"
        )
    offsets = [_cloud_field(cloud, (axis,), (_FLOAT32,)) for axis in ("x", "y", "z")]
    if any(o is None for o in offsets):
        have = ", ".join(f[0] for f in cloud.fields) or "none"
        raise CameraError(f"point cloud: fields x, y and z (FLOAT32) are needed, it has {have}")
    color_at = _cloud_field(cloud, ("rgb", "rgba"), (_FLOAT32, _UINT32))
    order = ">" if cloud.is_bigendian else "<"
    buf = (
        np.frombuffer(cloud.data, dtype=np.uint8)[: h * row]
        .reshape(h, row)[:, : w * step]
        .reshape(h, w, step)
    )

    def column(offset: int, kind: str) -> NDArray[Any]:
        return np.ascontiguousarray(buf[:, :, offset : offset + 4]).view(order + kind)[:, :, 0]

    x, y, z = (column(int(o), "f4").astype(np.float64) for o in offsets)  # type: ignore[arg-type]
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(x) & np.isfinite(y) & np.isfinite(z) & (z > 0)
    vs, us = np.nonzero(valid)
    if len(us) < 10 or np.ptp(us) < 1 or np.ptp(vs) < 1:
        raise CameraError(
            f"point cloud: {len(us)} points with a depth: too few to tell the camera's intrinsics"
        )
    fits = []
    every = max(1, len(us) // 20_000)  # fitted on at most some 20 000 points, checked on all
    for pixel, ratio, what in ((us, x[valid] / z[valid], "u"), (vs, y[valid] / z[valid], "v")):
        design = np.stack([ratio[::every], np.ones_like(ratio[::every])], axis=1)
        (f, c), *_ = np.linalg.lstsq(design, pixel[::every].astype(np.float64), rcond=None)
        worst = float(np.max(np.abs(f * ratio + c - pixel)))
        if not (np.isfinite(worst) and worst <= 1.0 and f > 0):
            raise CameraError(
                f"point cloud: its points are not a pinhole projection of its pixels ({what} off by up to "
                f"{worst:.3g} px; f = {f:.4g}): an organised cloud in the camera's optical frame is needed"
            )
        fits.append((float(f), float(c)))
    try:
        k = Intrinsics(fits[0][0], fits[1][0], fits[0][1], fits[1][1], w, h)
    except InputError as err:
        raise CameraError(f"point cloud: implied intrinsics: {err}") from None
    depth = np.where(valid, z, 0.0).astype(np.float32)
    if color_at is None:
        color = np.full((h, w, 3), 128, dtype=np.uint8)
    else:
        word = column(color_at, "u4")
        color = np.stack([(word >> 16) & 255, (word >> 8) & 255, word & 255], axis=2).astype(np.uint8)
    return (
        RGBDFrame((cloud.stamp_ns - t0_ns) * 1e-9, color, depth, str(cloud.stamp_ns)),
        k,
        color_at is not None,
    )


def same_camera(a: Intrinsics | None, b: Intrinsics) -> bool:
    """Whether ``b`` is ``a`` up to what fitting them to two clouds changes (0.1% and 0.5 px)."""
    if a is None or a.shape != b.shape:
        return False
    return bool(
        abs(a.fx - b.fx) <= 1e-3 * a.fx and abs(a.fy - b.fy) <= 1e-3 * a.fy
        and abs(a.cx - b.cx) <= 0.5 and abs(a.cy - b.cy) <= 0.5
    )  # fmt: skip


# -- synchronisation ------------------------------------------------------------------------------------

Kind = Literal["color", "depth"]


class ApproximateSync:
    """Pairs colour and depth messages whose stamps are at most ``slop`` seconds apart.

    Each message is paired with the nearest one of the other kind within ``slop`` that is waiting;
    when none is, it waits (at most ``queue_size`` per kind, the oldest dropped first). A pair
    drops every message older than it of either kind (they can no longer pair in order), as does a
    message older than the last pair. :attr:`unpaired` counts what was dropped. A pure state
    machine: stamps in, pairs out.
    """

    def __init__(self, slop: float = 0.02, queue_size: int = 10) -> None:
        if not (np.isfinite(slop) and slop >= 0):
            raise InputError(f"slop must be a number of seconds >= 0, got {slop!r}")
        if queue_size < 1:
            raise InputError(f"queue_size must be at least 1, got {queue_size}")
        self.slop_ns = round(slop * 1e9)
        self.queue_size = int(queue_size)
        self._queues: dict[str, deque[tuple[int, Any]]] = {"color": deque(), "depth": deque()}
        self._last = -1
        #: Messages dropped without a partner.
        self.unpaired = 0

    def add(self, kind: Kind, stamp_ns: int, item: Any) -> tuple[int, Any, Any] | None:
        """Take one message; returns ``(colour stamp, colour, depth)`` when it completes a pair."""
        if kind not in self._queues:
            raise InputError(f"kind must be 'color' or 'depth', got {kind!r}")
        if stamp_ns <= self._last:
            self.unpaired += 1
            return None
        other = self._queues["depth" if kind == "color" else "color"]
        best = None
        for i, (t, _) in enumerate(other):
            dt = abs(t - stamp_ns)
            if dt <= self.slop_ns and (best is None or dt < abs(other[best][0] - stamp_ns)):
                best = i
        if best is None:
            mine = self._queues[kind]
            mine.append((stamp_ns, item))
            if len(mine) > self.queue_size:
                mine.popleft()
                self.unpaired += 1
            return None
        t_other, partner = other[best]
        color, depth = (
            ((stamp_ns, item), (t_other, partner))
            if kind == "color"
            else ((t_other, partner), (stamp_ns, item))
        )
        for _ in range(best + 1):
            other.popleft()
        self.unpaired += best
        latest = max(stamp_ns, t_other)
        mine = self._queues[kind]
        while mine and mine[0][0] <= latest:
            mine.popleft()
            self.unpaired += 1
        self._last = latest
        return color[0], color[1], depth[1]


# -- the worker -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraConfig:
    """The node's camera input: its topics, the pairing and the perception (module docstring).

    ``skeleton``: ``"camera"`` finds the person with MediaPipe on the colour image (``pose_model``,
    the ``.task`` file), ``"tf"`` takes the skeletons from TF and the camera gives the objects only.
    ``sensor``: the segmentation preset (:data:`deixis.perception.segment.PRESETS`), None to infer it
    from the intrinsics as ``deixis run`` does. ``slop``: seconds a colour and a depth stamp may
    differ in a pair. ``cloud_topic``: read an organised ``PointCloud2`` there instead of the three
    image topics (:func:`frame_from_cloud`). ``reliable``: read reliably (the driver's writer must be
    reliable too, as ROS 2's default QoS is) rather than best effort (ROS 2's sensor data QoS, which
    matches either writer but loses a sample when one of its fragments is lost: megabytes of a point
    cloud between processes). ``queue``: frames that wait for the pipeline at most (1: only the
    latest, what a live camera wants; more: a replay that must see every frame, answered later when
    the pipeline falls behind).
    """

    color_topic: str = "/camera/color/image_raw"
    depth_topic: str = "/camera/aligned_depth_to_color/image_raw"
    info_topic: str = "/camera/color/camera_info"
    cloud_topic: str | None = None
    reliable: bool = False
    slop: float = 0.02
    queue: int = 1
    skeleton: Literal["camera", "tf"] = "camera"
    pose_model: str | None = None
    sensor: str | None = None

    def __post_init__(self) -> None:
        from deixis.perception.segment import preset

        if self.skeleton not in ("camera", "tf"):
            raise InputError(f"skeleton must be 'camera' or 'tf', got {self.skeleton!r}")
        if self.skeleton == "camera" and self.pose_model is None:
            raise InputError("skeletons from the camera need a pose model (--pose-model)")
        if isinstance(self.slop, bool) or not isinstance(self.slop, int | float):
            raise InputError(f"slop must be a number of seconds, got {self.slop!r}")
        if not (np.isfinite(self.slop) and 0 <= self.slop <= 1.0):
            raise InputError(f"slop must be between 0 and 1 s, got {self.slop!r}")
        if self.sensor is not None:
            preset(self.sensor)
        if isinstance(self.queue, bool) or not isinstance(self.queue, int) or not 1 <= self.queue <= 1000:
            raise InputError(f"queue must be a whole number of frames in 1..1000, got {self.queue!r}")
        from deixis.ros.messages import dds_topic

        for name in ("color_topic", "depth_topic", "info_topic", "cloud_topic"):
            value = getattr(self, name)
            if value is not None:
                dds_topic(value)


@dataclass(frozen=True)
class CameraResult:
    """What the worker made of one pair: the perception, or why there is none; and how long it took (s)."""

    stamp_ns: int
    frame_id: str
    perception: Perception | None
    error: str | None = None
    seconds: float = 0.0
    notes: tuple[str, ...] = ()
    rejected: bool = False  # the error is the input's (a cloud that does not fit), not the pipeline's


class CameraWorker:
    """Runs the RGB-D pipeline on the latest synchronised pair in a thread of its own.

    ``submit`` hands a frame over (beyond ``config.queue`` frames waiting, the oldest is dropped and
    counted in :attr:`dropped`: with the default of 1, a new frame replaces the one waiting); the
    thread calls ``wake`` after each result, which ``results`` then returns, in order.
    Before the first frame the thread warms up (``warmup``): it runs a throwaway pipeline on a
    synthetic frame (a floor seen from 1.2 m), so that loading the pose model, its first inference and
    the segmentation's compiled kernels (some 6 s on the development VM) do not fall on the camera's
    first frames; :attr:`ready` is set and ``wake`` called when it is done. The pipeline itself is
    built when :meth:`prepare` gives the camera's intrinsics (the node calls it on each new
    ``CameraInfo``), or else on the first frame, and again when they change.
    An unexpected exception in the thread is raised again by ``results``; a
    :class:`~deixis.errors.DeixisError` from a frame is that frame's ``error``.
    """

    def __init__(
        self,
        config: CameraConfig,
        model: PointingModel,
        *,
        wake: Callable[[], None],
        gesture: GestureConfig | None = None,
        resolver: ResolverConfig | None = None,
        make_pipeline: Callable[[Intrinsics], RGBDPipeline] | None = None,
        warmup: bool = True,
    ) -> None:
        self.config = config
        self._model = model
        self._gesture = gesture
        self._resolver = resolver
        self._make = make_pipeline if make_pipeline is not None else self._default_pipeline
        self._wake = wake
        self._lock = threading.Condition()
        self._waiting: deque[tuple[RGBDFrame | CloudMessage, Intrinsics | None, str]] = deque()
        #: Where cloud frames' times count from (the first cloud's stamp).
        self._t0_ns: int | None = None
        self._prepare: Intrinsics | None = None
        self._notes: tuple[str, ...] = ()
        self._busy = False
        self._results: deque[CameraResult] = deque()
        self._failure: BaseException | None = None
        self._stop = False
        self._pipeline: RGBDPipeline | None = None
        self._intrinsics: Intrinsics | None = None
        #: Pairs replaced while waiting, the pipeline busy with an earlier one.
        self.dropped = 0
        #: Pairs the pipeline processed.
        self.processed = 0
        #: Set once the warm-up is over (at once without one).
        self.ready = threading.Event()
        #: Seconds the warm-up took.
        self.warmup_seconds = 0.0
        self._warmup = warmup
        self._thread = threading.Thread(target=self._run, name="deixis-camera", daemon=True)
        self._thread.start()

    def _default_pipeline(self, intrinsics: Intrinsics) -> RGBDPipeline:
        from deixis.perception.segment import preset
        from deixis.rgbd.pipeline import RGBDPipeline
        from deixis.rgbd.sources import infer_sensor

        cfg = self.config
        sensor = cfg.sensor if cfg.sensor is not None else infer_sensor(intrinsics)[0]
        pose = cfg.pose_model if cfg.skeleton == "camera" else None
        # threads=False: MediaPipe in this process. The node perceives one frame at a time (nothing to
        # hand the pose worker ahead), and a worker process would be started anew with every pipeline
        # (the warm-up's, then the camera's at its first frame: seconds in which frames pile up).
        return RGBDPipeline(
            intrinsics,
            self._model,
            pose,
            gesture=self._gesture,
            resolver=self._resolver,
            segment=preset(sensor),
            threads=False,
        )

    @property
    def busy(self) -> bool:
        """Whether a pair is being processed or waiting."""
        with self._lock:
            return self._busy or bool(self._waiting)

    def submit(self, frame: RGBDFrame | CloudMessage, intrinsics: Intrinsics | None, frame_id: str) -> None:
        """Hand over one frame; the oldest waiting beyond ``config.queue`` is dropped (:attr:`dropped`).

        A :class:`CloudMessage` is turned into its frame and intrinsics in the thread
        (:func:`frame_from_cloud`: some 0.1 s for 640 x 480 points), the intrinsics kept while
        :func:`same_camera` says they are the camera's; ``intrinsics`` is then ignored.
        """
        with self._lock:
            self._waiting.append((frame, intrinsics, frame_id))
            if len(self._waiting) > self.config.queue:
                self._waiting.popleft()
                self.dropped += 1
            self._lock.notify()

    def prepare(self, intrinsics: Intrinsics) -> None:
        """Build the pipeline for ``intrinsics`` now, before a frame needs it (if none is built for them)."""
        with self._lock:
            self._prepare = intrinsics
            self._lock.notify()

    def results(self) -> list[CameraResult]:
        """The results ready, oldest first; raises what the thread failed with, if it did."""
        with self._lock:
            if self._failure is not None:
                failure, self._failure = self._failure, None
                raise failure
            out = list(self._results)
            self._results.clear()
        return out

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until no pair is waiting or in process (or ``timeout`` s); True if idle."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._lock:
            while self._busy or self._waiting:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return False
                self._lock.wait(left if left is not None else 0.1)
        return True

    def close(self) -> None:
        """Stop the thread (after the frame in hand) and release the pipeline."""
        with self._lock:
            self._stop = True
            self._waiting.clear()
            self._lock.notify_all()
        self._thread.join(timeout=30.0)
        if self._pipeline is not None and not self._thread.is_alive():
            self._pipeline.close()
            self._pipeline = None

    def _warm(self) -> None:
        """Run a throwaway pipeline on a synthetic frame (class docstring)."""
        t0 = time.perf_counter()
        k = Intrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)
        rows = np.arange(k.height, dtype=np.float64)[:, None]
        ray_down = np.maximum((rows - k.cy) / k.fy, 0.0) + 0.35  # a floor 1.2 m below, camera tilted
        depth = np.broadcast_to(np.clip(1200.0 / ray_down, 0, 6000), (k.height, k.width)).astype(np.uint16)
        color = np.full((k.height, k.width, 3), 128, dtype=np.uint8)
        pipeline = self._make(k)
        try:
            pipeline.perceive(RGBDFrame(0.0, color, depth, "warmup"))
        finally:
            pipeline.close()
        self.warmup_seconds = time.perf_counter() - t0

    def _run(self) -> None:
        try:
            if self._warmup:
                self._warm()
            self.ready.set()
            self._wake()
            while True:
                with self._lock:
                    while not self._waiting and self._prepare is None and not self._stop:
                        self._lock.wait()
                    if self._stop:
                        return
                    prepare: Intrinsics | None = None
                    if not self._waiting:
                        prepare, self._prepare = self._prepare, None
                        frame = None
                    else:
                        frame, intrinsics, frame_id = self._waiting.popleft()
                    self._busy = True
                if frame is None:
                    assert prepare is not None
                    notes = self._pipeline_for(prepare)
                    with self._lock:
                        self._busy = False
                        self._notes += notes
                        self._lock.notify_all()
                    continue
                result = self._process(frame, intrinsics, frame_id)
                with self._lock:
                    self._results.append(result)
                    self._busy = False
                    self.processed += 1
                    self._lock.notify_all()
                self._wake()
        except BaseException as err:  # raised again in the node's thread by results()
            with self._lock:
                self._failure = err
                self._busy = False
                self._lock.notify_all()
            self._wake()

    def _pipeline_for(self, intrinsics: Intrinsics) -> tuple[str, ...]:
        """Make sure the pipeline is the one for ``intrinsics``; a note when it had to start again."""
        if self._pipeline is not None and intrinsics == self._intrinsics:
            return ()
        notes: tuple[str, ...] = ()
        if self._pipeline is not None:
            self._pipeline.close()
            notes = (f"the camera's intrinsics changed to {intrinsics}: the pipeline starts again",)
        self._pipeline = None
        self._pipeline = self._make(intrinsics)
        self._intrinsics = intrinsics
        return notes

    def _process(
        self, frame: RGBDFrame | CloudMessage, intrinsics: Intrinsics | None, frame_id: str
    ) -> CameraResult:
        t0 = time.perf_counter()
        if isinstance(frame, CloudMessage):
            cloud = frame
            if self._t0_ns is None:
                self._t0_ns = cloud.stamp_ns
            try:
                frame, fitted, colored = frame_from_cloud(cloud, t0_ns=self._t0_ns)
                if not colored and self.config.skeleton == "camera":
                    raise CameraError(
                        "point cloud without rgb: no colour image to find the person in "
                        "(publish one with rgb, or take the skeletons from TF: --skeleton tf)"
                    )
            except CameraError as err:
                return CameraResult(cloud.stamp_ns, frame_id, None, str(err), rejected=True)
            intrinsics = self._intrinsics if same_camera(self._intrinsics, fitted) else fitted
        assert intrinsics is not None
        stamp = int(frame.name)
        with self._lock:
            earlier, self._notes = self._notes, ()
        notes = earlier + self._pipeline_for(intrinsics)
        assert self._pipeline is not None
        try:
            seen = self._pipeline.perceive(frame)
        except DeixisError as err:
            return CameraResult(stamp, frame_id, None, str(err), time.perf_counter() - t0, notes)
        return CameraResult(stamp, frame_id, seen, None, time.perf_counter() - t0, notes)
