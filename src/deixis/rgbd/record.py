"""Writing RGB-D frames in the folder layout :func:`deixis.rgbd.sources.open_rgbd` reads.

:func:`record_folder` is ``deixis run --record DIR``: ``color/<name>.png`` (8-bit RGB),
``depth/<name>.png`` (16-bit millimetres), ``times.csv`` (``name,t``) and ``intrinsics.json``. The
folder is staged (:func:`deixis.outputs.staged_directory`): it appears whole when the recording ends,
and an interrupted one leaves nothing behind.

PNGs are written at zlib level 1 (:data:`PNG_LEVEL`), not 9: a 640 x 480 colour frame of the real
sequence then takes tens of milliseconds instead of hundreds, for a file about a tenth larger
(``docs/RGBD.md`` has the measurement), and a recorder or an annotator has one frame period, 33 ms
at 30 Hz, for everything.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from deixis.errors import InputError
from deixis.outputs import staged_directory, write_bytes, write_text
from deixis.perception.intrinsics import Intrinsics, save_intrinsics
from deixis.rgbd.sources import RGBDFrame

__all__ = ["PNG_LEVEL", "FolderRecorder", "record_folder", "write_png"]

#: zlib compression level of the PNGs deixis writes while a stream runs (0-9; see the module docstring).
PNG_LEVEL = 1


def write_png(path: str | os.PathLike[str], image: ArrayLike, *, level: int = PNG_LEVEL) -> None:
    """Write an RGB ``uint8`` ``(h, w, 3)`` or a ``uint16`` ``(h, w)`` image as PNG, atomically."""
    import cv2

    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8:
        img = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2BGR)
    elif not (img.ndim == 2 and img.dtype == np.uint16):
        raise InputError(f"expected RGB uint8 (h, w, 3) or uint16 (h, w) pixels, got {img.dtype} {img.shape}")
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, int(level)])
    if not ok:
        raise InputError(f"{path}: could not encode the image as PNG")
    write_bytes(path, buf.tobytes())


def _millimetres(depth: ArrayLike) -> Any:
    d = np.asarray(depth)
    if d.dtype == np.uint16:
        return d
    mm = np.nan_to_num(np.asarray(d, dtype=np.float64) * 1000.0, nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(np.rint(mm), 0, 65535).astype(np.uint16)


class FolderRecorder:
    """Frames written into a staged folder; made by :func:`record_folder`."""

    def __init__(self, stage: Path) -> None:
        self._stage = stage
        self._times: list[str] = []
        (stage / "color").mkdir()
        (stage / "depth").mkdir()

    def add(self, frame: RGBDFrame) -> None:
        """Write one frame (its depth as 16-bit millimetres)."""
        write_png(self._stage / "color" / f"{frame.name}.png", frame.color)
        write_png(self._stage / "depth" / f"{frame.name}.png", _millimetres(frame.depth))
        self._times.append(f"{frame.name},{frame.time!r}\n")

    @property
    def n_frames(self) -> int:
        """Frames written so far."""
        return len(self._times)

    def _finish(self, intrinsics: Intrinsics) -> None:
        write_text(self._stage / "times.csv", "name,t\n" + "".join(self._times))
        save_intrinsics(self._stage / "intrinsics.json", intrinsics)


@contextlib.contextmanager
def record_folder(folder: str | os.PathLike[str], intrinsics: Intrinsics) -> Iterator[FolderRecorder]:
    """A :class:`FolderRecorder` into ``folder`` (module docstring), which appears when the block ends.

    ``intrinsics`` is written as ``intrinsics.json``; an existing ``folder`` is replaced only if it is
    an earlier recording (:func:`deixis.outputs.staged_directory`).
    """
    with staged_directory(folder, names=("color", "depth", "times.csv", "intrinsics.json")) as stage:
        recorder = FolderRecorder(stage)
        yield recorder
        recorder._finish(intrinsics)
