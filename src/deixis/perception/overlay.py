"""Overlay images of a segmented scene.

Plane points tinted, objects coloured and boxed with their ids, rejected segments outlined in grey with the
reason.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError
from deixis.perception.objects import Scene

__all__ = ["PALETTE", "draw_overlay"]

#: Object colours (RGB), cycled.
PALETTE: tuple[tuple[int, int, int], ...] = (
    (230, 25, 75),
    (60, 180, 75),
    (255, 225, 25),
    (0, 130, 200),
    (245, 130, 48),
    (145, 30, 180),
    (70, 240, 240),
    (240, 50, 230),
    (210, 245, 60),
    (250, 190, 212),
)
_PLANE_TINT = np.array([40, 90, 255], dtype=np.float64)


def draw_overlay(
    image: ArrayLike,
    scene: Scene,
    *,
    cloud: ArrayLike | None = None,
    threshold: float = 0.015,
    alpha: float = 0.5,
    show_rejected: bool = True,
    scale: float = 1.0,
) -> NDArray[np.uint8]:
    """An RGB ``uint8`` overlay of ``scene`` on ``image`` ``(height, width, 3)``.

    With the organized ``cloud`` the plane's inliers (within ``threshold``) are tinted blue. ``scale``
    resizes the result; boxes and text are drawn after resizing, so they stay sharp and legible.
    """
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"expected an RGB uint8 image, got {img.dtype} {img.shape}")
    if scene.image_shape is None or scene.pixels is None:
        raise InputError("the scene has no pixels (it comes from an unorganized cloud)")
    if img.shape[:2] != scene.image_shape:
        raise InputError(
            f"image is {img.shape[1]}x{img.shape[0]}, scene is {scene.image_shape[1]}x{scene.image_shape[0]}"
        )
    out = img.astype(np.float64)
    if cloud is not None and scene.plane is not None:
        c = np.asarray(cloud, dtype=np.float64).reshape(-1, 3)
        with np.errstate(invalid="ignore"):
            on_plane = np.abs(c @ scene.plane.normal + scene.plane.offset) <= threshold
        flat = out.reshape(-1, 3)
        flat[on_plane] = (1 - 0.35) * flat[on_plane] + 0.35 * _PLANE_TINT
    flat = out.reshape(-1, 3)
    for i, _obj in enumerate(scene.objects):
        pix = scene.pixels[scene.offsets[i] : scene.offsets[i + 1]]
        colour = np.array(PALETTE[i % len(PALETTE)], dtype=np.float64)
        flat[pix] = (1 - alpha) * flat[pix] + alpha * colour
    result: Any = np.ascontiguousarray(np.clip(out, 0, 255).astype(np.uint8))
    if not (np.isfinite(scale) and 0 < scale <= 4):
        raise InputError(f"overlay scale must be in (0, 4], got {scale}")
    if scale != 1.0:
        size = (round(img.shape[1] * scale), round(img.shape[0] * scale))
        result = cv2.resize(result, size, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)

    def px(b: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
        return (round(b[0] * scale), round(b[1] * scale), round(b[2] * scale), round(b[3] * scale))

    font = cv2.FONT_HERSHEY_SIMPLEX
    if show_rejected:
        for r in scene.rejected:
            if r.bbox is None:
                continue
            x0, y0, x1, y1 = px(r.bbox)
            cv2.rectangle(result, (x0, y0), (x1, y1), (160, 160, 160), 1)
            note = f"rejected ({r.n_points} pts): {r.reason}"
            cv2.putText(result, note, (x0 + 3, y0 + 12), font, 0.38, (235, 235, 235), 1, cv2.LINE_AA)
    for i, obj in enumerate(scene.objects):
        if obj.bbox is None:
            continue
        rgb = PALETTE[i % len(PALETTE)]
        x0, y0, x1, y1 = px(obj.bbox)
        cv2.rectangle(result, (x0, y0), (x1, y1), rgb, 2 if scale >= 0.75 else 1)
        name = f"{obj.id} {obj.label or ''}".strip()
        dims = f"{obj.extent[0] * 100:.0f}x{obj.extent[1] * 100:.0f}x{obj.height * 100:.0f}cm"
        y_text = y0 - 4 if y0 > 26 else y1 + 12
        cv2.putText(result, f"{name} {dims}", (x0, y_text), font, 0.36, rgb, 1, cv2.LINE_AA)
    out_img: NDArray[np.uint8] = result
    return out_img
