"""``deixis run`` as a library call: a source through :class:`~deixis.rgbd.pipeline.RGBDPipeline`.

:func:`run_pipeline` runs every frame, writes the annotated PNGs on the way (a folder that appears whole
when the run ends), hands each result to the caller's sinks (a Rerun recording, say) and callback
(progress, printing), and returns a :class:`RunSummary` of counts and timings. The command line only
parses, checks its outputs, calls it and prints.
"""

from __future__ import annotations

import contextlib
import os
import re
import time
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from deixis.errors import InputError
from deixis.gesture.recognizer import GestureConfig
from deixis.model.base import PointingModel
from deixis.outputs import staged_directory
from deixis.perception.segment import SegmentConfig
from deixis.resolve.decide import ResolverConfig
from deixis.rgbd.annotate import write_annotated
from deixis.rgbd.pipeline import FrameResult, RGBDPipeline
from deixis.rgbd.sources import RGBDSource

__all__ = ["ANNOTATE_SCALES", "FrameSink", "RunSummary", "frame_selected", "run_pipeline"]


class FrameSink(Protocol):
    """Anything that takes each result with its frame's images (``None`` for the closing result)."""

    def log(self, result: FrameResult, color: Any | None = None, depth: Any | None = None) -> None:
        """Take one frame's ``result`` with its ``color`` and ``depth`` images."""


#: The scales :func:`run_pipeline` draws annotations at (smaller is unreadable, larger a typo).
ANNOTATE_SCALES = (0.05, 4.0)

_NUMBER = re.compile(r"\d+", re.ASCII)


def frame_selected(name: str, wanted: Collection[str]) -> bool:
    """Whether frame ``name`` is one of ``wanted``: the same name, or the same number.

    ``8`` is ``00008`` of a PNG folder and ``000008`` of a bag.
    """
    if name in wanted:
        return True
    return _NUMBER.fullmatch(name) is not None and any(
        _NUMBER.fullmatch(w) is not None and int(w) == int(name) for w in wanted
    )


@dataclass(frozen=True)
class RunSummary:
    """What :func:`run_pipeline` did.

    ``seconds`` is the wall time from loading the pose model to the last frame; ``stage_ms`` the median
    milliseconds per stage (pose, scene, total) over the frames after the first (which compiles).
    ``not_annotated`` lists the requested ``annotate_frames`` no frame matched.
    """

    n_frames: int
    n_gestures: int
    seconds: float
    stage_ms: dict[str, float]
    annotated: tuple[Path, ...] = ()
    not_annotated: tuple[str, ...] = ()


def run_pipeline(
    source: RGBDSource,
    model: PointingModel,
    pose_model: str | os.PathLike[str],
    *,
    gesture: GestureConfig | None = None,
    resolver: ResolverConfig | None = None,
    segment: SegmentConfig | None = None,
    every_frame: bool = False,
    annotate: str | os.PathLike[str] | None = None,
    annotate_frames: Collection[str] | None = None,
    annotate_scale: float = 1.0,
    sinks: Sequence[FrameSink] = (),
    on_result: Callable[[FrameResult], None] | None = None,
) -> RunSummary:
    """Run :class:`RGBDPipeline` over ``source``; write annotations and feed ``sinks`` on the way.

    Parameters
    ----------
    source : RGBDSource
        The frames (:func:`deixis.rgbd.sources.open_rgbd`); iterated once.
    model, pose_model, gesture, resolver, segment, every_frame
        As for :class:`RGBDPipeline`.
    annotate : path, optional
        Folder for annotated PNGs (``<frame>.png``, :func:`deixis.rgbd.annotate.write_annotated`). It
        appears whole when the run ends (:func:`deixis.outputs.staged_directory`); an interrupted run
        leaves nothing behind, and an earlier run's folder is replaced as a whole.
    annotate_frames : collection of str, optional
        Only these frames (:func:`frame_selected`: names or numbers); default every frame.
    annotate_scale : float
        Scale of the annotated PNGs, within :data:`ANNOTATE_SCALES`.
    sinks : sequence of FrameSink
        Each gets every result with its frame's images, in order (``deixis run --rerun`` passes a
        :class:`deixis.viz.rerun.RerunLogger`; the caller opens and closes them).
    on_result : callable, optional
        Called with every :class:`FrameResult`, in order (the closing ``"end"`` result last).

    Everything is validated before the pose model loads or any file is created.
    """
    lo, hi = ANNOTATE_SCALES
    if not (
        isinstance(annotate_scale, int | float) and np.isfinite(annotate_scale) and lo <= annotate_scale <= hi
    ):
        raise InputError(f"annotate scale must be between {lo:g} and {hi:g}, got {annotate_scale}")
    if isinstance(annotate_frames, str):  # one name, not its characters
        annotate_frames = [annotate_frames]
    wanted = None if annotate_frames is None else frozenset(str(w).strip() for w in annotate_frames)
    if wanted is not None and (not wanted or "" in wanted):
        raise InputError(f"annotate frames must be non-empty frame names or numbers, got {sorted(wanted)}")
    annotated: list[str] = []
    seen: set[str] = set()
    n_frames = n_gestures = 0
    stage_times: list[dict[str, float]] = []
    started = time.perf_counter()
    with contextlib.ExitStack() as stack:
        folder = None
        if annotate is not None:
            folder = stack.enter_context(staged_directory(annotate, names=lambda n: n.endswith(".png")))
        pipeline = stack.enter_context(
            RGBDPipeline(
                source.intrinsics, model, str(pose_model), gesture=gesture, resolver=resolver,
                segment=segment, every_frame=every_frame,
            )
        )  # fmt: skip
        for frame, result in pipeline.run_with_frames(source.frames):
            for sink in sinks:
                sink.log(
                    result, None if frame is None else frame.color, None if frame is None else frame.depth
                )
            if frame is not None:
                n_frames += 1
                if folder is not None and (wanted is None or frame_selected(frame.name, wanted)):
                    path = folder / f"{frame.name}.png"
                    write_annotated(path, frame.color, result, source.intrinsics, scale=annotate_scale)
                    annotated.append(path.name)
                    seen.add(frame.name)
            if result.timings:
                stage_times.append(result.timings)
            n_gestures += len(result.gestures)
            if on_result is not None:
                on_result(result)
        seconds = time.perf_counter() - started
    steady = stage_times[1:] or stage_times
    stage_ms = {k: 1000 * float(np.median([t[k] for t in steady])) for k in steady[0]} if steady else {}
    missing = (
        ()
        if wanted is None
        else tuple(sorted(w for w in wanted if not any(frame_selected(n, {w}) for n in seen)))
    )
    return RunSummary(
        n_frames=n_frames,
        n_gestures=n_gestures,
        seconds=seconds,
        stage_ms=stage_ms,
        annotated=tuple(Path(annotate) / name for name in annotated) if annotate is not None else (),
        not_annotated=missing,
    )
