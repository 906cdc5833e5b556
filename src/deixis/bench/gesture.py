"""Benchmarks of gesture recognition (paper Sec. 3.2): recogniser throughput over a long recording.

The product's path (:meth:`deixis.gesture.GestureRecognizer.detect`: per-frame conditions computed
once, batched, then one incremental window per arm) against a naive per-frame reference that, at
every frame, rebuilds the last ``hold_time`` seconds from the whole history and recomputes every
condition for every frame in it: what a literal reading of "at each frame, check the last 0.5 s" does.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from deixis.bench import BenchContext, BenchResult, time_call

__all__ = ["BENCHMARKS", "naive_fire_times"]


def _recording(minutes: float, seed: int) -> Any:
    from deixis.gesture.synthetic import Segment, pointing_script, scripted_stream

    rng = np.random.default_rng(seed)
    script: list[Segment] = []
    while sum(s.duration for s in script) < minutes * 60:
        target = (float(rng.uniform(1.5, 3.0)), float(rng.uniform(-1.5, 1.5)), float(rng.uniform(0.5, 1.6)))
        script += pointing_script(
            target, arm=str(rng.choice(["right", "left"])), before=float(rng.uniform(1, 4))
        )
    stream, _ = scripted_stream(script, rate=30, noise=0.004, rng=seed)
    return stream


def naive_fire_times(track: Any, up: Any, config: Any) -> list[tuple[str, float]]:
    """Reference: (arm, time) of every frame whose last ``hold_time`` seconds pass the conditions."""
    from deixis.gesture.conditions import arm_features, body_axis_point
    from deixis.gesture.recognizer import _static_ok
    from deixis.skeleton.joints import Joint

    out: list[tuple[str, float]] = []
    t = track.time
    for arm in config.arms:
        for i in range(len(track)):
            lo = i
            while lo > 0 and t[lo] > t[i] - config.hold_time:
                lo -= 1
            if t[i] - t[lo] < config.hold_time:
                continue
            window = track.take(np.arange(lo, i + 1))
            joints = {j: window.joint(j, config.min_confidence) for j in window.joints}
            e, h = joints[Joint(f"{arm}_elbow")], joints[Joint(f"{arm}_hand")]
            feats = arm_features(
                e, h, joints[Joint(f"{arm}_shoulder")], body_axis_point(joints, len(window)), up
            )
            ok = _static_ok(feats, config)
            near = (np.linalg.norm(e - np.median(e, axis=0), axis=1) <= config.hold_radius) & (
                np.linalg.norm(h - np.median(h, axis=0), axis=1) <= config.hold_radius
            )
            if ok.mean() >= config.min_good and near.mean() >= config.min_good and ok[0] and near[0]:
                out.append((arm, float(t[i])))
    return out


def recognise_long_recording(ctx: BenchContext) -> BenchResult:
    """Frames per second of the recogniser over a 30 Hz recording with a gesture every few seconds."""
    from deixis.gesture.recognizer import GestureRecognizer

    minutes = 0.5 if ctx.quick else 5.0
    stream = _recording(minutes, ctx.seed)
    rec = GestureRecognizer()
    track = stream.tracks[0]
    n = len(track)
    repeat = max(1, ctx.repeat // 10)
    t = time_call(lambda: rec.detect(stream), repeat, warmup=1)
    # The reference is slow: time it on the first tenth and scale per frame.
    part = track.take(np.arange(max(10, n // 10)))
    t_ref = time_call(lambda: naive_fire_times(part, stream.up, rec.config), 1, warmup=0) * n / len(part)
    gestures = len(rec.detect(stream))
    return BenchResult(
        name="gesture.recognise_30hz",
        description=f"recognise gestures in {minutes:g} min of 30 Hz skeleton ({n:,} frames, both arms)",
        seconds=t,
        reference_seconds=t_ref,
        reference="naive per-frame window rebuild and re-evaluation",
        extra={"frames": float(n), "frames_per_s": n / t, "gestures": float(gestures)},
    )


BENCHMARKS = {"gesture.recognise_30hz": recognise_long_recording}
