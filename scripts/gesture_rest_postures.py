"""Simulation: which postures fire the paper's recogniser, and which the default one (docs/GESTURES.md).

For each rest posture of :class:`deixis.sim.people.SyntheticPerson` (standing and seated) and a few
pointing postures, print the per-frame features of the right arm (:mod:`deixis.gesture.conditions`)
and the number of gestures found in 10 s of it (30 Hz, 3 mm joint noise) by the paper's two conditions
alone (``GestureConfig.paper()``) and by the default recogniser.

Usage::

    .venv/bin/python scripts/gesture_rest_postures.py
"""

from __future__ import annotations

import numpy as np


def main() -> int:
    from deixis.gesture.conditions import arm_features, body_axis_point
    from deixis.gesture.recognizer import GestureConfig, GestureRecognizer
    from deixis.gesture.synthetic import Segment, scripted_stream
    from deixis.sim.people import RESTS, SyntheticPerson
    from deixis.skeleton.joints import Joint

    cols = f"{'forearm':>8s} {'elbow':>6s} {'offset':>7s} {'drop':>6s} {'paper':>6s} {'deixis':>7s}"
    header = f"{'posture':32s} {cols}"
    print("simulation; features of the right arm (deg, deg, arm lengths, arm lengths); gestures in 10 s")
    print(header)
    for seated in (False, True):
        person = SyntheticPerson(seated=seated)
        rests = [r for r in RESTS if r != ("standing" if seated else "seated_lap")]
        cases: list[tuple[str, Segment]] = [(r, Segment("rest", 10.0, posture=r)) for r in rests]
        cases += [
            (f"point at {t}", Segment("point", 10.0, target=t))
            for t in ((2.0, 0.5, 0.8), (1.5, -1.0, 0.4), (1.0, 0.5, 0.0), (3.0, 0.0, 2.5))
        ]
        for name, seg in cases:
            stream, _ = scripted_stream([seg], person=person, noise=0.003, rng=0)
            tr = stream.tracks[0]
            joints = {j: tr.joint(j) for j in tr.joints}
            f = arm_features(
                joints[Joint.RIGHT_ELBOW],
                joints[Joint.RIGHT_HAND],
                joints[Joint.RIGHT_SHOULDER],
                body_axis_point(joints, len(tr)),
                stream.up,
            )
            med = {k: float(np.median(v)) for k, v in f.items()}
            n_paper = len(GestureRecognizer(GestureConfig.paper()).detect(stream))
            n_default = len(GestureRecognizer().detect(stream))
            label = ("seated " if seated else "standing ") + name
            print(
                f"{label:32s} {np.degrees(med['forearm_angle']):8.1f} {np.degrees(med['elbow_angle']):6.1f} "
                f"{med['hand_offset']:7.2f} {med['hand_drop']:6.2f} {n_paper:6d} {n_default:7d}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
