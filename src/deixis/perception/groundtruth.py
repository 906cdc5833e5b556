"""Ground-truth target positions from image corners and depth planes (paper Sec. 6.1).

The paper marks its targets on tables and a wall, extracts those planes from the point cloud, finds
the targets' corners in the RGB image with Harris corner detection (sub-pixel), and intersects each
corner's pixel ray with its plane. Here:

1. corners: :func:`detect_corners` (OpenCV ``goodFeaturesToTrack`` with the Harris response, then
   ``cornerSubPix``) or :func:`refine_corners` around approximate pixels (e.g. clicked by a person);
2. planes: :func:`local_plane` fits the surface under each corner from the depth pixels in a window
   around it (RANSAC, then least squares on the inliers), so targets on different surfaces (a table, a
   wall) each get their own plane; or one given :class:`deixis.geometry.Plane` for all;
3. :func:`targets_from_corners` intersects the rays (camera optical frame, pixel convention of
   :mod:`deixis.perception.intrinsics`) with the planes: 3D targets in metres.

The colour and depth images must be registered (the same pixel grid and intrinsics), as the Kinect's
registered depth and the MIT frames are. Accuracy: on rendered checkerboards the targets come out
within a millimetre of the truth at 1-2 m (``tests/perception/test_groundtruth.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import GeometryError, InputError
from deixis.geometry.planes import Plane, intersect_rays_plane
from deixis.perception.intrinsics import Intrinsics

__all__ = ["GroundTruthTarget", "detect_corners", "local_plane", "refine_corners", "targets_from_corners"]


@dataclass(frozen=True)
class GroundTruthTarget:
    """One measured target: its pixel, its 3D point and the plane it lies on.

    Sub-pixel ``pixel`` ``(u, v)``, 3D ``point`` (camera frame, metres), the ``plane`` it lies on and how many
    depth points supported that plane.
    """

    pixel: tuple[float, float]
    point: tuple[float, float, float]
    plane: Plane
    plane_inliers: int


def _gray(image: ArrayLike) -> NDArray[np.float32]:
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 3:
        img = img.astype(np.float32) @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    elif img.ndim != 2:
        raise InputError(f"expected a grey (h, w) or RGB (h, w, 3) image, got shape {img.shape}")
    return np.ascontiguousarray(img, dtype=np.float32)


def refine_corners(
    image: ArrayLike, pixels: ArrayLike, *, window: int = 5, iterations: int = 100, epsilon: float = 1e-4
) -> NDArray[np.float64]:
    """Sub-pixel corner positions ``(n, 2)`` near approximate ``pixels`` ``(n, 2)`` (``cornerSubPix``).

    ``window`` is the half-size of the search window in pixels.
    """
    import cv2

    gray = _gray(image)
    px = np.asarray(pixels, dtype=np.float32).reshape(-1, 2)
    if px.size == 0:
        return np.zeros((0, 2))
    h, w = gray.shape
    if np.any(px < 0) or np.any(px[:, 0] > w - 1) or np.any(px[:, 1] > h - 1):
        raise InputError(f"corner pixels must lie inside the {w}x{h} image")
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, iterations, epsilon)
    out: Any = cv2.cornerSubPix(gray, px.reshape(-1, 1, 2).copy(), (window, window), (-1, -1), criteria)
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def detect_corners(
    image: ArrayLike,
    *,
    max_corners: int = 64,
    quality: float = 0.05,
    min_distance: float = 8.0,
    block_size: int = 5,
    harris_k: float = 0.04,
    mask: ArrayLike | None = None,
    window: int = 5,
) -> NDArray[np.float64]:
    """Harris corners, refined to sub-pixel accuracy: ``(n, 2)`` pixels ``(u, v)``, strongest first.

    OpenCV's ``goodFeaturesToTrack(useHarrisDetector=True)``; ``mask`` (h, w) limits the search.
    """
    import cv2

    gray = _gray(image)
    m = None
    if mask is not None:
        m = np.asarray(mask).astype(np.uint8)
        if m.shape != gray.shape:
            raise InputError(f"mask shape {m.shape} differs from the image's {gray.shape}")
    found: Any = cv2.goodFeaturesToTrack(
        gray,
        max_corners,
        quality,
        min_distance,
        mask=m,
        blockSize=block_size,
        useHarrisDetector=True,
        k=harris_k,
    )
    if found is None:
        return np.zeros((0, 2))
    return refine_corners(gray, np.asarray(found).reshape(-1, 2), window=window)


def local_plane(
    cloud: ArrayLike,
    pixel: ArrayLike,
    *,
    radius: int = 20,
    threshold: float = 0.01,
    exclude: int = 0,
    rng: np.random.Generator | int | None = None,
) -> tuple[Plane, int]:
    """The plane under ``pixel`` from the organized ``cloud`` ``(h, w, 3)``.

    RANSAC over the valid points of the ``(2 radius + 1)``-pixel window around it, then least squares on the
    inliers.

    ``exclude`` > 0 leaves out a central square of that half-size (e.g. a raised marker). Returns
    ``(plane, n_inliers)``; raises :class:`GeometryError` when the window holds no plane.
    """
    from deixis.perception.planes import RansacConfig, fit_plane_ransac

    c = np.asarray(cloud)
    if c.ndim != 3 or c.shape[2] != 3:
        raise InputError(f"expected an organized cloud (h, w, 3), got {c.shape}")
    u, v = (round(float(x)) for x in np.asarray(pixel, dtype=np.float64).reshape(2))
    h, w = c.shape[:2]
    if not (0 <= u < w and 0 <= v < h):
        raise InputError(f"pixel ({u}, {v}) is outside the {w}x{h} image")
    win = np.array(
        c[max(0, v - radius) : v + radius + 1, max(0, u - radius) : u + radius + 1], dtype=np.float64
    )
    if exclude > 0:
        cv_, cu_ = v - max(0, v - radius), u - max(0, u - radius)
        win[max(0, cv_ - exclude) : cv_ + exclude + 1, max(0, cu_ - exclude) : cu_ + exclude + 1] = np.nan
    pts = win.reshape(-1, 3)
    pts = pts[np.isfinite(pts[:, 2])]
    if pts.shape[0] < 10:
        raise GeometryError(f"no depth around pixel ({u}, {v}): {pts.shape[0]} valid points in the window")
    config = RansacConfig(
        threshold=threshold,
        up_hint=None,
        min_points=10,
        min_inliers=0.3,
        n_sample=min(1024, pts.shape[0]),
        refits=3,
    )
    try:
        fit = fit_plane_ransac(pts, config, rng=rng)
    except GeometryError as err:
        raise GeometryError(f"no plane around pixel ({u}, {v}): {err}") from err
    return fit.plane, fit.n_inliers


def targets_from_corners(
    color: ArrayLike,
    depth: ArrayLike,
    intrinsics: Intrinsics,
    *,
    pixels: ArrayLike | None = None,
    plane: Plane | None = None,
    radius: int = 20,
    threshold: float = 0.01,
    window: int = 5,
    depth_scale: float | None = None,
    mask: ArrayLike | None = None,
    max_corners: int = 64,
    quality: float = 0.05,
    rng: np.random.Generator | int | None = 0,
) -> tuple[GroundTruthTarget, ...]:
    """3D targets from corners in ``color`` and planes in ``depth`` (see the module docstring).

    Parameters
    ----------
    color : array-like of shape (h, w, 3) or (h, w)
        The registered colour (or grey) image.
    depth : array-like of shape (h, w)
        ``uint16`` millimetres or float metres.
    intrinsics : Intrinsics
        Shared by both images.
    pixels : array-like of shape (n, 2), optional
        Approximate corner pixels ``(u, v)`` to refine; default: detect Harris corners (in ``mask``).
    plane : Plane, optional
        One plane for every corner (camera frame); default: :func:`local_plane` per corner.
    radius, threshold
        The local plane's window half-size (pixels) and inlier band (metres).
    window : int
        Half-size of the sub-pixel refinement window.
    mask, max_corners, quality
        Corner detection (without ``pixels``): search region, how many, least Harris response relative
        to the strongest (see :func:`detect_corners`).

    Returns
    -------
    tuple of GroundTruthTarget
        One per corner, in the order of ``pixels`` (or of detection strength).
    """
    from deixis.perception.cloud import cloud_from_depth

    cloud = cloud_from_depth(depth, intrinsics, depth_scale=depth_scale)
    gray = _gray(color)
    if gray.shape != intrinsics.shape:
        raise InputError(
            f"colour image is {gray.shape[1]}x{gray.shape[0]}, "
            f"intrinsics {intrinsics.width}x{intrinsics.height}"
        )
    if pixels is None:
        corners = detect_corners(gray, max_corners=max_corners, quality=quality, mask=mask, window=window)
    else:
        corners = refine_corners(gray, pixels, window=window)
    gen = np.random.default_rng(rng)
    out = []
    for px in corners:
        if plane is not None:
            pl, n_in = plane, 0
        else:
            pl, n_in = local_plane(cloud, px, radius=radius, threshold=threshold, rng=gen)
        ray = intrinsics.pixel_rays(px)
        point, _ = intersect_rays_plane(np.zeros(3), ray, pl)
        if not np.all(np.isfinite(point)):
            raise GeometryError(f"the ray through pixel ({px[0]:.1f}, {px[1]:.1f}) misses its plane")
        out.append(
            GroundTruthTarget(
                (float(px[0]), float(px[1])),
                (float(point[0]), float(point[1]), float(point[2])),
                pl,
                int(n_in),
            )
        )
    return tuple(out)
