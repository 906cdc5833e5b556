"""Pinhole camera intrinsics, and reading them from JSON.

Pixel convention (OpenCV's): pixel ``(u, v)`` = (column, row) has its *centre* at integer coordinates,
so the ray through pixel centre ``(u, v)`` is ``((u - cx) / fx, (v - cy) / fy, 1)`` in the camera
optical frame (x right, y down, z forward; see :mod:`deixis.geometry`). No lens distortion: the depth
frames this package reads are rectified.

Two JSON forms are read by :func:`load_intrinsics`:

- the simple form ``{"fx": .., "fy": .., "cx": .., "cy": .., "width": .., "height": ..}``;
- Open3D's ``PinholeCameraIntrinsic`` form (what RealSense tools write, e.g. the MIT RGB-D pointing
  frames' ``cam_params_realsense.json``): ``{"width", "height", "intrinsic_matrix": [9 numbers]}``
  with the 3x3 matrix stored **column-major** (``[fx, 0, 0, 0, fy, 0, cx, cy, 1]``). A nested
  ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` list is read row-major, as numpy would.

Decision on a flat list that is row-major after all (``[fx, 0, cx, 0, fy, cy, 0, 0, 1]``): it is
recognised by its zero entries 6-7 and non-zero entries 2 and 5 and read as such, since the other
reading would put ``cx, cy`` in the bottom row of a projection matrix, which is never meant.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError, InputError

__all__ = ["KINECT_V1", "Intrinsics", "load_intrinsics", "save_intrinsics"]


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics: focal lengths and principal point in pixels, image size in pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise InputError(f"intrinsics {name} must be a number, got {value!r:.40}")
            if not math.isfinite(float(value)):
                raise InputError(f"intrinsics {name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.fx <= 0 or self.fy <= 0:
            raise InputError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer, float, np.floating)):
                raise InputError(f"intrinsics {name} must be an integer, got {value!r:.40}")
            if float(value) != int(value) or int(value) <= 0:
                raise InputError(f"intrinsics {name} must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))

    @property
    def shape(self) -> tuple[int, int]:
        """Image shape ``(height, width)``."""
        return (self.height, self.width)

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The 3x3 camera matrix ``K``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_matrix(cls, matrix: ArrayLike, width: int, height: int) -> Intrinsics:
        """From a row-major 3x3 camera matrix (skew must be zero)."""
        k = np.asarray(matrix, dtype=np.float64)
        if k.shape != (3, 3):
            raise InputError(f"expected a 3x3 camera matrix, got shape {k.shape}")
        if abs(k[0, 1]) > 1e-9 or np.any(np.abs(k[2] - (0.0, 0.0, 1.0)) > 1e-9) or abs(k[1, 0]) > 1e-9:
            raise InputError(
                f"not a pinhole camera matrix (need [[fx,0,cx],[0,fy,cy],[0,0,1]]), got {k.tolist()}"
            )
        return cls(float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2]), width, height)

    def scaled(self, factor: float) -> Intrinsics:
        """The intrinsics of the image resized by ``factor`` (pixel-centre convention kept)."""
        if not factor > 0:
            raise InputError(f"scale factor must be positive, got {factor}")
        return Intrinsics(
            self.fx * factor,
            self.fy * factor,
            (self.cx + 0.5) * factor - 0.5,
            (self.cy + 0.5) * factor - 0.5,
            round(self.width * factor),
            round(self.height * factor),
        )

    def pixel_rays(self, pixels: ArrayLike) -> NDArray[np.float64]:
        """Ray directions ``(..., 3)`` with ``z = 1`` through pixels ``(..., 2)`` given as ``(u, v)``."""
        px = np.asarray(pixels, dtype=np.float64)
        if px.ndim == 0 or px.shape[-1] != 2:
            raise InputError(f"expected pixels of shape (..., 2) as (u, v), got {px.shape}")
        out = np.empty((*px.shape[:-1], 3))
        out[..., 0] = (px[..., 0] - self.cx) / self.fx
        out[..., 1] = (px[..., 1] - self.cy) / self.fy
        out[..., 2] = 1.0
        return out

    def project(self, points: ArrayLike) -> NDArray[np.float64]:
        """Pixels ``(..., 2)`` of camera-frame points ``(..., 3)``; NaN for points with ``z <= 0``."""
        p = np.asarray(points, dtype=np.float64)
        if p.ndim == 0 or p.shape[-1] != 3:
            raise InputError(f"expected points of shape (..., 3), got {p.shape}")
        z = np.where(p[..., 2] > 0, p[..., 2], np.nan)
        return np.stack([self.fx * p[..., 0] / z + self.cx, self.fy * p[..., 1] / z + self.cy], axis=-1)

    def to_dict(self) -> dict[str, float | int]:
        """The simple JSON form."""
        return {
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "width": self.width,
            "height": self.height,
        }

    @classmethod
    def from_dict(cls, data: Any, source: str = "intrinsics") -> Intrinsics:
        """Parse either JSON form (see the module docstring); errors start with ``source``."""
        if not isinstance(data, dict):
            raise DataFormatError(f"{source}: expected a JSON object, got {type(data).__name__}")
        try:
            if "intrinsic_matrix" in data:
                return _from_open3d(data, source)
            missing = [k for k in ("fx", "fy", "cx", "cy", "width", "height") if k not in data]
            if missing:
                raise DataFormatError(
                    f"{source}: missing key(s) {', '.join(missing)}; expected fx, fy, cx, cy, width, "
                    f"height or Open3D's width, height, intrinsic_matrix"
                )
            return cls(data["fx"], data["fy"], data["cx"], data["cy"], data["width"], data["height"])
        except DataFormatError:
            raise
        except InputError as err:
            raise DataFormatError(f"{source}: {err}") from err


def _from_open3d(data: dict[str, Any], source: str) -> Intrinsics:
    raw = data["intrinsic_matrix"]
    for key in ("width", "height"):
        if key not in data:
            raise DataFormatError(f"{source}: missing key {key!r} next to 'intrinsic_matrix'")
    try:
        k = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise DataFormatError(f"{source}: 'intrinsic_matrix' must hold 9 numbers, got {raw!r:.60}") from err
    if k.shape == (3, 3):
        matrix = k
    elif k.shape == (9,):
        row_major = k[6] == 0 and k[7] == 0 and (k[2] != 0 or k[5] != 0)
        matrix = k.reshape(3, 3) if row_major else k.reshape(3, 3).T
    else:
        raise DataFormatError(f"{source}: 'intrinsic_matrix' must hold 9 numbers or 3x3, got shape {k.shape}")
    if not np.all(np.isfinite(matrix)):
        raise DataFormatError(f"{source}: 'intrinsic_matrix' has NaN or infinite entries")
    return Intrinsics.from_matrix(matrix, data["width"], data["height"])


#: The Kinect v1 (the paper's sensor) at 640x480, as commonly calibrated.
KINECT_V1 = Intrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)


def load_intrinsics(path: str | os.PathLike[str]) -> Intrinsics:
    """Read intrinsics from a JSON file in either form of the module docstring."""
    p = Path(path)
    if not p.is_file():
        raise DataFormatError(f"{p}: intrinsics file not found")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as err:
        raise DataFormatError(f"{p}: cannot read intrinsics: {err}") from err
    except json.JSONDecodeError as err:
        raise DataFormatError(
            f"{p}: malformed JSON at line {err.lineno} column {err.colno}: {err.msg}"
        ) from err
    return Intrinsics.from_dict(data, source=str(p))


def save_intrinsics(path: str | os.PathLike[str], intrinsics: Intrinsics) -> None:
    """Write the simple JSON form (atomically)."""
    from deixis.outputs import write_json

    write_json(path, intrinsics.to_dict())
