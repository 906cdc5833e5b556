"""RGB-D frame sources: a folder of aligned colour/depth PNGs, or a ROS bag with image topics.

Folder layout (the one of the public RGB-D pointing frames, and what ``deixis`` writes)::

    FOLDER/color/<name>.png     8-bit colour
    FOLDER/depth/<name>.png     16-bit depth in millimetres, aligned to colour
    FOLDER/*.json               intrinsics (see :func:`deixis.perception.intrinsics.load_intrinsics`),
                                found automatically when there is exactly one JSON file
    FOLDER/times.csv            optional ``name,t`` (seconds); else frames are ``1 / fps`` apart

Without ``times.csv`` a frame's time comes from its *name* when every name is a number (frame
``00012`` is at ``12 / fps`` seconds, so a missing frame leaves a gap instead of shifting every later
time) and from its position otherwise; :attr:`RGBDSource.notes` says which rate was assumed.

Bags: ``sensor_msgs/msg/Image`` colour (``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8``) and depth
(``16UC1`` millimetres, ``32FC1`` metres) topics, aligned, with ``sensor_msgs/msg/CameraInfo`` for the
intrinsics; each depth image is paired with the colour image nearest in time (within ``max_skew``).

A damaged input (a ``times.csv`` that is not text or has a bad number, a PNG that fails its checksums,
a bag rosbags cannot read) is one :class:`~deixis.errors.DataFormatError` naming the file. With
``skip_bad=True`` a frame that cannot be read is skipped instead and its error kept in
:attr:`RGBDSource.skipped` (the run goes on; the caller reports the count).

:func:`infer_sensor` picks the segmentation preset of :data:`deixis.perception.segment.PRESETS` that
fits a camera's intrinsics, for a caller given no ``--sensor``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deixis.errors import DataFormatError, InputError
from deixis.parsing import csv_rows, read_text, strict_float
from deixis.perception.intrinsics import MAX_IMAGE_SIZE, Intrinsics

__all__ = ["IMAGE_ENCODINGS", "RGBDFrame", "RGBDSource", "image_pixels", "infer_sensor", "open_rgbd"]


@dataclass(frozen=True)
class RGBDFrame:
    """One aligned pair: ``color`` RGB ``(h, w, 3)`` uint8, ``depth`` ``(h, w)`` uint16 mm or float32 m."""

    time: float
    color: NDArray[np.uint8]
    depth: NDArray[Any]
    name: str


@dataclass(frozen=True)
class RGBDSource:
    """Frames and the camera they come from; iterate :attr:`frames` once.

    Attributes
    ----------
    intrinsics : Intrinsics
        The colour camera's (depth is aligned to it).
    frames : iterator of RGBDFrame
        The frames, in time order.
    n_frames : int or None
        How many frames there are (None for a live camera).
    description : str
        What the source is, for a progress bar.
    notes : tuple of str
        What was assumed in reading it (a frame rate without timestamps, gaps in the frame numbers).
    skipped : list of str
        With ``skip_bad``: one error message per frame skipped so far (filled while iterating).
    sensor : str or None
        The segmentation preset the source knows it needs (a live camera knows its kind), else None.
    """

    intrinsics: Intrinsics
    frames: Iterator[RGBDFrame]
    n_frames: int | None
    description: str
    notes: tuple[str, ...] = ()
    skipped: list[str] = field(default_factory=list)
    sensor: str | None = None


#: Kinect v1's colour (525 px) and depth (about 575-585 px) focal lengths at 640 x 480.
_KINECT_FOCALS = (525.0, 580.0)


def infer_sensor(intrinsics: Intrinsics) -> tuple[str, str]:
    """The segmentation preset for a camera with ``intrinsics``, and why (for a run without ``--sensor``).

    ``kinect`` when the focal length, scaled to 640 pixels wide, is within 3% of a Kinect v1's colour
    (525 px) or depth (580 px) camera; ``realsense`` (the preset of current RGB-D cameras, whose depth
    is smoother but bumpier than the Kinect v1's) for every other camera.
    """
    f = float(np.sqrt(intrinsics.fx * intrinsics.fy)) * 640.0 / intrinsics.width
    size = f"{intrinsics.width}x{intrinsics.height}"
    for kinect in _KINECT_FOCALS:
        if abs(f - kinect) <= 0.03 * kinect:
            return "kinect", f"a focal length of {f:.0f} px at 640 wide ({size}) is a Kinect v1's"
    return "realsense", (
        f"a focal length of {f:.0f} px at 640 wide ({size}) is not a Kinect v1's (525 or 580 px)"
    )


def _find_intrinsics(folder: Path) -> Path:
    found = sorted(folder.glob("*.json"))
    if len(found) != 1:
        raise DataFormatError(
            f"{folder}: expected exactly one intrinsics JSON file beside color/ and depth/, found "
            f"{len(found)}; pass --intrinsics"
        )
    return found[0]


def _read_times(path: Path) -> dict[str, float]:
    """``times.csv``: frame name -> seconds (finite), each name once."""
    records = csv_rows(read_text(path, what="times.csv file"), source=str(path))
    if not records or [c.strip().lower() for c in records[0][1]] != ["name", "t"]:
        raise DataFormatError(f"{path}: expected a header 'name,t'")
    out: dict[str, float] = {}
    for line, cells in records[1:]:
        if len(cells) != 2:
            raise DataFormatError(
                f"{path}: line {line}: expected name,t with t in seconds, got {len(cells)} fields"
            )
        name = cells[0].strip()
        try:
            t = strict_float(cells[1])
        except ValueError:
            raise DataFormatError(f"{path}: line {line}: t is not a number: {cells[1][:40]!r}") from None
        if not np.isfinite(t):
            raise DataFormatError(f"{path}: line {line}: t must be a finite number of seconds, got {t!r}")
        if name in out:
            raise DataFormatError(f"{path}: line {line}: frame {name[:40]!r} appears twice")
        out[name] = t
    return out


_NUMBER = re.compile(r"\d+", re.ASCII)


def _reader(skip_bad: bool, skipped: list[str]) -> Callable[[Callable[[], RGBDFrame]], RGBDFrame | None]:
    """Call a frame reader; with ``skip_bad``, a :class:`DataFormatError` is kept and gives None."""

    def read(make: Callable[[], RGBDFrame]) -> RGBDFrame | None:
        try:
            return make()
        except DataFormatError as err:
            if not skip_bad:
                raise
            skipped.append(str(err))
            return None

    return read


def _folder(folder: Path, intrinsics: Intrinsics | None, fps: float | None, skip_bad: bool) -> RGBDSource:
    from deixis.perception.cloud import read_color, read_depth
    from deixis.perception.intrinsics import load_intrinsics

    color_dir, depth_dir = folder / "color", folder / "depth"
    if not (color_dir.is_dir() and depth_dir.is_dir()):
        raise DataFormatError(f"{folder}: expected sub-folders color/ and depth/ of PNG images")
    names = sorted(p.stem for p in color_dir.glob("*.png"))
    missing = [n for n in names if not (depth_dir / f"{n}.png").exists()]
    if missing and not skip_bad:
        raise DataFormatError(f"{depth_dir}: no depth image for colour frame {missing[0]!r}")
    if not names:
        raise DataFormatError(f"{color_dir}: no PNG frames")
    k = intrinsics if intrinsics is not None else load_intrinsics(_find_intrinsics(folder))
    times_path = folder / "times.csv"
    times = _read_times(times_path) if times_path.exists() else None
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be positive, got {fps}")
    notes: list[str] = []
    numbered = all(_NUMBER.fullmatch(n) for n in names)
    if numbered:
        names.sort(key=int)
    if times is None:
        rate = fps if fps is not None else 30.0
        told = "--fps" if fps is not None else "the default, --fps"
        by = "their numbers" if numbered else "their order"
        notes.append(
            f"{folder}: no times.csv: frames taken {1 / rate:.4g} s apart ({told} {rate:g}) by {by}; "
            "a wrong rate changes which holds are gestures"
        )
        if numbered:
            first = int(names[0])
            gaps = int(names[-1]) - first + 1 - len(names)
            if gaps:
                notes.append(
                    f"{color_dir}: {gaps} frame number(s) missing between {names[0]} and {names[-1]}"
                )
        start = int(names[0]) if numbered else 0
        clock = {n: ((int(n) if numbered else i) - start) / rate for i, n in enumerate(names)}
    skipped: list[str] = []
    read = _reader(skip_bad, skipped)

    def frames() -> Iterator[RGBDFrame]:
        last = -np.inf
        for name in names:
            t = times.get(name, np.nan) if times is not None else clock[name]

            def make(name: str = name, t: float = t, last: float = last) -> RGBDFrame:
                if not np.isfinite(t) or t <= last:
                    raise DataFormatError(f"{times_path}: frame {name!r}: time missing or not increasing")
                if not (depth_dir / f"{name}.png").exists():
                    raise DataFormatError(f"{depth_dir}: no depth image for colour frame {name!r}")
                return RGBDFrame(
                    float(t),
                    read_color(color_dir / f"{name}.png", shape=k.shape),
                    read_depth(depth_dir / f"{name}.png", shape=k.shape),
                    name,
                )

            frame = read(make)
            if frame is not None:
                last = frame.time
                yield frame

    return RGBDSource(k, frames(), len(names), f"{folder} ({len(names)} frames)", tuple(notes), skipped)


#: ``sensor_msgs/Image`` encodings :func:`image_pixels` reads: dtype and channels.
IMAGE_ENCODINGS: dict[str, tuple[type[np.generic], int]] = {
    "rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3), "rgba8": (np.uint8, 4), "bgra8": (np.uint8, 4),
    "mono8": (np.uint8, 1), "16uc1": (np.uint16, 1), "mono16": (np.uint16, 1), "32fc1": (np.float32, 1),
}  # fmt: skip


def image_pixels(
    encoding: str, height: int, width: int, step: int, data: Any, *, bigendian: bool = False
) -> NDArray[Any]:
    """The pixels of a ``sensor_msgs/Image``: colour as RGB ``(h, w, 3)`` uint8, depth as ``(h, w)``.

    ``encoding`` is one of :data:`IMAGE_ENCODINGS` (any case): colour ``rgb8``, ``bgr8``, ``rgba8``,
    ``bgra8``, ``mono8`` (made RGB), depth ``16UC1``/``mono16`` (uint16, millimetres) or ``32FC1``
    (float32, metres). ``data`` holds ``height`` rows of ``step`` bytes (bytes-like; only the first
    ``height * step`` are read). Raises :class:`~deixis.errors.InputError` naming what does not fit:
    an unknown encoding, a size beyond ``MAX_IMAGE_SIZE`` pixels a side, a ``step`` shorter than a row,
    data shorter than ``height * step``.
    """
    enc = str(encoding).lower()
    h, w, step = int(height), int(width), int(step)
    if not (0 < h <= MAX_IMAGE_SIZE and 0 < w <= MAX_IMAGE_SIZE and 0 < step <= 16 * MAX_IMAGE_SIZE):
        raise InputError(f"image of {w}x{h} pixels, step {step}, is not an image")
    if enc not in IMAGE_ENCODINGS:
        raise InputError(
            f"unsupported image encoding {str(encoding)[:40]!r} "
            f"(expected one of {', '.join(IMAGE_ENCODINGS)})"
        )
    dtype, ch = IMAGE_ENCODINGS[enc]
    itemsize = np.dtype(dtype).itemsize
    if step < w * ch * itemsize:
        raise InputError(
            f"image step {step} is shorter than a row of {w} {enc} pixels ({w * ch * itemsize} bytes)"
        )
    buf = np.frombuffer(data, dtype=np.uint8)
    if buf.size < h * step:
        raise InputError(f"image data of {buf.size} bytes is shorter than height x step = {h * step}")
    rows = buf[: h * step].reshape(h, step)[:, : w * ch * itemsize]
    arr = rows.copy().view(np.dtype(dtype).newbyteorder(">" if bigendian else "<")).reshape(h, w, ch)
    arr = arr.astype(dtype)
    if enc in ("bgr8", "bgra8"):
        arr = arr[:, :, 2::-1] if enc == "bgr8" else arr[:, :, [2, 1, 0]]
    elif enc == "rgba8":
        arr = arr[:, :, :3]
    elif enc == "mono8":
        arr = np.repeat(arr, 3, axis=2)
    return np.ascontiguousarray(arr[:, :, 0] if ch == 1 and dtype != np.uint8 else arr)


def _image_array(msg: Any, path: Path, topic: str) -> NDArray[Any]:
    try:
        enc = str(msg.encoding)
        h, w, step = int(msg.height), int(msg.width), int(msg.step)
        data = bytes(msg.data)
        big = bool(getattr(msg, "is_bigendian", 0))
    except (AttributeError, TypeError, ValueError) as err:  # a bag whose Image is not sensor_msgs/Image
        raise DataFormatError(f"{path}: topic {topic}: not a usable Image message ({err})") from None
    try:
        return image_pixels(enc, h, w, step, data, bigendian=big)
    except InputError as err:
        raise DataFormatError(f"{path}: topic {topic}: {err}") from None


def _camera_info(msg: Any, path: Path, topic: str) -> Intrinsics:
    try:
        k = np.asarray(msg.k, dtype=np.float64).reshape(3, 3)
        return Intrinsics.from_matrix(k, int(msg.width), int(msg.height))
    except (AttributeError, TypeError, ValueError) as err:  # a bag whose CameraInfo is not CameraInfo
        raise DataFormatError(f"{path}: topic {topic}: not a usable CameraInfo ({err})") from None


def _bag(
    path: Path,
    color_topic: str | None,
    depth_topic: str | None,
    intrinsics: Intrinsics | None,
    max_skew: float,
    skip_bad: bool,
) -> RGBDSource:
    from deixis.skeleton.readers.rosbag import bag_messages, open_bag

    reader = open_bag(path)
    try:
        images = {c.topic: c for c in reader.connections if c.msgtype == "sensor_msgs/msg/Image"}
        infos = [c for c in reader.connections if c.msgtype == "sensor_msgs/msg/CameraInfo"]

        def pick(topic: str | None, words: tuple[str, ...], what: str) -> str:
            if topic is not None:
                if topic not in images:
                    raise DataFormatError(
                        f"{path}: no Image topic {topic!r} (have: {', '.join(images) or 'none'})"
                    )
                return str(topic)
            hits = [t for t in images if any(w in t.lower() for w in words)]
            if what == "color":  # "aligned_depth_to_color" names a depth topic
                hits = [t for t in hits if "depth" not in t.lower()]
            if len(hits) != 1:
                raise DataFormatError(
                    f"{path}: cannot tell the {what} topic among {', '.join(images) or 'no Image topics'}; "
                    f"pass --{what}-topic"
                )
            return str(hits[0])

        ctopic = pick(color_topic, ("color", "rgb", "colour"), "color")
        dtopic = pick(depth_topic, ("depth",), "depth")
        k = intrinsics
        if k is None and infos:
            for conn, _, info in bag_messages(reader, infos, path):
                k = _camera_info(info, path, conn.topic)
                if "depth" in conn.topic and "aligned" not in conn.topic:
                    continue
                break
        if k is None:
            raise DataFormatError(f"{path}: no sensor_msgs/CameraInfo topic; pass --intrinsics")
        colors: list[tuple[float, Any]] = []
        depths: list[tuple[float, Any]] = []
        conns = [images[ctopic], images[dtopic]]
        for conn, stamp, msg in bag_messages(reader, conns, path):
            try:
                t = float(msg.header.stamp.sec) + 1e-9 * float(msg.header.stamp.nanosec) or stamp * 1e-9
            except (AttributeError, TypeError, ValueError) as err:
                raise DataFormatError(
                    f"{path}: topic {conn.topic}: an Image without a header stamp ({err})"
                ) from None
            (colors if conn.topic == ctopic else depths).append((t, msg))
    finally:
        reader.close()
    if not colors or not depths:
        raise DataFormatError(f"{path}: topics {ctopic} and {dtopic} need at least one image each")
    ctimes = np.array([t for t, _ in colors])
    pairs = []
    for t, dmsg in depths:
        i = int(np.argmin(np.abs(ctimes - t)))
        if abs(ctimes[i] - t) <= max_skew:
            pairs.append((t, colors[i][1], dmsg))
    t0 = pairs[0][0] if pairs else 0.0
    shape = k.shape

    skipped: list[str] = []
    read = _reader(skip_bad, skipped)

    def frames() -> Iterator[RGBDFrame]:
        last = -np.inf
        for j, (t, cmsg, dmsg) in enumerate(pairs):
            if t <= last:
                continue
            last = t

            def make(j: int = j, t: float = t, cmsg: Any = cmsg, dmsg: Any = dmsg) -> RGBDFrame:
                color = _image_array(cmsg, path, ctopic)
                depth = _image_array(dmsg, path, dtopic)
                if color.shape[:2] != shape or depth.shape != shape:
                    raise DataFormatError(
                        f"{path}: frame {j}: colour {color.shape[:2]} and depth {depth.shape} must both be "
                        f"{shape} (aligned depth)"
                    )
                return RGBDFrame(t - t0, color, depth, f"{j:06d}")

            frame = read(make)
            if frame is not None:
                yield frame

    description = f"{path} ({ctopic} + {dtopic}, {len(pairs)} pairs)"
    return RGBDSource(k, frames(), len(pairs), description, skipped=skipped)


def open_rgbd(
    source: str | os.PathLike[str],
    *,
    intrinsics: Intrinsics | None = None,
    fps: float | None = None,
    color_topic: str | None = None,
    depth_topic: str | None = None,
    max_skew: float = 0.02,
    skip_bad: bool = False,
) -> RGBDSource:
    """Open a folder of PNG pairs or a ROS bag (``.bag``, ``.db3``, ``.mcap`` or a ROS 2 bag folder).

    ``fps`` is the frame rate of a folder without ``times.csv`` (default 30, said in
    :attr:`RGBDSource.notes`); ``skip_bad`` skips frames that cannot be read (module docstring).
    """
    path = Path(source)
    if not path.exists():
        raise DataFormatError(f"{path}: no such file or folder")
    is_bag = path.suffix.lower() in (".bag", ".db3", ".mcap") or (
        path.is_dir() and (path / "metadata.yaml").exists()
    )
    if is_bag:
        return _bag(path, color_topic, depth_topic, intrinsics, max_skew, skip_bad)
    if path.is_dir():
        return _folder(path, intrinsics, fps, skip_bad)
    raise DataFormatError(f"{path}: expected a folder with color/ and depth/, or a ROS bag")
