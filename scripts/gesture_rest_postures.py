"""Simulation: which postures fire the paper's recogniser, and which the default one (docs/GESTURES.md).

For everyday postures of :class:`deixis.sim.people.SyntheticPerson` (standing and seated) and a few
pointing postures (at the floor, a table, forward), print the per-frame features of the right arm
(:mod:`deixis.gesture.conditions`) and the number of gestures found in 10 s of it (30 Hz, 3 mm joint
noise) by the paper's two conditions alone (``GestureConfig.paper()``), by the extra evidence as it
was before the floor work (hand drop, 0.45 offset, no thigh or steep-pointing evidence) and by the
default recogniser.

Usage::

    .venv/bin/python scripts/gesture_rest_postures.py
"""

from __future__ import annotations

import numpy as np


def main() -> int:
    """Print each posture's features and gesture counts; returns the exit code."""
    from deixis.gesture.conditions import arm_features, body_axis_point, thigh_segments
    from deixis.gesture.recognizer import GestureConfig, GestureRecognizer
    from deixis.gesture.synthetic import Segment, scripted_stream
    from deixis.sim.people import SyntheticPerson
    from deixis.skeleton.joints import Joint

    recognisers = {
        "paper": GestureConfig.paper(),
        "before": GestureConfig(min_hand_offset=0.45, min_thigh_distance=None, phi_steep=None),
        "deixis": GestureConfig(),
    }
    print("simulation; features of the right arm (deg, deg, then arm lengths); gestures in 10 s")
    cols = ["forearm", "elbow", "offset", "drop", "reach", "thigh", *recognisers]
    print(f"{'posture':42s} " + " ".join(f"{c:>7s}" for c in cols))
    for seated in (False, True):
        person = SyntheticPerson(seated=seated)
        kinds = ["thighs", "lap"] if seated else ["hanging", "hips"]
        kinds += ["crossed", "face", "phone"]
        cases = [(k, person.everyday_pose(k, rng=0)) for k in kinds]
        for name, target in (
            ("floor 0.6 m ahead", (0.6, 0.0, 0.0)),
            ("floor 1.2 m, to the side", (0.8, -0.9, 0.0)),
            ("floor 2.0 m ahead", (2.0, -0.3, 0.0)),
            ("table, (1.5, -0.5, 0.75)", (1.5, -0.5, 0.75)),
            ("forward, (2.0, -0.5, 1.2)", (2.0, -0.5, 1.2)),
        ):
            pose = person.point_at(
                target, reach=0.98, elbow_hint=(0.0, 0.0, -1.0), min_elevation=np.deg2rad(35)
            )
            rest = person.everyday_pose("thighs" if seated else "hanging", rng=0)
            joints = dict(pose.joints)
            joints.update({j: p for j, p in rest.joints.items() if j.value.startswith("left_")})
            cases.append((f"pointing: {name}", type(pose)(joints, up=pose.up)))
        for name, posture in cases:
            stream, _ = scripted_stream(
                [Segment("rest", 10.0, pose=posture)], person=person, noise=0.003, rng=0
            )
            tr = stream.tracks[0]
            joints = {j: tr.joint(j) for j in tr.joints}
            f = arm_features(
                joints[Joint.RIGHT_ELBOW],
                joints[Joint.RIGHT_HAND],
                joints[Joint.RIGHT_SHOULDER],
                body_axis_point(joints, len(tr)),
                stream.up,
                thigh_segments(joints, len(tr)),
            )
            med = {k: float(np.median(v)) for k, v in f.items()}
            counts = [len(GestureRecognizer(cfg).detect(stream)) for cfg in recognisers.values()]
            label = ("seated, " if seated else "standing, ") + name
            values = [
                np.degrees(med["forearm_angle"]),
                np.degrees(med["elbow_angle"]),
                med["hand_offset"],
                med["hand_drop"],
                med["hand_reach"],
                med["thigh_distance"],
            ]
            print(
                f"{label:42s} "
                + " ".join(f"{v:7.1f}" if k < 2 else f"{v:7.2f}" for k, v in enumerate(values))
                + " "
                + " ".join(f"{c:7d}" for c in counts)
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
