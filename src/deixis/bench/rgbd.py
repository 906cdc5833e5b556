"""Benchmark of ``deixis run``'s frame loop against MediaPipe's detection alone, in the same process.

``rgbd.loop`` runs the real RGB-D sequence (``../shared/data/rgbd-pointing``, 76 frames; 16 with
``quick``) through :func:`deixis.rgbd.run.run_pipeline` (reading the PNGs, pose, segmentation, the
recogniser and the resolver; no annotation) and reports the median wall time per frame of the loop,
after the first frame. The reference is MediaPipe's pose landmarker alone (VIDEO mode, segmentation
masks on, as the pipeline runs it) on the same frames, decoded beforehand: the part of the loop no
code of deixis can make faster. ``speedup`` is then the share of the loop's time that is MediaPipe's:
1 / 1.2 = 0.83 or more means the loop runs within 1.2 times MediaPipe's time. ``extra`` gives the
sequential loop (``threads=False``) and the stage medians of the threaded one.

Needs ``../shared`` and the ``pose`` extra; skipped otherwise.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from deixis.bench import BenchContext, BenchResult

__all__ = ["BENCHMARKS", "mediapipe_alone"]

_SHARED = Path(__file__).resolve().parents[3] / ".." / "shared"
_FRAMES = _SHARED / "data" / "rgbd-pointing"
_MODEL = _SHARED / "models" / "pose_landmarker_full.task"


def mediapipe_alone(colors: list[np.ndarray], period: float, model: Path = _MODEL) -> list[float]:
    """Seconds per frame of MediaPipe's pose landmarker alone on ``colors`` (VIDEO mode, with masks)."""
    from deixis.pose.mediapipe import MediaPipePose

    out = []
    with MediaPipePose(model, masks=True, video=True) as pose:
        for i, color in enumerate(colors):
            t0 = time.perf_counter()
            pose.detect(color, timestamp_ms=round(1000 * i * period))
            out.append(time.perf_counter() - t0)
    return out


def _loop(ctx: BenchContext) -> BenchResult:
    if not (_FRAMES.is_dir() and _MODEL.is_file()):
        return BenchResult(
            "rgbd.loop", "skipped: ../shared/data/rgbd-pointing or the pose model not found", 0.0
        )
    try:
        import mediapipe  # noqa: F401
    except ImportError:
        return BenchResult("rgbd.loop", "skipped: mediapipe not installed (the pose extra)", 0.0)
    import dataclasses
    import itertools

    from deixis.gesture.recognizer import GestureConfig
    from deixis.model import load_model
    from deixis.perception.segment import preset
    from deixis.rgbd.run import run_pipeline
    from deixis.rgbd.sources import open_rgbd

    n = 16 if ctx.quick else 76
    model = load_model("NI-Elbow-Hand")

    def source() -> object:
        src = open_rgbd(_FRAMES, fps=5)
        return dataclasses.replace(src, frames=itertools.islice(src.frames, n), n_frames=n)

    colors = [f.color for f in itertools.islice(open_rgbd(_FRAMES, fps=5).frames, n)]
    alone = float(np.median(mediapipe_alone(colors, 0.2)[1:]))
    runs = {}
    for threads in (True, False):
        summary = run_pipeline(
            source(),  # type: ignore[arg-type]
            model,
            _MODEL,
            gesture=GestureConfig(hold_time=0.3),
            segment=preset("realsense"),
            threads=threads,
        )
        runs[threads] = summary.stage_ms
    loop = runs[True]["frame"] / 1000
    extra: dict[str, float | str] = {"frames": n, "sequential_loop_ms": round(runs[False]["frame"], 2)}
    extra.update({f"{k}_ms": round(v, 2) for k, v in runs[True].items() if k != "frame"})
    return BenchResult(
        "rgbd.loop",
        f"deixis run's loop per frame ({n} real RealSense frames, threads) vs MediaPipe alone",
        loop,
        alone,
        "MediaPipe pose landmarker alone (VIDEO mode, masks), frames decoded beforehand",
        extra,
    )


BENCHMARKS = {"rgbd.loop": _loop}
