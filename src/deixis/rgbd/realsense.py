"""A live Intel RealSense camera as an RGB-D source (``deixis run --camera realsense``; ``deixis[camera]``).

:func:`open_camera` starts a ``pyrealsense2`` pipeline with a 16-bit depth stream and an RGB colour
stream, aligns every depth frame to the colour camera (``rs.align``), and yields an
:class:`~deixis.rgbd.sources.RGBDSource` whose intrinsics are the colour stream's own and whose depth is
in millimetres (``uint16``) when the device's depth scale is 1 mm, as on the D400 series, and in metres
(``float32``) otherwise. Frame times are the device's colour timestamps, in seconds from the first frame;
frame names count from ``000000``. The source never ends by itself: stop it with Ctrl-C (or SIGTERM),
or pass ``max_frames`` to :func:`deixis.rgbd.run.run_pipeline`.

``device`` runs the same code on a device object the caller made, e.g. an ``rs.software_device`` fed with
recorded frames: the tests inject the real RGB-D sequence that way, since no camera is attached to CI.

Loading the SDK
    The ``pyrealsense2`` wheel links ``libusb-1.0.so.0`` without shipping it. Where the system has
    none, :func:`load_pyrealsense2` first loads the copy of the ``libusb-package`` wheel (globally,
    so the SDK's own reference resolves to it); where the system has one, it is used as it is.
"""

from __future__ import annotations

import contextlib
import ctypes
import time
from collections.abc import Iterator
from typing import Any

import numpy as np

from deixis.errors import DataFormatError, InputError, MissingDependencyError
from deixis.perception.intrinsics import Intrinsics
from deixis.rgbd.sources import RGBDFrame, RGBDSource

__all__ = ["load_pyrealsense2", "open_camera"]

_INSTALL = "pip install 'deixis[camera]'"


def _libusb_present() -> bool:
    try:
        ctypes.CDLL("libusb-1.0.so.0")
    except OSError:
        return False
    return True


def load_pyrealsense2() -> Any:
    """The ``pyrealsense2`` module, with libusb from ``libusb-package`` loaded first if the system lacks it.

    Raises :class:`~deixis.errors.MissingDependencyError` when the SDK is not installed or cannot load.
    """
    try:
        import pyrealsense2 as rs

        return rs
    except ImportError as err:
        if "libusb" not in str(err) or _libusb_present():
            raise MissingDependencyError(f"RealSense cameras need pyrealsense2: {_INSTALL} ({err})") from err
    try:
        import libusb_package
    except ImportError as err:
        raise MissingDependencyError(
            f"pyrealsense2 needs libusb-1.0, which this system lacks: {_INSTALL} (installs libusb-package)"
        ) from err
    library = libusb_package.get_library_path()
    if library is None:
        raise MissingDependencyError("libusb-package has no libusb-1.0 library for this platform")
    try:
        ctypes.CDLL(str(library), mode=ctypes.RTLD_GLOBAL)
        import pyrealsense2 as rs
    except (OSError, ImportError) as err:
        raise MissingDependencyError(f"pyrealsense2 cannot load ({err})") from err
    return rs


def _intrinsics(rs: Any, profile: Any) -> Intrinsics:
    i = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
    return Intrinsics(float(i.fx), float(i.fy), float(i.ppx), float(i.ppy), int(i.width), int(i.height))


def _describe(rs: Any, device: Any) -> str:
    def info(key: Any) -> str:
        try:
            return str(device.get_info(key)) if device.supports(key) else "?"
        except RuntimeError:
            return "?"

    return f"{info(rs.camera_info.name)} {info(rs.camera_info.serial_number)}"


@contextlib.contextmanager
def open_camera(
    *,
    width: int = 640,
    height: int = 480,
    fps: int = 30,
    serial: str | None = None,
    device: Any | None = None,
    timeout: float = 5.0,
) -> Iterator[RGBDSource]:
    """A running RealSense camera as an endless :class:`~deixis.rgbd.sources.RGBDSource` (module docstring).

    Parameters
    ----------
    width, height, fps : int
        The stream profile asked of both streams.
    serial : str, optional
        The camera's serial number (default: the first camera found).
    device : pyrealsense2 device, optional
        Stream from this device object instead (a ``software_device`` in tests).
    timeout : float
        Seconds without a frame after which reading fails with :class:`~deixis.errors.DataFormatError`.

    The camera stops when the ``with`` block ends.
    """
    if not (width > 0 and height > 0 and fps > 0 and timeout > 0):
        raise InputError(
            f"camera size, rate and timeout must be positive, got {width}x{height} {fps} Hz {timeout} s"
        )
    rs = load_pyrealsense2()
    pipe = rs.pipeline()
    config = rs.config()
    if device is not None:
        pipe.set_device(device)
    elif serial is not None:
        config.enable_device(serial)
    config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
    config.enable_stream(rs.stream.color, width, height, rs.format.rgb8, fps)
    try:
        profile = pipe.start(config)
    except RuntimeError as err:
        which = f"RealSense {serial}" if serial is not None else "a RealSense camera"
        raise InputError(f"cannot start {which} with {width}x{height} at {fps} Hz: {err}") from None
    try:
        dev = profile.get_device()
        scale = float(dev.first_depth_sensor().get_depth_scale())
        if not (np.isfinite(scale) and scale > 0):
            raise DataFormatError(f"RealSense {_describe(rs, dev)}: depth scale {scale} is not a length")
        k = _intrinsics(rs, profile)
        millimetres = abs(scale - 0.001) < 1e-7
        align = rs.align(rs.stream.color)
        name = _describe(rs, dev)
        wait_ms = 100

        def frames() -> Iterator[RGBDFrame]:
            t0: float | None = None
            last = -np.inf
            count = 0
            waited = time.monotonic()
            while True:
                ok, frameset = pipe.try_wait_for_frames(wait_ms)
                if not ok:
                    if time.monotonic() - waited > timeout:
                        raise DataFormatError(f"RealSense {name}: no frames for {timeout:g} s")
                    continue
                waited = time.monotonic()
                aligned = align.process(frameset)
                color, depth = aligned.get_color_frame(), aligned.get_depth_frame()
                if not color or not depth:
                    continue
                stamp = float(color.get_timestamp()) / 1000.0
                t0 = stamp if t0 is None else t0
                t = stamp - t0
                if t <= last:
                    continue
                last = t
                c = np.array(np.asanyarray(color.get_data()), dtype=np.uint8, copy=True)
                raw = np.asanyarray(depth.get_data())
                d = (
                    np.array(raw, dtype=np.uint16, copy=True)
                    if millimetres
                    else (raw.astype(np.float32) * np.float32(scale))
                )
                if c.shape != (*k.shape, 3) or d.shape != k.shape:
                    raise DataFormatError(
                        f"RealSense {name}: colour {c.shape} and aligned depth {d.shape} are not {k.shape}"
                    )
                yield RGBDFrame(t, c, d, f"{count:06d}")
                count += 1

        notes = (f"RealSense {name}: {width}x{height} at {fps} Hz, depth scale {scale * 1000:g} mm",)
        yield RGBDSource(k, frames(), None, f"RealSense {name}", notes, sensor="realsense")
    finally:
        pipe.stop()
