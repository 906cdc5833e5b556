"""Benchmark of ``deixis run``'s frame loop against MediaPipe's detection alone, in the same process.

``rgbd.loop`` runs the real RGB-D sequence (``--data``, by default ``../shared/data/rgbd-pointing``,
76 frames; 16 with ``quick``) through :func:`deixis.rgbd.run.run_pipeline` (reading the PNGs, pose,
segmentation, the recogniser and the resolver; no annotation) and takes the median wall time per
frame of the loop, after the first frame. The anchor is MediaPipe's pose landmarker alone (VIDEO
mode, segmentation masks on, as the pipeline runs it) on the same frames, decoded beforehand: the
part of the loop no code of deixis can make faster. The anchor, the loop with ``threads`` (MediaPipe
in its worker process, :mod:`deixis.pose.worker`) and the sequential loop (``threads=False``) take
turns in ``min(repeat, 5)`` rounds (the order rotating), with a fourth: the threaded loop on the
frames decoded beforehand (``decoded_*``: what the loop costs when the frames come decoded, as a live
camera's do), so load that comes and goes falls on all four; ``time / anchor`` is the median of the
rounds' medians over the anchor's, and ``extra`` has each round's ratio (``ratio_low``,
``ratio_high``), the sequential and decoded loops' medians and ratios, and the stage medians.

It also gives the floor the ratio cannot go under when no second core is free: CPU seconds per
frame (``time.process_time``, every thread of the process) of the sequential loop against
MediaPipe's alone (``cpu_floor``). With two idle cores the work beside MediaPipe (decoding,
segmentation, the lift and the resolver) can hide behind it; on one core it adds up.

Needs the frames, ``../shared/models/pose_landmarker_full.task`` and the ``pose`` extra; skipped
(saying so) otherwise.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from deixis.bench import BenchContext, BenchResult

__all__ = ["BENCHMARKS", "mediapipe_alone"]

_SHARED = Path(__file__).resolve().parents[3] / ".." / "shared"
_MODEL = _SHARED / "models" / "pose_landmarker_full.task"


def mediapipe_alone(
    colors: list[np.ndarray], period: float, model: Path = _MODEL, *, cpu: bool = False
) -> list[float]:
    """Seconds per frame of MediaPipe's pose landmarker alone on ``colors`` (VIDEO mode, with masks).

    Wall seconds, or with ``cpu`` the process's CPU seconds (every thread's) per frame.
    """
    from deixis.pose.mediapipe import MediaPipePose

    clock = time.process_time if cpu else time.perf_counter
    out = []
    with MediaPipePose(model, masks=True, video=True) as pose:
        for i, color in enumerate(colors):
            t0 = clock()
            pose.detect(color, timestamp_ms=round(1000 * i * period))
            out.append(clock() - t0)
    return out


def _loop(ctx: BenchContext) -> BenchResult:
    frames = ctx.frames()
    if frames is None or not _MODEL.is_file():
        where = ctx.data if frames is None else _MODEL
        return BenchResult("rgbd.loop", f"skipped: {where} not found (the frames or the pose model)", 0.0)
    try:
        import mediapipe  # noqa: F401
    except ImportError:
        return BenchResult("rgbd.loop", "skipped: mediapipe not installed (the pose extra)", 0.0)
    import dataclasses
    import itertools

    from deixis.gesture.recognizer import GestureConfig
    from deixis.model import load_model
    from deixis.perception.segment import preset
    from deixis.rgbd.pipeline import FrameResult
    from deixis.rgbd.run import run_pipeline
    from deixis.rgbd.sources import RGBDSource, open_rgbd

    n = 16 if ctx.quick else 76
    model = load_model("NI-Elbow-Hand")

    decoded = list(itertools.islice(open_rgbd(frames, fps=5).frames, n))

    def source(in_memory: bool = False) -> RGBDSource:
        src = open_rgbd(frames, fps=5)
        taken = iter(decoded) if in_memory else itertools.islice(src.frames, n)
        return dataclasses.replace(src, frames=taken, n_frames=n)

    def loop(threads: bool, in_memory: bool = False) -> dict[str, float]:
        ticks: list[float] = []

        def tick(result: FrameResult) -> None:
            if not result.end_of_stream:
                ticks.append(time.process_time())

        summary = run_pipeline(
            source(in_memory), model, _MODEL, gesture=GestureConfig(hold_time=0.3),
            segment=preset("realsense"), threads=threads, on_result=tick,
        )  # fmt: skip
        out = dict(summary.stage_ms)
        out["cpu"] = 1000 * float(np.median(np.diff(ticks)[1:])) if len(ticks) > 2 else float("nan")
        return out

    colors = [f.color for f in decoded]
    rounds = min(ctx.repeat, 5)
    alone: list[float] = []
    alone_cpu: list[float] = []
    runs: dict[str, list[dict[str, float]]] = {"threads": [], "sequential": [], "decoded": []}
    for r in range(rounds):
        for job in np.roll(np.arange(4), -r):
            if job == 0:
                alone.append(1000 * float(np.median(mediapipe_alone(colors, 0.2)[1:])))
                alone_cpu.append(1000 * float(np.median(mediapipe_alone(colors, 0.2, cpu=True)[1:])))
            elif job == 1:
                runs["threads"].append(loop(threads=True))
            elif job == 2:
                runs["sequential"].append(loop(threads=False))
            else:
                runs["decoded"].append(loop(threads=True, in_memory=True))
    ratios = [t["frame"] / a for t, a in zip(runs["threads"], alone, strict=True)]
    loop_ms = [t["frame"] for t in runs["threads"]]

    def med(values: list[float]) -> float:
        return float(np.median(values))

    def per_round(kind: str) -> list[float]:
        return [t["frame"] / a for t, a in zip(runs[kind], alone, strict=True)]

    extra: dict[str, float | str] = {
        "frames": n,
        "rounds": rounds,
        "ratio_low": round(min(ratios), 3),
        "ratio_high": round(max(ratios), 3),
        "sequential_loop_ms": round(med([t["frame"] for t in runs["sequential"]]), 2),
        "sequential_ratio": round(med(per_round("sequential")), 3),
        "decoded_loop_ms": round(med([t["frame"] for t in runs["decoded"]]), 2),
        "decoded_ratio": round(med(per_round("decoded")), 3),
        "sequential_cpu_ms": round(med([t["cpu"] for t in runs["sequential"]]), 2),
        "mediapipe_cpu_ms": round(med(alone_cpu), 2),
        "cpu_floor": round(med([t["cpu"] for t in runs["sequential"]]) / med(alone_cpu), 3),
    }
    for k in runs["threads"][0]:
        if k not in ("frame", "cpu"):
            extra[f"{k}_ms"] = round(med([t[k] for t in runs["threads"]]), 2)
    return BenchResult(
        "rgbd.loop",
        f"deixis run's loop per frame ({n} real RealSense frames; MediaPipe in its worker process)",
        med(loop_ms) / 1000,
        extra=extra,
        anchor="MediaPipe pose landmarker alone (VIDEO mode, masks), frames decoded beforehand",
        anchor_seconds=med(alone) / 1000,
        seconds_range=(min(loop_ms) / 1000, max(loop_ms) / 1000),
    )


BENCHMARKS = {"rgbd.loop": _loop}
