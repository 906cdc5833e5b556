"""The joint vocabulary of deixis.

One canonical, tracker-independent name per body point, in ``snake_case``, sided joints prefixed with
the *person's* side (``right_hand`` is the person's own right hand, whatever the camera sees). Tracker
maps in :mod:`deixis.skeleton.trackers` translate each tracker's names into these.

Unsided aliases are accepted wherever a pose is looked up for one arm: ``hand`` means ``right_hand``
when the right arm is pointing.
"""

from __future__ import annotations

import functools
from enum import StrEnum

from deixis.errors import InputError

__all__ = ["ARMS", "Joint", "arm_joint", "parse_joint"]


class Joint(StrEnum):
    """Canonical joints. The value is the name used in files (CSV columns, JSON keys)."""

    HEAD = "head"
    NOSE = "nose"
    LEFT_EYE = "left_eye"
    RIGHT_EYE = "right_eye"
    LEFT_EYE_INNER = "left_eye_inner"
    RIGHT_EYE_INNER = "right_eye_inner"
    LEFT_EYE_OUTER = "left_eye_outer"
    RIGHT_EYE_OUTER = "right_eye_outer"
    MOUTH_LEFT = "mouth_left"
    MOUTH_RIGHT = "mouth_right"
    LEFT_EAR = "left_ear"
    RIGHT_EAR = "right_ear"
    NECK = "neck"
    #: Base of the neck between the shoulders (Kinect v1 ShoulderCenter, Kinect v2 SpineShoulder).
    SPINE_SHOULDER = "spine_shoulder"
    SPINE_CHEST = "spine_chest"
    #: Centre of the trunk (NITE torso, Kinect v1 Spine, Kinect v2 SpineMid).
    TORSO = "torso"
    SPINE_NAVEL = "spine_navel"
    PELVIS = "pelvis"
    LEFT_CLAVICLE = "left_clavicle"
    RIGHT_CLAVICLE = "right_clavicle"
    LEFT_SHOULDER = "left_shoulder"
    RIGHT_SHOULDER = "right_shoulder"
    LEFT_UPPER_ARM = "left_upper_arm"
    RIGHT_UPPER_ARM = "right_upper_arm"
    LEFT_ELBOW = "left_elbow"
    RIGHT_ELBOW = "right_elbow"
    LEFT_FOREARM = "left_forearm"
    RIGHT_FOREARM = "right_forearm"
    LEFT_WRIST = "left_wrist"
    RIGHT_WRIST = "right_wrist"
    LEFT_HAND = "left_hand"
    RIGHT_HAND = "right_hand"
    #: Tip of the hand (Kinect v2 HandTip, Azure Kinect HANDTIP): the extended fingers' end.
    LEFT_HAND_TIP = "left_hand_tip"
    RIGHT_HAND_TIP = "right_hand_tip"
    LEFT_INDEX_TIP = "left_index_tip"
    RIGHT_INDEX_TIP = "right_index_tip"
    LEFT_THUMB = "left_thumb"
    RIGHT_THUMB = "right_thumb"
    LEFT_PINKY = "left_pinky"
    RIGHT_PINKY = "right_pinky"
    LEFT_HIP = "left_hip"
    RIGHT_HIP = "right_hip"
    LEFT_KNEE = "left_knee"
    RIGHT_KNEE = "right_knee"
    LEFT_ANKLE = "left_ankle"
    RIGHT_ANKLE = "right_ankle"
    LEFT_FOOT = "left_foot"
    RIGHT_FOOT = "right_foot"
    LEFT_HEEL = "left_heel"
    RIGHT_HEEL = "right_heel"


ARMS = ("right", "left")


def parse_joint(name: str) -> Joint:
    """Return the canonical :class:`Joint` for ``name`` (case-insensitive, ``-`` or ``_``)."""
    key = name.strip().lower().replace("-", "_").replace(" ", "_")
    try:
        return Joint(key)
    except ValueError:
        raise InputError(
            f"unknown joint {name!r}; expected one of: {', '.join(j.value for j in Joint)}"
        ) from None


@functools.lru_cache(maxsize=1024)
def arm_joint(name: str, arm: str) -> Joint:
    """Resolve a joint name for one arm: ``hand`` with ``arm='left'`` is ``left_hand``.

    Sided names (``right_elbow``) and unsided body joints (``head``) are returned unchanged. Cached:
    every ray of every frame asks for the same few names.
    """
    if arm not in ARMS:
        raise InputError(f"unknown arm {arm!r}; expected 'right' or 'left'")
    key = name.strip().lower().replace("-", "_").replace(" ", "_")
    try:
        return Joint(key)
    except ValueError:
        pass
    try:
        return Joint(f"{arm}_{key}")
    except ValueError:
        raise InputError(
            f"unknown joint {name!r}; expected a joint name such as 'hand', 'elbow', 'head', "
            f"'index_tip' or a sided one such as 'right_hand'"
        ) from None
