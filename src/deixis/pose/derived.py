"""Joints a pointing model needs that a pose estimator does not give directly.

MediaPipe Pose has wrists and finger landmarks but no hand centre, and eyes and ears but no head centre;
Kinect-style trackers have both. We derive them the way those trackers place them:

- ``hand``: the mean of wrist, index and pinky landmarks (the palm's centre), else the wrist;
- ``head``: the midpoint of the ears (the head's centre), else of the eyes, else the nose;
- ``neck``: the midpoint of the shoulders; ``pelvis``: the midpoint of the hips.

A derived joint is only added when the tracker did not report it, and only from joints that are present.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from deixis.skeleton.joints import ARMS, Joint

__all__ = ["derive_joints"]


def _mean(
    joints: Mapping[Joint, NDArray[np.float64]], names: tuple[Joint, ...]
) -> NDArray[np.float64] | None:
    pts = [joints[j] for j in names if j in joints and np.all(np.isfinite(joints[j]))]
    if len(pts) < len(names):
        return None
    out: NDArray[np.float64] = np.mean(pts, axis=0)
    return out


def derive_joints(joints: Mapping[Joint, NDArray[np.float64]]) -> dict[Joint, NDArray[np.float64]]:
    """``joints`` plus the derived hand, head, neck and pelvis (see the module docstring)."""
    out = dict(joints)

    def add(target: Joint, *choices: tuple[Joint, ...]) -> None:
        if target in out:
            return
        for names in choices:
            value = _mean(out, names)
            if value is not None:
                out[target] = value
                return

    for arm in ARMS:
        wrist, index, pinky = Joint(f"{arm}_wrist"), Joint(f"{arm}_index_tip"), Joint(f"{arm}_pinky")
        add(Joint(f"{arm}_hand"), (wrist, index, pinky), (wrist,))
    add(Joint.HEAD, (Joint.LEFT_EAR, Joint.RIGHT_EAR), (Joint.LEFT_EYE, Joint.RIGHT_EYE), (Joint.NOSE,))
    add(Joint.NECK, (Joint.LEFT_SHOULDER, Joint.RIGHT_SHOULDER))
    add(Joint.PELVIS, (Joint.LEFT_HIP, Joint.RIGHT_HIP))
    return out
