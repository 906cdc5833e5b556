"""The depth lift on the real RGB-D frames: frame 9's pinky, and the time per frame (docs/GESTURES.md).

Runs MediaPipe (video mode, 5 frames a second, with the person mask) over the frames of
``../shared/data/rgbd-pointing``, lifts the 33 landmarks with :func:`deixis.pose.lift.lift` as the
RGB-D pipeline does, and prints

* for frame 9 (``--frame``): the right pinky's and wrist's window depths, whether the pinky was
  rejected, and the hand's depth jump and forearm swing from the frame before, without and with the
  person mask and limb check;
* every landmark the limb check rejected over the sequence;
* the time to lift one frame (median of ``--repeat`` runs over all frames): the per-landmark loop
  the lift used to be, and the vectorised lift without and with the mask and limb check.

Usage::

    .venv/bin/python scripts/pose_lift_check.py
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "rgbd-pointing"
MODEL = ROOT.parent / "shared" / "models" / "pose_landmarker_full.task"


def _loop_lift(px: Any, conf: Any, depth: Any, fx: float, fy: float, cx: float, cy: float) -> Any:
    """The lift as it was: one landmark at a time, np.percentile of each 7x7 window."""
    h, w = depth.shape
    out = np.full((px.shape[0], 3), np.nan)
    conf = conf.copy()
    for i, (u, v) in enumerate(px):
        if not (np.isfinite(u) and np.isfinite(v)) or not (0 <= u < w and 0 <= v < h):
            conf[i] = 0.0
            continue
        iu, iv = int(u), int(v)
        patch = depth[max(0, iv - 3) : iv + 4, max(0, iu - 3) : iu + 4]
        valid = patch[np.isfinite(patch) & (patch > 0) & (patch < 10.0)]
        if valid.size == 0:
            conf[i] = 0.0
            continue
        z = float(np.percentile(valid, 25.0))
        ray = np.array([(u - cx) / fx, (v - cy) / fy, 1.0])
        out[i] = ray * z + 0.02 * ray / np.linalg.norm(ray)
    return out, conf


def main(argv: list[str] | None = None) -> int:
    """Print the lift's effect on the real frames; returns the exit code."""
    import cv2

    from deixis.perception.intrinsics import load_intrinsics
    from deixis.pose.lift import lift
    from deixis.pose.mediapipe import LANDMARK_NAMES, MediaPipePose

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DATA)
    parser.add_argument("--model", type=Path, default=MODEL)
    parser.add_argument("--frame", type=int, default=9)
    parser.add_argument("--repeat", type=int, default=20)
    args = parser.parse_args(argv)
    k = load_intrinsics(args.data / "cam_params_realsense.json")
    names = sorted(p.stem for p in (args.data / "color").glob("*.png"))
    frames = []
    with MediaPipePose(args.model, masks=True, video=True) as mp:
        for i, name in enumerate(names):
            color = cv2.imread(str(args.data / "color" / f"{name}.png"))[:, :, ::-1].copy()
            depth = cv2.imread(str(args.data / "depth" / f"{name}.png"), cv2.IMREAD_UNCHANGED) / 1000.0
            (person,) = mp.detect(color, timestamp_ms=200 * i)
            frames.append((person, depth))
    K = (k.fx, k.fy, k.cx, k.cy)
    idx = {n: LANDMARK_NAMES.index(n) for n in ("right_elbow", "right_wrist", "right_pinky", "right_index")}

    def hand_and_forearm(i: int, **kw: Any) -> tuple[Any, Any, Any]:
        person, depth = frames[i]
        out = lift(person.pixels, person.confidence, depth, *K, **kw)
        hand = out.positions[[idx["right_wrist"], idx["right_index"], idx["right_pinky"]]].mean(axis=0)
        forearm = hand - out.positions[idx["right_elbow"]]
        return out, hand, forearm / np.linalg.norm(forearm)

    f = args.frame
    for label, kw in (
        ("window only (as before)", {"limbs": None}),
        ("person mask + limb check", {"use_mask": True}),
    ):
        opts = dict(kw)
        use_mask = opts.pop("use_mask", False)
        a = hand_and_forearm(f - 1, **opts, **({"mask": frames[f - 1][0].mask} if use_mask else {}))
        b = hand_and_forearm(f, **opts, **({"mask": frames[f][0].mask} if use_mask else {}))
        out = b[0]
        swing = np.degrees(np.arccos(np.clip(a[2] @ b[2], -1.0, 1.0)))
        print(
            f"frame {f}, {label}: pinky window {1000 * out.window_depth[idx['right_pinky']]:.0f} mm, "
            f"wrist {1000 * out.window_depth[idx['right_wrist']]:.0f} mm, pinky rejected "
            f"{bool(out.rejected[idx['right_pinky']])}; hand depth jump from frame {f - 1} "
            f"{100 * (b[1][2] - a[1][2]):.1f} cm, forearm swing {swing:.1f} deg"
        )
    rejected = []
    for i, (person, depth) in enumerate(frames):
        out = lift(person.pixels, person.confidence, depth, *K, mask=person.mask)
        rejected += [f"{names[i]}:{LANDMARK_NAMES[j]}" for j in np.flatnonzero(out.rejected)]
    print(f"rejected by the limb check over {len(frames)} frames: {len(rejected)}: {', '.join(rejected)}")

    def per_frame(fn: Any) -> float:
        runs = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            for person, depth in frames:
                fn(person, depth)
            runs.append((time.perf_counter() - t0) / len(frames))
        return 1000 * float(np.median(runs))

    loop = per_frame(lambda p, d: _loop_lift(p.pixels, p.confidence, d, *K))
    plain = per_frame(lambda p, d: lift(p.pixels, p.confidence, d, *K, limbs=None))
    full = per_frame(lambda p, d: lift(p.pixels, p.confidence, d, *K, mask=p.mask))
    print(
        f"ms per frame (median of {args.repeat} runs over {len(frames)} frames): loop {loop:.2f}, "
        f"vectorised {plain:.2f}, vectorised with mask and limb check {full:.2f}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
