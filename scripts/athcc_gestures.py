"""Gesture recognition on the real ATHCC trajectories: detection counts, timing, and fusing the hold.

Every ATHCC repetition (``raw_data/<pid>/collection_<cid>.csv``, 50 Hz motion capture) starts at a rest
posture, moves, and holds one pointing posture until the button press, which is the last sample. This
script runs :class:`deixis.gesture.GestureRecognizer` over each repetition through the ATHCC skeleton
reader and reports:

* the share of repetitions with exactly one gesture, and that gesture being the final hold (its end
  within ``--end-tolerance`` of the last sample);
* false detections (gestures that are not the final hold) and misses;
* onset, firing and end times relative to the endpoint (the button press);
* with ``--fusion``: the angular error of single frames vs the fused hold, scored with an
  :class:`~deixis.model.AngularErrorModel` fitted on the ``--fit-pids`` participants and evaluated on
  ``--pids``: spread of (theta, psi), median D of the true target, and how often the true target is
  the nearest of the participant's 27 targets.

Usage (the figures in docs/GESTURES.md)::

    .venv/bin/python scripts/athcc_gestures.py --pids 1-4            # tuning set
    .venv/bin/python scripts/athcc_gestures.py --pids 5-13 --fusion  # held out, reported
    .venv/bin/python scripts/athcc_gestures.py --pids 5-13 --paper   # the paper's two conditions only

The data has no licence: results may be reported, the data never copied.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_DATA = ROOT.parent / "shared" / "data" / "athcc"


def _pids(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out += list(range(int(a), int(b) + 1))
        elif part:
            out.append(int(part))
    return out


def _pct(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"n": 0, "median": None, "p5": None, "p25": None, "p75": None, "p95": None}
    a = np.asarray(values)
    return {
        "n": int(a.size),
        "median": round(float(np.median(a)), 3),
        "p5": round(float(np.percentile(a, 5)), 3),
        "p25": round(float(np.percentile(a, 25)), 3),
        "p75": round(float(np.percentile(a, 75)), 3),
        "p95": round(float(np.percentile(a, 95)), 3),
    }


def _parse_set(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, _, value = item.partition("=")
        if value.lower() == "none":
            out[key] = None
        elif key.endswith("_deg"):
            out[key[:-4]] = float(np.deg2rad(float(value)))
        else:
            try:
                out[key] = int(value) if value.isdigit() else float(value)
            except ValueError:
                out[key] = value
    return out


def detect_all(data: Path, pids: list[int], config: Any) -> list[dict[str, Any]]:
    """Run the recogniser over every repetition of ``pids``; one record per repetition."""
    from deixis.gesture.recognizer import GestureRecognizer
    from deixis.skeleton.readers import read_skeleton
    from deixis.skeleton.readers.athcc import read_participants, read_targets, trajectory_ids

    parts = read_participants(data)
    targets = read_targets(data)
    rec = GestureRecognizer(config)
    out = []
    for pid, cid in trajectory_ids(data):
        if pid not in pids:
            continue
        path = data / "raw_data" / str(pid) / f"collection_{cid}.csv"
        stream = read_skeleton(path, format="athcc", participants=parts, targets=targets)
        gestures = rec.detect(stream)
        out.append(
            {
                "pid": pid,
                "cid": cid,
                "stream": stream,
                "end_time": float(stream.end),
                "target": targets[(pid, cid)],
                "gestures": gestures,
            }
        )
    return out


def final_stillness(record: dict[str, Any], radius: float) -> float:
    """Seconds before the endpoint during which elbow and hand stay within ``radius`` of where they end."""
    from deixis.skeleton.joints import Joint

    track = record["stream"].tracks[0]
    e, h = track.joint(Joint.RIGHT_ELBOW), track.joint(Joint.RIGHT_HAND)
    d = np.maximum(np.linalg.norm(e - e[-1], axis=1), np.linalg.norm(h - h[-1], axis=1))
    k = len(d) - 1
    while k > 0 and d[k - 1] <= radius:
        k -= 1
    return float(track.time[-1] - track.time[k])


def summarize(records: list[dict[str, Any]], end_tolerance: float, radius: float = 0.05) -> dict[str, Any]:
    """Detection shares and timing relative to the endpoint."""
    n = len(records)
    still = [final_stillness(r, radius) for r in records]
    exactly_one = one_true = missed = 0
    false_total = 0
    reps_with_false = 0
    onset, fired, end, duration = [], [], [], []
    for r in records:
        gs = r["gestures"]
        t_end = r["end_time"]
        true = [g for g in gs if g.end >= t_end - end_tolerance]
        false = [g for g in gs if g.end < t_end - end_tolerance]
        false_total += len(false)
        reps_with_false += bool(false)
        if len(gs) == 1:
            exactly_one += 1
            one_true += len(true) == 1
        if not true:
            missed += 1
        else:
            g = true[-1]
            onset.append(g.onset - t_end)
            fired.append(g.fired - t_end)
            end.append(g.end - t_end)
            duration.append(g.duration)
    return {
        "repetitions": n,
        "exactly_one_gesture": round(exactly_one / n, 4) if n else None,
        "exactly_one_and_it_is_the_final_hold": round(one_true / n, 4) if n else None,
        "final_hold_missed": round(missed / n, 4) if n else None,
        "false_detections": false_total,
        "false_detections_per_repetition": round(false_total / n, 4) if n else None,
        "repetitions_with_a_false_detection": round(reps_with_false / n, 4) if n else None,
        "onset_minus_endpoint_s": _pct(onset),
        "fired_minus_endpoint_s": _pct(fired),
        "end_minus_endpoint_s": _pct(end),
        "hold_duration_s": _pct(duration),
        f"final_stillness_within_{radius}_m_s": _pct(still),
        "share_final_stillness_below_hold_time": None,
    }


def _fused_angles(records: list[dict[str, Any]], end_tolerance: float, ray: str) -> dict[str, list[Any]]:
    """Per variant: (theta, psi) of the true target in the variant's hand frame, and the pose used."""
    from deixis.geometry.angles import angles_from_points
    from deixis.geometry.frames import hand_frames
    from deixis.gesture.recognizer import _fuse
    from deixis.skeleton.pose import Pose

    variants: dict[str, list[Any]] = {
        k: [] for k in ("onset_frame", "endpoint_frame", "hold_median", "hold_mean", "whole_hold_median")
    }
    for r in records:
        t_end = r["end_time"]
        true = [g for g in r["gestures"] if g.end >= t_end - end_tolerance]
        if not true:
            continue
        g = true[-1]
        track = r["stream"].tracks[0]
        t = track.time
        first = track.between(g.onset, g.onset + 1.0 + 1e-9)
        whole = track.between(g.onset, g.end + 1e-9)
        picks = {
            "onset_frame": track.positions[int(np.searchsorted(t, g.onset))][None],
            "endpoint_frame": track.positions[-1][None],
            "hold_median": first.positions,
            "hold_mean": first.positions,
            "whole_hold_median": whole.positions,
        }
        for name, pos in picks.items():
            fused = _fuse(pos, "mean" if name == "hold_mean" else "median")
            pose = Pose({j: fused[k] for k, j in enumerate(track.joints) if not np.isnan(fused[k, 0])})
            rr = pose.ray(ray, "right")
            rot = hand_frames(rr.direction, pose.up)
            ang, _ = angles_from_points(r["target"][None], rr.origin, rot)
            variants[name].append((r["pid"], r["cid"], ang.reshape(2), pose, r["target"]))
    return variants


def fusion_report(
    fit_records: list[dict[str, Any]], records: list[dict[str, Any]], end_tolerance: float, ray: str
) -> dict[str, Any]:
    """Single frame vs fused hold: a model fitted on ``fit_records`` (same variant), scored on ``records``."""
    from deixis.model.angular import AngularErrorModel

    fit = _fused_angles(fit_records, end_tolerance, ray)
    test = _fused_angles(records, end_tolerance, ray)
    out: dict[str, Any] = {}
    for name in test:
        train = np.array([v[2] for v in fit[name]])
        model = AngularErrorModel(ray).fit_angles(train)
        angles = np.array([v[2] for v in test[name]])
        d_true = model.distance_from_angles(angles)
        top1 = 0
        for pid, _cid, _ang, pose, target in test[name]:
            grid = np.unique(np.round(np.array([v[4] for v in test[name] if v[0] == pid]), 6), axis=0)
            d = model.distances(pose, grid, arm="right")
            top1 += bool(np.allclose(grid[int(np.argmin(d))], target, atol=1e-6))
        out[name] = {
            "n": int(angles.shape[0]),
            "std_theta_deg": round(float(np.rad2deg(angles[:, 0].std(ddof=1))), 2),
            "std_psi_deg": round(float(np.rad2deg(angles[:, 1].std(ddof=1))), 2),
            "mean_theta_deg": round(float(np.rad2deg(angles[:, 0].mean())), 2),
            "mean_psi_deg": round(float(np.rad2deg(angles[:, 1].mean())), 2),
            "median_D_true_target": round(float(np.median(d_true)), 3),
            "share_D_true_below_2": round(float(np.mean(d_true <= 2.0)), 4),
            "top1_accuracy": round(top1 / max(1, angles.shape[0]), 4),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    """Detect the gestures of the ``--pids`` repetitions and print the report as JSON; 2 without the data."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA, help="ATHCC dataset folder")
    parser.add_argument("--pids", default="5-13", help="participants to report, e.g. 5-13 or 1,2,3")
    parser.add_argument("--fit-pids", default="1-4", help="participants the fusion model is fitted on")
    parser.add_argument("--paper", action="store_true", help="the paper's two conditions only")
    parser.add_argument("--set", nargs="*", default=[], help="config overrides key=value (angles *_deg)")
    parser.add_argument("--fusion", action="store_true", help="also measure single frame vs fused hold")
    parser.add_argument("--ray", default="elbow-hand", help="ray for --fusion (elbow-hand, head-hand)")
    parser.add_argument(
        "--end-tolerance",
        type=float,
        default=0.1,
        help="s: a gesture ending this close to the last sample is the final hold",
    )
    args = parser.parse_args(argv)
    if not args.data.is_dir():
        print(f"ATHCC data not found at {args.data}", file=sys.stderr)
        return 2
    from deixis.gesture.recognizer import GestureConfig

    config = GestureConfig.paper() if args.paper else GestureConfig()
    config = replace(config, **_parse_set(args.set))
    pids = _pids(args.pids)
    records = detect_all(args.data, pids, config)
    report: dict[str, Any] = {
        "data": "ATHCC raw trajectories (real motion capture, 50 Hz)",
        "pids": pids,
        "config": config.to_dict(),
        "end_tolerance_s": args.end_tolerance,
        "detection": summarize(records, args.end_tolerance, config.hold_radius),
    }
    still = [final_stillness(r, config.hold_radius) for r in records]
    report["detection"]["share_final_stillness_below_hold_time"] = round(
        float(np.mean(np.asarray(still) < config.hold_time)), 4
    )
    if args.fusion:
        fit_records = detect_all(args.data, _pids(args.fit_pids), config)
        report["fusion"] = {
            "ray": args.ray,
            "model_fitted_on_pids": _pids(args.fit_pids),
            "variants": fusion_report(fit_records, records, args.end_tolerance, args.ray),
        }
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
