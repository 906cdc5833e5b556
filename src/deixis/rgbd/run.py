"""``deixis run`` as a library call: a source through :class:`~deixis.rgbd.pipeline.RGBDPipeline`.

:func:`run_pipeline` runs every frame, writes the annotated PNGs on the way (a folder that appears whole
when the run ends), records the frames (``record``), hands each result to the caller's sinks (a Rerun
recording, say) and callback (progress, printing), and returns a :class:`RunSummary` of counts and
timings. The command line only parses, checks its outputs, calls it and prints.

The frame loop
    With ``threads=True`` (the default) the next frame is read (PNG decoding, a bag's messages, a
    camera's frames) in a background thread (:class:`Prefetch`) while the current one is processed;
    MediaPipe runs in a worker process (:class:`deixis.pose.worker.PoseWorker`) while this process
    segments the depth; and a frame already read is handed to the worker before the current one is
    resolved (:meth:`Prefetch.poll`: a live camera's next frame is not waited for), so the worker
    starts on it at once. The results are the same as with ``threads=False`` (one thread, in order):
    only the wall time differs. An exception or a signal in the loop stops the reader thread and the
    worker before it returns.
"""

from __future__ import annotations

import contextlib
import os
import queue
import re
import threading
import time
from collections.abc import Callable, Collection, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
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
from deixis.rgbd.sources import RGBDFrame, RGBDSource

__all__ = ["ANNOTATE_SCALES", "FrameSink", "Prefetch", "RunSummary", "frame_selected", "run_pipeline"]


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


class Prefetch:
    """Iterate ``frames`` in a background thread, ``depth`` frames ahead; a context manager.

    Iterating yields ``(frame, seconds)``: each frame with the time its reading took in the thread.
    An exception raised while reading is raised by the iteration, in order; :meth:`poll` takes a frame
    only if it has been read already. Closing (the end of the
    ``with`` block, also on an error or a signal in the consumer) stops the thread: it finishes the
    frame it is reading, and its source is not read again.
    """

    _DONE = object()

    def __init__(self, frames: Iterable[RGBDFrame], depth: int = 2) -> None:
        if depth < 1:
            raise InputError(f"prefetch depth must be at least 1, got {depth}")
        self._frames = iter(frames)
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=depth)
        self._stop = threading.Event()
        self._held: Any = None
        self._thread = threading.Thread(target=self._work, name="deixis-read", daemon=True)
        self._thread.start()

    def _put(self, item: Any) -> bool:
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.05)
                return True
            except queue.Full:
                continue
        return False

    def _work(self) -> None:
        try:
            while not self._stop.is_set():
                t0 = time.perf_counter()
                try:
                    frame = next(self._frames)
                except StopIteration:
                    break
                if not self._put((frame, time.perf_counter() - t0)):
                    return
        except BaseException as err:  # handed to the consumer, which raises it
            self._put(err)
            return
        self._put(self._DONE)

    def __iter__(self) -> Iterator[tuple[RGBDFrame, float]]:
        while True:
            item = self._next(block=True)
            if item is self._DONE:
                return
            yield item

    def poll(self) -> tuple[RGBDFrame, float] | None:
        """The next frame if it has been read already, else None (also at the end, or before an error).

        The end of the frames and a reading error are left for the iteration to meet, in order.
        """
        item = self._next(block=False)
        return None if item is self._DONE or item is None else item

    def _next(self, *, block: bool) -> Any:
        """The next frame, or ``_DONE`` at the end; None if not ``block`` and nothing is ready."""
        while True:
            if self._held is not None:
                item, self._held = self._held, None
            else:
                try:
                    item = self._queue.get(timeout=0.1) if block else self._queue.get_nowait()
                except queue.Empty:
                    if not self._thread.is_alive() and self._queue.empty():
                        return self._DONE
                    if not block:
                        return None
                    continue
            if not block and (item is self._DONE or isinstance(item, BaseException)):
                self._held = item  # for the iteration, after the frames before it
                return None
            if isinstance(item, BaseException):
                raise item
            return item

    def close(self) -> None:
        """Stop the reader thread (it finishes the frame it is reading)."""
        self._stop.set()
        while True:  # unblock a reader waiting for room
            try:
                self._queue.get_nowait()
            except queue.Empty:
                break
        self._thread.join(timeout=10.0)

    def __enter__(self) -> Prefetch:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def _sequential(frames: Iterable[RGBDFrame]) -> Iterator[tuple[RGBDFrame, float]]:
    it = iter(frames)
    while True:
        t0 = time.perf_counter()
        try:
            frame = next(it)
        except StopIteration:
            return
        yield frame, time.perf_counter() - t0


@dataclass(frozen=True)
class RunSummary:
    """What :func:`run_pipeline` did.

    ``seconds`` is the wall time from loading the pose model to the last frame; ``stage_ms`` the median
    milliseconds per frame of each stage over the frames after the first (which compiles): ``read``
    (decoding the frame, in the reader thread), ``pose``, ``scene``, ``resolve`` (see
    :data:`deixis.rgbd.pipeline.STAGES`), ``annotate`` (drawing and writing the PNG, on the frames
    annotated) and ``frame`` (the loop's wall time per frame: what the rate is). With threads, read
    and scene overlap pose (MediaPipe in its worker process), so ``frame`` can be less than their
    sum; on a machine with no core to spare it is about their sum. ``n_gestures`` counts gestures
    (each fires once and is final once); ``skipped`` the frames that could not be read (with
    ``skip_bad``), ``not_annotated`` the requested ``annotate_frames`` no frame matched.
    """

    n_frames: int
    n_gestures: int
    seconds: float
    stage_ms: dict[str, float]
    annotated: tuple[Path, ...] = ()
    not_annotated: tuple[str, ...] = ()
    skipped: tuple[str, ...] = ()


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
    record: str | os.PathLike[str] | None = None,
    sinks: Sequence[FrameSink] = (),
    on_result: Callable[[FrameResult], None] | None = None,
    threads: bool = True,
    max_frames: int | None = None,
) -> RunSummary:
    """Run :class:`RGBDPipeline` over ``source``; write annotations and feed ``sinks`` on the way.

    Parameters
    ----------
    source : RGBDSource
        The frames (:func:`deixis.rgbd.sources.open_rgbd`, :func:`deixis.rgbd.realsense.open_camera`);
        iterated once.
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
    record : path, optional
        Also save the frames there in the folder layout ``open_rgbd`` reads
        (:func:`deixis.rgbd.record.record_folder`); it appears whole when the run ends.
    sinks : sequence of FrameSink
        Each gets every result with its frame's images, in order (``deixis run --rerun`` passes a
        :class:`deixis.viz.rerun.RerunLogger`; the caller opens and closes them).
    on_result : callable, optional
        Called with every :class:`FrameResult`, in order (the closing ``end_of_stream`` result last).
    threads : bool
        Read ahead, and run MediaPipe in its worker process one frame ahead (module docstring); the
        same results either way.
    max_frames : int, optional
        Stop after this many frames (a live camera runs until interrupted otherwise).

    Everything is validated before the pose model loads or any file is created.
    """
    from deixis.rgbd.record import record_folder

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
    if max_frames is not None and max_frames < 1:
        raise InputError(f"max_frames must be at least 1, got {max_frames}")
    annotated: list[str] = []
    seen: set[str] = set()
    n_frames = n_gestures = 0
    stage_times: list[dict[str, float]] = []
    started = time.perf_counter()
    with contextlib.ExitStack() as stack:
        folder = None
        if annotate is not None:
            folder = stack.enter_context(staged_directory(annotate, names=lambda n: n.endswith(".png")))
        recorder = (
            stack.enter_context(record_folder(record, source.intrinsics)) if record is not None else None
        )
        pipeline = stack.enter_context(
            RGBDPipeline(
                source.intrinsics, model, str(pose_model), gesture=gesture, resolver=resolver,
                segment=segment, every_frame=every_frame, threads=threads,
            )
        )  # fmt: skip
        frames: Iterable[tuple[RGBDFrame, float]]
        frames = stack.enter_context(Prefetch(source.frames)) if threads else _sequential(source.frames)

        def emit(frame: RGBDFrame | None, result: FrameResult) -> None:
            nonlocal n_gestures
            for sink in sinks:
                sink.log(
                    result, None if frame is None else frame.color, None if frame is None else frame.depth
                )
            n_gestures += len(result.updates)
            if on_result is not None:
                on_result(result)

        last: RGBDFrame | None = None
        reader = frames if isinstance(frames, Prefetch) else None
        items = iter(frames)
        ahead: tuple[RGBDFrame, float] | None = None
        tick = time.perf_counter()
        while True:
            item, ahead = (ahead, None) if ahead is not None else (next(items, None), None)
            if item is None:
                break
            frame, read_s = item
            last = frame
            if reader is not None and (max_frames is None or n_frames + 1 < max_frames):
                # One frame ahead, if it has been read already (a live camera's next frame is not
                # waited for): the pose worker starts on it while this one is resolved.
                pipeline.submit(frame)
                ahead = reader.poll()
                if ahead is not None:
                    pipeline.submit(ahead[0])
            if recorder is not None:
                recorder.add(frame)
            result = pipeline.process(frame)
            n_frames += 1
            timings = {"read": read_s, **{k: v for k, v in result.timings.items() if k != "total"}}
            if folder is not None and (wanted is None or frame_selected(frame.name, wanted)):
                t0 = time.perf_counter()
                path = folder / f"{frame.name}.png"
                write_annotated(path, frame.color, result, source.intrinsics, scale=annotate_scale)
                timings["annotate"] = time.perf_counter() - t0
                annotated.append(path.name)
                seen.add(frame.name)
            emit(frame, result)
            now = time.perf_counter()
            timings["frame"] = now - tick
            tick = now
            stage_times.append(timings)
            if max_frames is not None and n_frames >= max_frames:
                break
        tail = pipeline.finish()
        if tail and last is not None:
            emit(None, pipeline.closing(last, tail))
        seconds = time.perf_counter() - started
    steady = stage_times[1:] or stage_times
    names = [
        k for k in ("read", "pose", "scene", "resolve", "annotate", "frame") if any(k in t for t in steady)
    ]
    stage_ms = {k: 1000 * float(np.median([t[k] for t in steady if k in t])) for k in names}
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
        skipped=tuple(source.skipped),
    )
