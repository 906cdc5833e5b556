"""Simulation: pointing at the floor, at tables and forward, among everyday postures (docs/GESTURES.md).

Draws ``--people`` synthetic sessions (:mod:`deixis.gesture.evaluation`: people standing or seated,
1.5-1.95 m tall, either arm, pointing among waving, face touching, crossed arms, reaching, holding a
phone, resting; tracker-like noise, dropouts, timing jitter) from ``--seed`` and scores three
recognisers on the same sessions: the paper's two conditions alone, the extra evidence as it was
before the floor work (hand-drop and a 0.45 hand offset, no thigh or steep-pointing evidence), and
the current default. Prints a Markdown table (``--json`` for the numbers).

Usage (the table in docs/GESTURES.md; thresholds were chosen on ``--seed 1``, reported on ``--seed 2``)::

    .venv/bin/python scripts/gesture_postures_eval.py --seed 2 --people 200
    .venv/bin/python scripts/gesture_postures_eval.py --seed 1 --people 100     # the tuning set
    .venv/bin/python scripts/gesture_postures_eval.py --seed 1 --people 100 --set min_thigh_distance=0.35
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from typing import Any

import numpy as np


def _parse_set(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, _, value = item.partition("=")
        if value.lower() == "none":
            out[key.removesuffix("_deg")] = None
        elif key.endswith("_deg"):
            out[key[:-4]] = float(np.deg2rad(float(value)))
        else:
            out[key] = int(value) if value.isdigit() else float(value)
    return out


def _pct(x: float) -> str:
    return "-" if math.isnan(x) else f"{100 * x:.1f}%"


def main(argv: list[str] | None = None) -> int:
    """Run the posture evaluation and print its table (docs/GESTURES.md); returns the exit code."""
    from deixis.gesture.evaluation import NEGATIVES, POSITIVES, Evaluation, evaluate, make_sessions
    from deixis.gesture.recognizer import GestureConfig

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=2, help="seed of the sessions (1 is the tuning set)")
    parser.add_argument("--people", type=int, default=200, help="sessions (people) to draw")
    parser.add_argument("--set", nargs="*", default=[], help="overrides of the default: key=value (*_deg)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of the table")
    args = parser.parse_args(argv)

    default = replace(GestureConfig(), **_parse_set(args.set))
    recognisers = {
        "paper": GestureConfig.paper(),
        "before": GestureConfig(min_hand_offset=0.45, min_thigh_distance=None, phi_steep=None),
        "deixis": default,
    }
    sessions = make_sessions(args.people, args.seed)
    minutes = sum(s.duration for s in sessions) / 60.0
    frames = sum(len(t) for s in sessions for t in s.stream.tracks)
    results: dict[str, Evaluation] = {k: evaluate(cfg, sessions=sessions) for k, cfg in recognisers.items()}
    if args.json:
        out = {
            "seed": args.seed,
            "people": args.people,
            "minutes": round(minutes, 2),
            "frames": frames,
            "config": default.to_dict(),
            "results": {k: ev.to_dict() for k, ev in results.items()},
        }
        json.dump(out, sys.stdout, indent=2)
        print()
        return 0

    names = list(results)
    print(
        f"simulation: seed {args.seed}, {args.people} people, {minutes:.1f} min, {frames} frames; "
        f"{results['deixis'].everyday_minutes:.1f} min of everyday postures; pointing poses drawn again "
        f"(arm through a thigh, forearm off target): {results['deixis'].redrawn}"
    )
    print()
    print("| case (simulation) | holds | " + " | ".join(f"{n}: found" for n in names) + " |")
    print("|---|---|" + "---|" * len(names))
    for case in POSITIVES:
        row = [results[n].cases[case] for n in names]
        cells = [f"{c.found} ({_pct(c.recall)})" for c in row]
        print(f"| pointing: {case} | {row[0].holds} | " + " | ".join(cells) + " |")
    for label, c0 in results[names[0]].by_distance.items():
        cells = [
            f"{results[n].by_distance[label].found} ({_pct(results[n].by_distance[label].recall)})"
            for n in names
        ]
        print(f"| pointing: {label} | {c0.holds} | " + " | ".join(cells) + " |")
    print()
    print("| case (simulation) | minutes | " + " | ".join(f"{n}: false" for n in names) + " |")
    print("|---|---|" + "---|" * len(names))
    for case in NEGATIVES:
        row = [results[n].cases[case] for n in names]
        print(f"| {case} | {row[0].minutes:.1f} | " + " | ".join(str(c.false) for c in row) + " |")
    print()
    print("| overall (simulation) | " + " | ".join(names) + " |")
    print("|---|" + "---|" * len(names))
    rows = {
        "recall, floor": [_pct(results[n].recall_of("floor")) for n in names],
        "recall, all pointing": [_pct(results[n].recall) for n in names],
        "precision": [_pct(results[n].precision) for n in names],
        "false detections": [str(results[n].false) for n in names],
        "of which a second detection of one hold": [str(results[n].split) for n in names],
        "wrong arm": [str(results[n].wrong_arm) for n in names],
        "false + wrong arm per minute of everyday postures": [
            f"{results[n].false_per_minute:.2f}" for n in names
        ],
        "false + wrong arm per minute of recording": [
            f"{(results[n].false + results[n].wrong_arm) / minutes:.2f}" for n in names
        ],
    }
    for label, cells in rows.items():
        print(f"| {label} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
