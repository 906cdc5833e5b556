"""The node's pure parts: TF grouping shared with the bag reader, child-frame names, objects JSON, config."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from deixis.errors import InputError
from deixis.ros.node import NodeConfig
from deixis.ros.session import candidates_from_json
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers.rosbag import TFFrameGrouper, tf_joint_name, tf_skeleton_joint
from deixis.skeleton.trackers import get_tracker

OPENNI = get_tracker("openni")
XYZ = (1.0, 2.0, 3.0)


def test_a_repeated_joint_closes_the_frame() -> None:
    g = TFFrameGrouper(0.010)
    assert g.add(0.0, "1", Joint.HEAD, XYZ) is None
    assert g.add(0.0001, "1", Joint.NECK, XYZ) is None
    closed = g.add(0.0333, "1", Joint.HEAD, (4.0, 5.0, 6.0))
    assert closed is not None
    t, user, joints = closed
    assert (t, user, set(joints)) == (0.0, "1", {Joint.HEAD, Joint.NECK})
    assert g.open_users() == ("1",)
    assert [f[2][Joint.HEAD] for f in g.flush()] == [(4.0, 5.0, 6.0)]
    assert g.open_users() == ()


def test_stamps_spread_beyond_the_tolerance_close_the_frame() -> None:
    g = TFFrameGrouper(0.010)
    g.add(0.0, "1", Joint.HEAD, XYZ)
    closed = g.add(0.011, "1", Joint.NECK, XYZ)
    assert closed is not None and set(closed[2]) == {Joint.HEAD}


def test_users_are_grouped_independently() -> None:
    g = TFFrameGrouper(0.010)
    g.add(0.0, "1", Joint.HEAD, XYZ)
    assert g.add(0.001, "2", Joint.HEAD, XYZ) is None  # another user does not close user 1's frame
    assert g.add(0.002, "1", Joint.NECK, XYZ) is None
    assert sorted(f[1] for f in g.flush()) == ["1", "2"]


def test_complete_means_every_joint_seen_before() -> None:
    g = TFFrameGrouper(0.010)
    g.add(0.0, "1", Joint.HEAD, XYZ)
    g.add(0.0001, "1", Joint.NECK, XYZ)
    assert not g.complete("1")  # nothing known yet: the first frame is never "complete"
    g.add(0.0333, "1", Joint.HEAD, XYZ)
    assert not g.complete("1")
    g.add(0.0334, "1", Joint.NECK, XYZ)
    assert g.complete("1")
    assert not g.complete("7")
    assert len(g.flush("1")) == 1 and g.flush("1") == []


@given(st.lists(st.sampled_from(list(Joint)[:6]), min_size=1, max_size=40))
def test_grouping_loses_no_sample(joints: list[Joint]) -> None:
    g = TFFrameGrouper(0.010)
    frames = []
    for i, j in enumerate(joints):
        closed = g.add(i * 0.004, "1", j, (float(i), 0.0, 0.0))
        if closed:
            frames.append(closed)
    frames += g.flush()
    # Every sample lands in exactly one frame, frames start in time order.
    assert sum(len(f[2]) for f in frames) == len(joints)
    assert all(b[0] > a[0] for a, b in itertools.pairwise(frames))


def test_bad_tolerance() -> None:
    with pytest.raises(InputError, match="tolerance"):
        TFFrameGrouper(-1.0)


def test_child_frames() -> None:
    assert tf_skeleton_joint("head_1", OPENNI) == ("1", Joint.HEAD)
    assert tf_skeleton_joint("/left_hand_12", OPENNI) == ("12", Joint.RIGHT_HAND)  # NITE mirrored
    assert tf_skeleton_joint("left_hand_12", OPENNI, mirrored=False) == ("12", Joint.LEFT_HAND)
    assert tf_skeleton_joint("camera_link", OPENNI) is None
    assert tf_skeleton_joint("wheel_2", OPENNI) is None
    assert tf_skeleton_joint("skel_head_3", OPENNI, prefix="skel_") == ("3", Joint.HEAD)
    assert tf_skeleton_joint("head_3", OPENNI, prefix="skel_") is None
    assert tf_skeleton_joint("right_wrist_1", get_tracker("deixis")) == ("1", Joint.RIGHT_WRIST)


def test_joint_names_for_publishing() -> None:
    assert tf_joint_name(Joint.RIGHT_HAND) == "left_hand"  # NITE's own (mirrored) name
    assert tf_joint_name(Joint.RIGHT_HAND, mirrored=False) == "right_hand"
    assert tf_joint_name(Joint.RIGHT_WRIST) is None  # not one of openni_tracker's 15
    assert tf_joint_name(Joint.RIGHT_WRIST, "deixis") == "right_wrist"


def test_objects_json() -> None:
    text = json.dumps(
        {
            "frame_id": "/openni_depth_frame",
            "targets": [{"id": "cup", "position": [2.0, 0.3, 0.8], "label": "red cup"}],
            "objects": [{"id": 7, "points": [[2.0, -0.2, 0.8], [2.0, -0.25, 0.8]]}],
        }
    )
    c = candidates_from_json(text, "openni_depth_frame")
    assert c is not None
    assert c.ids == ("cup", "7") and c.labels == ("red cup", None)
    assert np.allclose(c.object_points(1), [[2.0, -0.2, 0.8], [2.0, -0.25, 0.8]])
    assert candidates_from_json('{"targets": []}') is None


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("not json", "invalid JSON"),
        ("[1, 2]", "JSON object"),
        ('{"things": []}', "unknown key"),
        ('{"targets": {"id": 1}}', "must be a list"),
        ('{"targets": [{"position": [1, 2, 3]}]}', r"targets\[0\]"),
        ('{"targets": [{"id": "a", "position": [1, 2]}]}', "3 per point"),
        ('{"objects": [{"id": "a", "points": [[1, 2, "x"]]}]}', "numbers"),
        ('{"targets": [{"id": "a", "position": [1, 2, NaN]}]}', "finite"),
        (
            '{"targets": [{"id": "a", "position": [1, 2, 3]}, {"id": "a", "position": [1, 2, 4]}]}',
            "more than once",
        ),
        ('{"frame_id": "map", "targets": []}', "skeleton's sensor frame"),
        ('{"frame_id": 7, "targets": []}', "frame_id: expected a string"),
        ('{"targets": [{"id": {"x": 1}, "position": [1, 2, 3]}]}', r"targets\[0\]: id: expected a string"),
        ('{"targets": [{"id": "", "position": [1, 2, 3]}]}', "1 to 256 characters"),
        ('{"targets": [{"id": "a", "position": ["1", "2", "3"]}]}', "numbers"),
        ('{"targets": [{"id": "a", "position": [true, 2, 3]}]}', "numbers"),
        ('{"targets": [{"id": "a", "position": [1, 2, 3], "label": 5}]}', "label: expected a string"),
        ('{"targets": [{"id": "a", "position": [1e300, 2, 3]}]}', "more than 1000 m"),
        ('{"targets": [{"id": "a", "position": [1, 2, 3], "label": "\\udc00"}]}', "lone surrogate"),
        ('{"targets": [[' + "[" * 20 + "]" * 20 + "]]}", "nested deeper than 8"),
        ('{"targets": [{"id": "a", "position": [1' + "0" * 400 + ", 2, 3]}]}", "out of range"),
    ],
)
def test_bad_objects_json(text: str, match: str) -> None:
    with pytest.raises(InputError, match=match):
        candidates_from_json(text, "openni_depth_frame")


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"domain": 300}, "domain"),
        ({"domain": True}, "domain"),
        ({"listen": "sometimes"}, "listen"),
        ({"trigger": "now"}, "trigger"),
        ({"listen": "request", "request_topic": None}, "request topic"),
        ({"tracker": "nope"}, "unknown tracker"),
        ({"up": (0.0, 0.0, 0.0)}, "up"),
        ({"flush_after": 0.0}, "flush_after"),
        ({"target_frame": ""}, "target_frame"),
        ({"target_frame": "base link"}, "target_frame"),
        ({"candidates_frame": 3}, "candidates_frame"),
        ({"tf_cache_time": 0}, "tf_cache_time"),
        ({"transform_timeout": -1.0}, "transform_timeout"),
        ({"max_pending": 0}, "max_pending"),
        ({"max_tree_distance": float("inf")}, "max_tree_distance"),
        ({"node_name": "9lives"}, "node name"),
        ({"node_name": "my-node"}, "node name"),
        ({"namespace": "robot1"}, "namespace"),
        ({"namespace": "/robot1/"}, "namespace"),
        ({"namespace": "/a//b"}, "namespace"),
    ],
)
def test_bad_node_config(changes: dict[str, object], match: str) -> None:
    with pytest.raises(InputError, match=match):
        NodeConfig(**changes)  # type: ignore[arg-type]


def test_node_config_topics() -> None:
    cfg = NodeConfig(question_topic=None, objects_topic=None, markers_topic=None)
    assert cfg.topics() == {
        "tf": "/tf",
        "tf_static": "/tf_static",
        "resolution": "/deixis/resolution",
        "result": "/deixis/result",
        "target": "/deixis/target",
        "request": "/deixis/request",
        "answer": "/deixis/answer",
    }
    assert NodeConfig(target_frame="/base_link", namespace="/robot1").target_frame == "base_link"
