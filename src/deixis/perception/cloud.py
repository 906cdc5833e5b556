"""Depth images to organized point clouds, and reading depth and colour images.

An *organized* cloud has shape ``(height, width, 3)``, float32, metres, in the camera optical frame
(x right, y down, z forward; see :mod:`deixis.geometry` and :mod:`deixis.perception.intrinsics` for the
pixel convention). Pixels without a valid depth are kept, as NaN, so that the cloud stays aligned with
the colour image and neighbours on the grid are neighbours in the image.

Depth input: ``uint16`` in millimetres (the Kinect/RealSense PNG convention; ``0`` = no reading) or
float in metres (``0`` or NaN = no reading). Another scale is given with ``depth_scale`` (metres per
unit).
"""

from __future__ import annotations

import os
import zlib
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError, InputError
from deixis.perception.intrinsics import Intrinsics

__all__ = [
    "MAX_DEPTH",
    "MIN_DEPTH",
    "camera_xy",
    "cloud_from_depth",
    "cloud_from_depth_numpy",
    "depth_z",
    "pixel_points",
    "points_at_pixels",
    "read_color",
    "read_depth",
    "write_color",
    "write_depth",
]

#: Readings outside ``[MIN_DEPTH, MAX_DEPTH]`` metres are treated as invalid by default.
MIN_DEPTH = 0.1
MAX_DEPTH = 10.0


def _scale_for(depth: NDArray[np.generic], depth_scale: float | None) -> float:
    if depth_scale is not None:
        if not (np.isfinite(depth_scale) and depth_scale > 0):
            raise InputError(f"depth_scale must be a positive number, got {depth_scale}")
        return float(depth_scale)
    if np.issubdtype(depth.dtype, np.integer):
        return 0.001
    return 1.0


def _check_depth(depth: ArrayLike, intrinsics: Intrinsics | None) -> NDArray[np.generic]:
    d = np.asarray(depth)
    if d.ndim != 2:
        raise InputError(f"expected a depth image of shape (height, width), got shape {d.shape}")
    if not (np.issubdtype(d.dtype, np.integer) or np.issubdtype(d.dtype, np.floating)):
        raise InputError(f"expected an integer (mm) or float (m) depth image, got dtype {d.dtype}")
    if intrinsics is not None and d.shape != intrinsics.shape:
        raise InputError(
            f"depth image is {d.shape[1]}x{d.shape[0]} but the intrinsics are for "
            f"{intrinsics.width}x{intrinsics.height}"
        )
    return d


def cloud_from_depth(
    depth: ArrayLike,
    intrinsics: Intrinsics,
    *,
    depth_scale: float | None = None,
    min_depth: float = MIN_DEPTH,
    max_depth: float = MAX_DEPTH,
    out: NDArray[np.float32] | None = None,
) -> NDArray[np.float32]:
    """The organized cloud of a depth image (numba kernel).

    Parameters
    ----------
    depth : array-like of shape (height, width)
        ``uint16`` millimetres or float metres (see the module docstring).
    intrinsics : Intrinsics
        Must match the image size.
    depth_scale : float, optional
        Metres per depth unit; default 0.001 for integer images and 1 for float ones.
    min_depth, max_depth : float
        Readings outside this range (metres) become NaN.
    out : ndarray of shape (height, width, 3), float32, optional
        A buffer to reuse from frame to frame.

    Returns
    -------
    ndarray of shape (height, width, 3), float32
        Camera-frame points in metres; NaN where there is no valid reading.
    """
    from deixis.perception import kernels

    d = _check_depth(depth, intrinsics)
    scale = _scale_for(d, depth_scale)
    h, w = d.shape
    if out is None:
        out = np.empty((h, w, 3), dtype=np.float32)
    elif out.shape != (h, w, 3) or out.dtype != np.float32 or not out.flags.c_contiguous:
        raise InputError(f"out must be a C-contiguous float32 array of shape {(h, w, 3)}")
    if d.dtype == np.float16 or not d.flags.c_contiguous:
        d = np.ascontiguousarray(d, dtype=np.float32 if d.dtype == np.float16 else d.dtype)
    kernels.depth_to_cloud(
        d,
        scale,
        intrinsics.fx,
        intrinsics.fy,
        intrinsics.cx,
        intrinsics.cy,
        float(min_depth),
        float(max_depth),
        out.reshape(h * w, 3),
    )
    return out


def cloud_from_depth_numpy(
    depth: ArrayLike,
    intrinsics: Intrinsics,
    *,
    depth_scale: float | None = None,
    min_depth: float = MIN_DEPTH,
    max_depth: float = MAX_DEPTH,
) -> NDArray[np.float32]:
    """The plain numpy reference of :func:`cloud_from_depth`."""
    d = _check_depth(depth, intrinsics)
    z = d.astype(np.float64) * _scale_for(d, depth_scale)
    with np.errstate(invalid="ignore"):
        z = np.where((z >= min_depth) & (z <= max_depth), z, np.nan)
    v, u = np.mgrid[0 : d.shape[0], 0 : d.shape[1]]
    x = z * (u - intrinsics.cx) / intrinsics.fx
    y = z * (v - intrinsics.cy) / intrinsics.fy
    return np.stack([x, y, z], axis=-1).astype(np.float32)


def points_at_pixels(
    depth: NDArray[np.generic],
    pixels: NDArray[np.int64],
    intrinsics: Intrinsics,
    scale: float,
    min_depth: float = MIN_DEPTH,
    max_depth: float = MAX_DEPTH,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The cloud's points at flat ``pixels`` ``(m,)`` of ``depth``, and which of them are valid.

    Bit for bit the float32 values :func:`cloud_from_depth` writes there (the same operations in the same
    order, then rounded to float32), as float64 ``(m, 3)``: RANSAC draws its sample from the depth image
    before the cloud exists. ``depth`` is a checked C-contiguous image, ``scale`` metres per unit.
    """
    k = intrinsics
    return pixel_points(depth, pixels, scale, k.fx, k.fy, k.cx, k.cy, min_depth, max_depth)


def pixel_points(
    depth: NDArray[np.generic],
    pixels: NDArray[np.int64],
    scale: float,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    min_depth: float,
    max_depth: float,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """:func:`points_at_pixels` with the intrinsics as numbers (as the kernels take them)."""
    w = depth.shape[1]
    z, ok = depth_z(depth.reshape(-1)[pixels], scale, min_depth, max_depth)
    x, y = camera_xy(z, (pixels // w).astype(np.float64), (pixels % w).astype(np.float64), fx, fy, cx, cy)
    pts = np.stack([x, y, z], axis=1).astype(np.float32).astype(np.float64)
    return pts, ok


def depth_z(
    values: NDArray[np.generic], scale: float, min_depth: float, max_depth: float
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Float64 depth ``z`` in metres of raw depth ``values`` (``scale`` metres a unit), and which are valid.

    Valid: within ``[min_depth, max_depth]`` (so not NaN); the numba kernels' test, in their order.
    """
    z = scale * values.astype(np.float64)
    with np.errstate(invalid="ignore"):
        ok = (z >= min_depth) & (z <= max_depth)
    return z, ok


def camera_xy(
    z: NDArray[np.float64],
    i: NDArray[np.float64],
    j: NDArray[np.float64],
    fx: float,
    fy: float,
    cx: float,
    cy: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Camera ``x``, ``y`` (float64) of the pixels in row ``i``, column ``j`` at depth ``z``.

    The numba kernels' operations in their order (:mod:`deixis.perception.kernels`), so that numpy's
    clouds are theirs bit for bit.
    """
    return (z * (j - cx)) * (1.0 / fx), ((i - cy) * z) * (1.0 / fy)


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: PNG images with more pixels than this are refused before they are decoded (10000 x 10000).
MAX_IMAGE_PIXELS = 100_000_000


def _png_header(data: bytes, path: Path, what: str) -> tuple[int, int, int, int]:
    """Check a PNG's chunk structure and CRCs without decoding it.

    Returns its ``(width, height, bit depth, colour type)``. A damaged file is refused here, before OpenCV
    (whose libpng would print to stderr).
    """
    pos, header = len(_PNG_SIGNATURE), None
    while pos + 12 <= len(data):
        length = int.from_bytes(data[pos : pos + 4], "big")
        kind = data[pos + 4 : pos + 8]
        end = pos + 12 + length
        if length >= 2**31 or end > len(data):
            raise DataFormatError(f"{path}: truncated or damaged PNG (chunk {kind!r} at byte {pos})")
        if zlib.crc32(data[pos + 4 : end - 4]) != int.from_bytes(data[end - 4 : end], "big"):
            raise DataFormatError(f"{path}: damaged PNG (chunk {kind!r} at byte {pos} fails its CRC)")
        if header is None:
            if kind != b"IHDR" or length != 13:
                raise DataFormatError(f"{path}: damaged PNG (no IHDR chunk first)")
            width, height = (
                int.from_bytes(data[pos + 8 : pos + 12], "big"),
                int.from_bytes(data[pos + 12 : pos + 16], "big"),
            )
            header = (width, height, data[pos + 16], data[pos + 17])
            if not (width > 0 and height > 0 and width * height <= MAX_IMAGE_PIXELS):
                raise DataFormatError(
                    f"{path}: a {width}x{height} PNG {what} image; at most {MAX_IMAGE_PIXELS} pixels are read"
                )
        if kind == b"IEND":
            return header
        pos = end
    raise DataFormatError(f"{path}: truncated PNG (no IEND chunk)")


def _imread(path: str | os.PathLike[str], what: str, shape: tuple[int, int] | None = None) -> Any:
    import cv2

    p = Path(path)
    if p.is_dir():
        raise DataFormatError(f"{p}: is a folder, expected a PNG {what} image")
    if not p.is_file():
        raise DataFormatError(f"{p}: {what} image not found")
    try:
        data = p.read_bytes()
    except OSError as err:
        raise DataFormatError(f"{p}: cannot read: {err.strerror or err}") from err
    if data.startswith(_PNG_SIGNATURE):
        width, height, _, _ = _png_header(data, p, what)
        if shape is not None and (height, width) != tuple(shape):
            raise DataFormatError(f"{p}: {what} image is {width}x{height}, expected {shape[1]}x{shape[0]}")
    elif what == "depth":
        raise DataFormatError(f"{p}: not a PNG file (expected a 16-bit PNG depth image)")
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if image is None:
        raise DataFormatError(f"{p}: not a readable image file (expected a PNG {what} image)")
    return image


def read_depth(path: str | os.PathLike[str], *, shape: tuple[int, int] | None = None) -> NDArray[np.uint16]:
    """Read a 16-bit single-channel depth PNG (millimetres); ``shape`` = expected ``(height, width)``."""
    image = _imread(path, "depth", shape)
    if image.dtype != np.uint16 or image.ndim != 2:
        channels = 1 if image.ndim == 2 else image.shape[2]
        raise DataFormatError(
            f"{path}: expected a 16-bit single-channel depth PNG (millimetres), got {image.dtype} with "
            f"{channels} channel(s)"
        )
    if shape is not None and image.shape != tuple(shape):
        raise DataFormatError(
            f"{path}: depth image is {image.shape[1]}x{image.shape[0]}, expected {shape[1]}x{shape[0]}"
        )
    out: NDArray[np.uint16] = image.astype(np.uint16, copy=False)
    return out


def read_color(path: str | os.PathLike[str], *, shape: tuple[int, int] | None = None) -> NDArray[np.uint8]:
    """Read an 8-bit colour image as RGB ``(height, width, 3)`` (grey images are expanded)."""
    import cv2

    image = _imread(path, "colour", shape)
    if image.dtype != np.uint8:
        raise DataFormatError(f"{path}: expected an 8-bit colour image, got {image.dtype}")
    if image.ndim == 2:
        rgb = np.repeat(image[:, :, None], 3, axis=2)
    elif image.shape[2] == 3:
        rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    elif image.shape[2] == 4:
        rgb = cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    else:
        raise DataFormatError(f"{path}: expected 1, 3 or 4 channels, got {image.shape[2]}")
    if shape is not None and rgb.shape[:2] != tuple(shape):
        raise DataFormatError(
            f"{path}: colour image is {rgb.shape[1]}x{rgb.shape[0]}, expected {shape[1]}x{shape[0]}"
        )
    return np.ascontiguousarray(rgb)


def _imwrite(path: str | os.PathLike[str], image: Any) -> None:
    import cv2

    from deixis.outputs import write_bytes

    ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise InputError(f"{path}: could not encode the image as PNG")
    write_bytes(path, buf.tobytes())


def write_depth(path: str | os.PathLike[str], depth: ArrayLike) -> None:
    """Write a ``uint16`` millimetre depth image as a 16-bit PNG (atomically)."""
    d = np.asarray(depth)
    if d.ndim != 2 or d.dtype != np.uint16:
        raise InputError(f"expected a uint16 depth image of shape (height, width), got {d.dtype} {d.shape}")
    _imwrite(path, d)


def write_color(path: str | os.PathLike[str], color: ArrayLike) -> None:
    """Write an RGB ``uint8`` image ``(height, width, 3)`` as PNG (atomically)."""
    import cv2

    c = np.asarray(color)
    if c.ndim != 3 or c.shape[2] != 3 or c.dtype != np.uint8:
        raise InputError(f"expected an RGB uint8 image of shape (height, width, 3), got {c.dtype} {c.shape}")
    _imwrite(path, cv2.cvtColor(np.ascontiguousarray(c), cv2.COLOR_RGB2BGR))
