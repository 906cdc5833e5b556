"""Lifting 2D landmarks to 3D joints with an aligned depth image.

For each landmark the depth is read in a small window around its pixel: the ``percentile``-th (default 25th)
of the valid depths, which prefers the body in front over background bleeding in at silhouette edges. The
point is back-projected through the pinhole intrinsics and pushed ``surface_offset`` metres further
along its pixel ray, since a joint centre lies behind the skin the camera sees. Landmarks without valid
depth, or outside the image, get confidence 0 and NaN positions. The result is in the camera's optical
frame (x right, y down, z forward; see :mod:`deixis.geometry`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError

__all__ = ["lift_landmarks"]


def lift_landmarks(
    pixels: ArrayLike,
    confidence: ArrayLike,
    depth_m: ArrayLike,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    *,
    window: int = 3,
    percentile: float = 25.0,
    surface_offset: float = 0.02,
    max_depth: float = 10.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """3D positions ``(n, 3)`` (camera frame, metres) and confidences ``(n,)`` of ``n`` landmarks.

    ``pixels`` is ``(n, 2)`` as (u, v); ``depth_m`` a float depth image in metres (0 or NaN = invalid).
    ``window`` is the half-size of the square window read around each pixel.
    """
    px = np.asarray(pixels, dtype=np.float64)
    conf = np.asarray(confidence, dtype=np.float64).copy()
    depth = np.asarray(depth_m, dtype=np.float64)
    if px.ndim != 2 or px.shape[1] != 2:
        raise InputError(f"expected pixels of shape (n, 2), got {px.shape}")
    if conf.shape != (px.shape[0],):
        raise InputError(f"expected {px.shape[0]} confidences, got shape {conf.shape}")
    if depth.ndim != 2:
        raise InputError(f"expected a depth image of shape (h, w), got {depth.shape}")
    h, w = depth.shape
    out = np.full((px.shape[0], 3), np.nan)
    for i, (u, v) in enumerate(px):
        if not (np.isfinite(u) and np.isfinite(v)) or not (0 <= u < w and 0 <= v < h):
            conf[i] = 0.0
            continue
        iu, iv = int(u), int(v)
        patch = depth[max(0, iv - window) : iv + window + 1, max(0, iu - window) : iu + window + 1]
        valid = patch[np.isfinite(patch) & (patch > 0) & (patch < max_depth)]
        if valid.size == 0:
            conf[i] = 0.0
            continue
        z = float(np.percentile(valid, percentile))
        ray = np.array([(u - cx) / fx, (v - cy) / fy, 1.0])
        out[i] = ray * z + surface_offset * ray / np.linalg.norm(ray)
    return out, conf
