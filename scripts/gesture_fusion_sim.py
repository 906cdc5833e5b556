"""Simulation: how much fusing a pointing hold helps against tracker noise (docs/GESTURES.md).

A synthetic person (:class:`deixis.sim.people.SyntheticPerson`) points at a target with an exact
elbow-hand ray; a hold of ``--frames`` frames (default 30: the paper's 1 s at 30 Hz) gets independent
Gaussian noise of ``sigma`` metres on every joint coordinate, and optionally a share of outlier frames
whose hand is displaced by ``--outlier-size`` metres (a tracker's glitch that the recogniser's
``extend_radius`` still lets through). For each setting the script reports the RMS angle between the
elbow-hand ray and the true one for: one frame, the joint-wise median (deixis' default fusion) and the
joint-wise mean over the hold.

Usage::

    .venv/bin/python scripts/gesture_fusion_sim.py              # the table in docs/GESTURES.md
    .venv/bin/python scripts/gesture_fusion_sim.py --trials 2000 --frames 15
"""

from __future__ import annotations

import argparse
import json

import numpy as np


def run(
    trials: int, frames: int, sigmas: list[float], outliers: list[float], size: float, seed: int
) -> list[dict[str, float]]:
    """The RMS ray errors of one frame, the median and the mean, per noise and outlier setting."""
    from deixis.gesture.recognizer import _fuse
    from deixis.sim.people import SyntheticPerson
    from deixis.skeleton.joints import Joint

    rng = np.random.default_rng(seed)
    person = SyntheticPerson()
    rows = []
    for sigma in sigmas:
        for share in outliers:
            errs: dict[str, list[float]] = {"single_frame": [], "median": [], "mean": []}
            for _ in range(trials):
                target = np.array([rng.uniform(1.5, 3.0), rng.uniform(-1.5, 1.5), rng.uniform(0.2, 1.6)])
                pose = person.point_at(target, errors={"elbow-hand": (0.0, 0.0)})
                joints = [Joint.RIGHT_ELBOW, Joint.RIGHT_HAND]
                base = np.stack([pose.joints[j] for j in joints])
                truth = base[1] - base[0]
                truth /= np.linalg.norm(truth)
                pos = base[None] + rng.normal(0.0, sigma, size=(frames, 2, 3))
                bad = rng.uniform(size=frames) < share
                kick = rng.normal(size=(int(bad.sum()), 3))
                pos[bad, 1] += size * kick / np.linalg.norm(kick, axis=1, keepdims=True)
                for name, fused in (
                    ("single_frame", pos[0]),
                    ("median", _fuse(pos, "median")),
                    ("mean", _fuse(pos, "mean")),
                ):
                    d = fused[1] - fused[0]
                    d /= np.linalg.norm(d)
                    errs[name].append(float(np.degrees(np.arccos(np.clip(d @ truth, -1.0, 1.0)))))
            row = {"sigma_m": sigma, "outlier_share": share}
            for name, values in errs.items():
                row[f"{name}_rms_deg"] = round(float(np.sqrt(np.mean(np.square(values)))), 2)
            rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    """Print the table (docs/GESTURES.md); returns the exit code."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--trials", type=int, default=500)
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--sigmas", type=float, nargs="*", default=[0.005, 0.01, 0.02])
    parser.add_argument("--outliers", type=float, nargs="*", default=[0.0, 0.1])
    parser.add_argument("--outlier-size", type=float, default=0.08)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    rows = run(args.trials, args.frames, args.sigmas, args.outliers, args.outlier_size, args.seed)
    print(
        json.dumps(
            {"data": "simulation", "frames": args.frames, "trials": args.trials, "rows": rows}, indent=2
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
