"""Tracker joint maps: sizes, names, NITE's mirrored sides, TF frame names, mirroring detection."""

from __future__ import annotations

import numpy as np
import pytest

from deixis.errors import InputError
from deixis.sim.people import SyntheticPerson
from deixis.skeleton.joints import Joint
from deixis.skeleton.trackers import TRACKERS, detect_mirrored, get_tracker, parse_tf_frame, swap_side


@pytest.mark.parametrize(
    ("name", "size"),
    [("openni", 15), ("kinect_v1", 20), ("kinect_v2", 25), ("azure_kinect", 32), ("mediapipe", 33)],
)
def test_map_sizes_and_unique_joints(name: str, size: int) -> None:
    m = get_tracker(name)
    assert len(m) == size
    assert len(set(m.index_joints(mirrored=False))) == size


def test_known_answers() -> None:
    assert get_tracker("kinect_v2").joint("HandRight") is Joint.RIGHT_HAND
    assert get_tracker("kinect_v2").joint("JointType_HandTipLeft") is Joint.LEFT_HAND_TIP
    assert get_tracker("kinect_v1").joint("ShoulderCenter") is Joint.SPINE_SHOULDER
    assert get_tracker("azure").joint("K4ABT_JOINT_HANDTIP_RIGHT") is Joint.RIGHT_HAND_TIP
    assert get_tracker("azure_kinect").index_joints()[15] is Joint.RIGHT_HAND
    mp = get_tracker("mediapipe")
    assert mp.index_joints()[16] is Joint.RIGHT_WRIST
    assert mp.joint("right_index") is Joint.RIGHT_INDEX_TIP
    assert mp.joint("mouth_left") is Joint.MOUTH_LEFT
    assert get_tracker("azure_kinect").units == 0.001


def test_nite_is_mirrored_by_default_and_the_flag_turns_it_off() -> None:
    ni = get_tracker("openni")
    assert ni.joint("left_hand") is Joint.RIGHT_HAND
    assert ni.joint("XN_SKEL_LEFT_ELBOW") is Joint.RIGHT_ELBOW
    assert ni.joint("head") is Joint.HEAD
    assert ni.joint("left_hand", mirrored=False) is Joint.LEFT_HAND
    assert get_tracker("kinect_v2").joint("HandLeft", mirrored=True) is Joint.RIGHT_HAND


def test_swap_side() -> None:
    assert swap_side(Joint.LEFT_EYE_INNER) is Joint.RIGHT_EYE_INNER
    assert swap_side(Joint.MOUTH_RIGHT) is Joint.MOUTH_LEFT
    assert swap_side(Joint.PELVIS) is Joint.PELVIS
    assert all(swap_side(swap_side(j)) is j for j in Joint)


def test_unknown_names() -> None:
    with pytest.raises(InputError, match="unknown kinect_v2 joint 'Tail'"):
        get_tracker("kinect_v2").joint("Tail")
    assert get_tracker("kinect_v2").get("Tail") is None
    with pytest.raises(InputError, match="unknown tracker"):
        get_tracker("vicon")
    assert set(TRACKERS) >= {"openni", "kinect_v1", "kinect_v2", "azure_kinect", "mediapipe"}


def test_parse_tf_frame() -> None:
    assert parse_tf_frame("left_hand_1") == ("left_hand", "1")
    assert parse_tf_frame("/tracker/head_12") == ("head", "12")
    assert parse_tf_frame("openni_depth_frame") is None
    assert parse_tf_frame("head") is None


def test_detect_mirrored_for_a_person_facing_the_sensor() -> None:
    # Sensor at the origin looking along +x, person 2 m away facing it.
    pose = SyntheticPerson(position=(2.0, 0.3, 0.0), facing=(-1.0, 0.0, 0.0)).rest_pose()
    sh = {
        j: pose.joints[j]
        for j in (Joint.LEFT_SHOULDER, Joint.RIGHT_SHOULDER, Joint.LEFT_HIP, Joint.RIGHT_HIP)
    }
    assert detect_mirrored(sh, (0, 0, 1)) is False
    swapped = {swap_side(j): p for j, p in sh.items()}
    assert detect_mirrored(swapped, (0, 0, 1)) is True
    side_on = SyntheticPerson(position=(2.0, 0.0, 0.0), facing=(0.0, 1.0, 0.0)).rest_pose()
    assert detect_mirrored({j: side_on.joints[j] for j in sh}, np.array([0, 0, 1])) is None
    assert detect_mirrored({}, (0, 0, 1)) is None
