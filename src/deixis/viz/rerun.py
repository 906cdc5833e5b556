"""Log the RGB-D pipeline to a Rerun recording (``.rrd``), to replay in the Rerun viewer.

Entity layout (camera optical frame, "[Right, Down, Forward]" as Rerun writes it)::

    camera                 Pinhole intrinsics
    camera/image           colour image               camera/depth     depth (metres)
    camera/objects         2D boxes of the objects    camera/skeleton  2D landmarks
    scene/objects/<id>     object points (green = chosen, amber = asked about, grey = other)
    scene/skeleton         3D bones                   scene/ray        the ray of the gesture pointing now
    decision               text log: each answer and final update (decision, target, question), per frame

Time line ``time`` is the frame's time in seconds. Use :class:`RerunLogger` as a context manager; the file
is written the way every deixis output is (:func:`deixis.outputs.atomic_file`): into a hidden temporary
file beside it, renamed onto the final name when the logger closes and removed on any error, Ctrl-C or
SIGTERM, so an interrupted run leaves neither a half recording nor a temporary file.
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from deixis.errors import MissingDependencyError
from deixis.outputs import atomic_file
from deixis.perception.intrinsics import Intrinsics
from deixis.resolve.decide import Resolution
from deixis.rgbd.pipeline import FrameResult
from deixis.skeleton.joints import Joint

__all__ = ["RerunLogger"]

_BONES = (
    ("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"), ("left_shoulder", "left_hip"),
    ("right_shoulder", "right_hip"), ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
    ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"), ("neck", "head"),
    ("left_hip", "left_knee"), ("right_hip", "right_knee"), ("left_knee", "left_ankle"),
    ("right_knee", "right_ankle"),
)  # fmt: skip
_GREEN, _AMBER, _GREY, _CYAN = (60, 200, 60), (255, 170, 0), (150, 150, 150), (0, 220, 255)


class RerunLogger:
    """Write :class:`~deixis.rgbd.pipeline.FrameResult` s (and their images) to ``path`` (``.rrd``)."""

    def __init__(
        self, path: str | os.PathLike[str], intrinsics: Intrinsics, *, app_id: str = "deixis"
    ) -> None:
        try:
            import rerun as rr
        except ImportError as err:
            raise MissingDependencyError(
                "Rerun recordings need rerun-sdk: pip install 'deixis[viz]'"
            ) from err
        self._rr = rr
        self.path = Path(path)
        self.intrinsics = intrinsics
        self._logged_objects: set[str] = set()
        # Rerun encodes into memory (a binary stream, the bytes of an .rrd file); every log() moves what it
        # has into the temporary file of atomic_file, which close() renames onto the target.
        self._output = contextlib.ExitStack()
        with self._output:
            self._file = self._output.enter_context(atomic_file(self.path, "wb"))
            rec: Any = rr.RecordingStream(app_id)
            self._rec: Any = rec
            self._stream: Any = rec.binary_stream()
            k = intrinsics
            self._rec.log(
                "camera",
                rr.Pinhole(
                    focal_length=[k.fx, k.fy], principal_point=[k.cx, k.cy], width=k.width, height=k.height,
                    camera_xyz=rr.ViewCoordinates.RDF,
                ),
                static=True,
            )  # fmt: skip
            self._output = self._output.pop_all()  # set up: keep the temporary file until close()

    def _drain(self, *, flush: bool) -> None:
        data = self._stream.read(flush=flush)
        if data:
            self._file.write(data)

    def log(self, result: FrameResult, color: Any | None = None, depth: Any | None = None) -> None:
        """Log one frame's result, and its colour and depth images when given."""
        rr, rec = self._rr, self._rec
        rec.set_time("time", duration=float(result.time))
        if color is not None:
            rec.log("camera/image", rr.Image(np.asarray(color)))
        if depth is not None:
            d = np.asarray(depth)
            rec.log("camera/depth", rr.DepthImage(d, meter=1000.0 if d.dtype == np.uint16 else 1.0))
        # The answer pointing now (fired at this frame, or its hold goes on) draws the ray; a final
        # update (after the hold, the arm is down) and an every-frame decision only colour the objects.
        pointing = result.answers or result.held
        res = (
            pointing[-1].resolution
            if pointing
            else result.gestures[-1].resolution
            if result.gestures
            else result.instant
        )
        chosen = {res.target} if res is not None and res.target else set()
        asked = set(res.ambiguous_ids) if res is not None else set()
        if result.scene is not None:
            boxes, labels, colours = [], [], []
            # Objects of earlier frames that this frame no longer has are cleared one by one (flat
            # clears: Rerun deprecated recursive ones in 0.45 and will remove them).
            current = {obj.id for obj in result.scene.objects}
            for gone in sorted(self._logged_objects - current):
                rec.log(f"scene/objects/{gone}", rr.Clear(recursive=False))
            self._logged_objects = current
            for obj in result.scene.objects:
                colour = _GREEN if obj.id in chosen else _AMBER if obj.id in asked else _GREY
                rec.log(f"scene/objects/{obj.id}", rr.Points3D(obj.points, colors=colour, radii=0.003))
                if obj.bbox is not None:
                    boxes.append(list(obj.bbox))
                    labels.append(obj.label or obj.id)
                    colours.append(colour)
            if boxes:
                rec.log(
                    "camera/objects",
                    rr.Boxes2D(array=boxes, array_format=rr.Box2DFormat.XYXY, labels=labels, colors=colours),
                )
        if result.pixels is not None and len(result.pixels):
            rec.log("camera/skeleton", rr.Points2D(result.pixels, radii=3.0))
        if result.pose is not None:
            joints = result.pose.joints
            strips = [
                [joints[Joint(a)].tolist(), joints[Joint(b)].tolist()]
                for a, b in _BONES
                if Joint(a) in joints and Joint(b) in joints
            ]
            rec.log("scene/skeleton", rr.LineStrips3D(strips, colors=(255, 255, 255)))
        if pointing and res is not None and res.ray is not None:
            length = self._ray_length(result, res)
            rec.log(
                "scene/ray",
                rr.Arrows3D(origins=[res.ray.origin], vectors=[res.ray.direction * length], colors=_CYAN),
            )
        else:  # Rerun shows an entity's latest value: clear the ray, or it stays drawn at rest
            rec.log("scene/ray", rr.Clear(recursive=False))
        for g in result.gestures:
            r = g.resolution
            kind = "final" if g.final else "answer"
            text = f"{kind}: {g.gesture.arm} arm {g.gesture.onset:.2f}-{g.gesture.end:.2f} s: {r.decision}"
            if r.target:
                text += f" -> {r.target}"
            if r.question:
                text += f" | {r.question}"
            rec.log("decision", rr.TextLog(text, level="INFO"))
        if result.instant is not None and not result.gestures:
            r = result.instant
            rec.log(
                "decision", rr.TextLog(f"frame {result.name}: {r.decision} {r.target or ''}", level="DEBUG")
            )
        self._drain(flush=False)

    @staticmethod
    def _ray_length(result: FrameResult, res: Resolution) -> float:
        assert res.ray is not None
        if result.scene is not None and result.scene.plane is not None:
            plane = result.scene.plane
            denom = float(res.ray.direction @ plane.normal)
            if abs(denom) > 1e-6:
                t = -(float(res.ray.origin @ plane.normal) + plane.offset) / denom
                if 0 < t < 10:
                    return t
        return 2.0

    def close(self) -> None:
        """Finish the recording and move it to its final name."""
        if self._rec is None:
            return
        rec, self._rec = self._rec, None
        try:
            self._drain(flush=True)
            rec.disconnect()
        except BaseException:
            self._output.__exit__(*sys.exc_info())
            raise
        self._output.close()

    def __enter__(self) -> RerunLogger:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
            return
        rec, self._rec = self._rec, None
        try:
            if rec is not None:
                self._stream.read(flush=True)  # drop everything buffered (Rerun warns about unread data)
                rec.disconnect()
        finally:
            self._output.__exit__(exc_type, exc, tb)  # removes the temporary file
