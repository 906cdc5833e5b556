"""Drawing what the pipeline saw and decided on the colour image (OpenCV, written atomically).

Objects get their bounding box and id: green for the chosen target, amber for the candidates of an
ambiguous decision, grey otherwise. The pose's skeleton is drawn in white, and the decision and
question as text. The pointing ray (cyan, from the hand to where it meets the supporting plane, or
3 m) is drawn only while a gesture is pointing: at the frame it fires and while its hold lasts
(:attr:`~deixis.rgbd.pipeline.FrameResult.held`). A gesture's final update comes after the hold has
ended, when the arm is already down, so it is written as text without a ray; so is an
``--every-frame`` decision.

The PNG is written at zlib level 1 (:data:`deixis.rgbd.record.PNG_LEVEL`): level 9 took 390 ms a
frame.
"""

from __future__ import annotations

import itertools
import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deixis.perception.intrinsics import Intrinsics
from deixis.resolve.decide import Resolution
from deixis.rgbd.pipeline import FrameResult
from deixis.skeleton.joints import Joint

__all__ = ["annotate", "write_annotated"]

_BONES = [
    ("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"), ("left_shoulder", "left_hip"),
    ("right_shoulder", "right_hip"), ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
    ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"), ("neck", "head"),
    ("left_hip", "left_knee"), ("right_hip", "right_knee"), ("left_knee", "left_ankle"),
    ("right_knee", "right_ankle"),
]  # fmt: skip

GREEN, AMBER, GREY, WHITE, CYAN = (
    (60, 200, 60),
    (255, 170, 0),
    (170, 170, 170),
    (255, 255, 255),
    (0, 220, 255),
)


def _project(k: Intrinsics, p: NDArray[np.float64]) -> tuple[int, int] | None:
    if not (np.all(np.isfinite(p)) and p[2] > 1e-3):
        return None
    return round(k.fx * p[0] / p[2] + k.cx), round(k.fy * p[1] / p[2] + k.cy)


def _decision(result: FrameResult) -> tuple[Resolution | None, str, bool]:
    """What to show: the resolution, what it is, and whether its ray is drawn (a gesture pointing now)."""
    if result.answers:
        g = result.answers[-1]
        return g.resolution, f"gesture {g.arm} arm", True
    if result.held:
        g = result.held[-1]
        return g.resolution, f"pointing {g.arm} arm (since {g.onset:.2f} s)", True
    if result.updates:
        g = result.updates[-1]
        return g.resolution, f"final {g.arm} arm ({g.onset:.2f}-{g.end:.2f} s)", False
    return result.instant, "this frame", False


def annotate(color_rgb: NDArray[np.uint8], result: FrameResult, intrinsics: Intrinsics) -> NDArray[np.uint8]:
    """An RGB copy of ``color_rgb`` with the result drawn on it."""
    import cv2

    img = np.ascontiguousarray(color_rgb).copy()
    res, what, pointing = _decision(result)
    chosen = {res.target} if res is not None and res.target else set()
    asked = set(res.ambiguous_ids) if res is not None else set()
    if result.scene is not None:
        for obj in result.scene.objects:
            if obj.bbox is None:
                continue
            colour = GREEN if obj.id in chosen else AMBER if obj.id in asked else GREY
            u0, v0, u1, v1 = obj.bbox
            cv2.rectangle(img, (u0, v0), (u1, v1), colour, 3 if colour != GREY else 1)
            cv2.putText(
                img, obj.label or obj.id, (u0, max(12, v0 - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1
            )
    pose = result.pose
    if pose is not None:
        for a, b in _BONES:
            ja, jb = Joint(a), Joint(b)
            if ja in pose.joints and jb in pose.joints:
                pa, pb = _project(intrinsics, pose.joints[ja]), _project(intrinsics, pose.joints[jb])
                if pa and pb:
                    cv2.line(img, pa, pb, WHITE, 2)
    if pointing and res is not None and res.ray is not None:
        ray = res.ray
        t_end = 3.0
        if result.scene is not None and result.scene.plane is not None:
            plane = result.scene.plane
            denom = float(ray.direction @ plane.normal)
            if abs(denom) > 1e-6:
                t = -(float(ray.origin @ plane.normal) + plane.offset) / denom
                if 0 < t < 10:
                    t_end = t
        pts = [_project(intrinsics, ray.point_at(s)) for s in np.linspace(0.0, t_end, 30)]
        pts_ok = [p for p in pts if p is not None]
        for p0, p1 in itertools.pairwise(pts_ok):
            cv2.line(img, p0, p1, CYAN, 2)
    lines = [f"{result.name}  t={result.time:.2f}s"]
    if res is not None:
        target = f" -> {res.target}" if res.target else ""
        lines.append(f"{what}: {res.decision}{target}")
        if res.question:
            lines.append(res.question)
        ev = result.evidence
        if res is result.instant and ev is not None and ev.arm is None:
            reasons = [r for a in ev.arms for r in a.reasons[:1]]
            lines.append("not pointing: " + "; ".join(reasons))
    for i, text in enumerate(lines):
        y = 22 + 20 * i
        cv2.putText(img, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (0, 0, 0), 3)
        cv2.putText(img, text, (8, y), cv2.FONT_HERSHEY_SIMPLEX, 0.55, WHITE, 1)
    return img


def write_annotated(
    path: str | os.PathLike[str],
    color_rgb: NDArray[np.uint8],
    result: FrameResult,
    intrinsics: Any,
    *,
    scale: float = 1.0,
) -> None:
    """:func:`annotate` and write the PNG atomically (zlib level 1), resized by ``scale``."""
    import cv2

    from deixis.rgbd.record import write_png

    img = annotate(color_rgb, result, intrinsics)
    if scale != 1.0:
        size = (max(1, round(img.shape[1] * scale)), max(1, round(img.shape[0] * scale)))
        img = np.asarray(cv2.resize(img, size, interpolation=cv2.INTER_AREA), dtype=np.uint8)
    write_png(path, img)
