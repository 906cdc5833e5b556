"""Resolutions as typed messages: PointingResult, PointStamped and markers, decoded with rosbags from the
.msg definitions; the uncertainty cone against the model's own distances."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds (the 'ros' extra) is not installed")

from hypothesis import given, settings
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from deixis.geometry.angles import angles_from_points
from deixis.geometry.frames import hand_frames
from deixis.model import load_model
from deixis.resolve.decide import ResolverConfig
from deixis.ros.messages import Marker
from deixis.ros.results import cone_directions, marker_array, result_message, target_message
from deixis.ros.session import Resolved

from strategies import non_vertical

MSG_DIR = Path(__file__).resolve().parents[2] / "ros" / "deixis_msgs" / "msg"
STORE = get_typestore(Stores.ROS2_JAZZY)
STORE.register(
    {
        n: d
        for p in sorted(MSG_DIR.glob("*.msg"))
        for n, d in get_types_from_msg(p.read_text(), f"deixis_msgs/msg/{p.stem}").items()
    }
)
PAYLOAD: dict[str, Any] = {
    "person": "1",
    "arm": "right",
    "onset": 99.5,
    "fired": 100.25,
    "decision": "unique",
    "target": "a",
    "candidates": [
        {"id": "a", "label": "red can", "distance": 0.4, "probability": 0.9, "position": [2.0, 0.8, 0.8]},
        {"id": "b", "label": None, "distance": None, "probability": 0.0, "position": None},
    ],
    "probability_none": 0.1,
    "question": None,
    "ambiguous": [],
    "ray": {"origin": [0.3, 0.2, 1.3], "direction": [0.8, 0.3, -0.52]},
    "config": {},
    "note": None,
    "request": "which one?",
}


def _decode(msg: Any, name: str) -> Any:
    return STORE.deserialize_cdr(bytes(msg.serialize()), name)


def test_the_result_decodes_with_the_msg_definition() -> None:
    res = Resolved(PAYLOAD, frame="base_link", stamp=100.25, final=False)
    got = _decode(result_message(res), "deixis_msgs/msg/PointingResult")
    assert (got.header.frame_id, got.header.stamp.sec, got.header.stamp.nanosec) == (
        "base_link",
        100,
        250_000_000,
    )
    assert (got.person, got.arm, got.decision, got.target_id) == ("1", "right", 1, "a")
    assert (got.final, got.answered, got.request, got.question, got.note) == (
        False,
        False,
        "which one?",
        "",
        "",
    )
    a, b = got.candidates
    assert (a.id, a.label, a.distance, a.probability) == ("a", "red can", 0.4, 0.9)
    assert (a.position.x, a.position.y, a.position.z) == (2.0, 0.8, 0.8)
    assert (b.label, b.distance) == ("", math.inf) and math.isnan(b.position.x)
    d = np.array([got.ray_direction.x, got.ray_direction.y, got.ray_direction.z])
    np.testing.assert_allclose(d, np.array([0.8, 0.3, -0.52]) / np.linalg.norm([0.8, 0.3, -0.52]))
    assert got.probability_none == 0.1


def test_a_window_that_closed_without_a_gesture() -> None:
    payload = {**PAYLOAD, "person": None, "arm": None, "decision": "none", "target": None, "ray": None}
    payload["candidates"] = []
    res = Resolved(payload, frame=None, stamp=7.0, final=True)
    got = _decode(result_message(res), "deixis_msgs/msg/PointingResult")
    assert (got.person, got.decision, got.final, got.header.frame_id) == ("", 0, True, "")
    assert (got.ray_direction.x, got.ray_direction.y, got.ray_direction.z) == (0.0, 0.0, 0.0)
    assert target_message(res) is None
    (clear,) = _decode(marker_array(res), "visualization_msgs/msg/MarkerArray").markers
    assert clear.action == Marker.DELETEALL


def test_the_target_point() -> None:
    res = Resolved(PAYLOAD, frame="map", stamp=100.25)
    got = _decode(target_message(res), "geometry_msgs/msg/PointStamped")
    assert (got.header.frame_id, got.point.x, got.point.y, got.point.z) == ("map", 2.0, 0.8, 0.8)
    assert target_message(Resolved({**PAYLOAD, "decision": "ambiguous"}, frame="map")) is None


def test_markers_decode_and_show_the_ray_the_cone_and_the_candidates() -> None:
    model = load_model("NI-Elbow-Hand")
    res = Resolved(PAYLOAD, frame="base_link", stamp=100.25)
    got = _decode(
        marker_array(res, model=model, up=(0, 0, 1), resolver=ResolverConfig()),
        "visualization_msgs/msg/MarkerArray",
    )
    by_id = {(m.id, m.type): m for m in got.markers[1:]}
    arrow = by_id[(0, Marker.ARROW)]
    start, tip = arrow.points
    assert (start.x, start.y, start.z) == (0.3, 0.2, 1.3)
    # The ray reaches 10% past the farthest candidate, along the (unit) direction.
    d = np.array([0.8, 0.3, -0.52]) / np.linalg.norm([0.8, 0.3, -0.52])
    reach = 1.1 * np.linalg.norm(np.subtract([2.0, 0.8, 0.8], [0.3, 0.2, 1.3]))
    np.testing.assert_allclose([tip.x, tip.y, tip.z], np.add([0.3, 0.2, 1.3], reach * d))
    cone = by_id[(1, Marker.TRIANGLE_LIST)]
    assert len(cone.points) == 3 * 24 and 0 < cone.color.a < 1
    text = by_id[(2, Marker.TEXT_VIEW_FACING)]
    assert text.text == "-> a"
    (sphere,) = [m for m in got.markers if m.type == Marker.SPHERE]  # b has no position
    assert (sphere.pose.position.x, sphere.id) == (2.0, 10)
    assert by_id[(100, Marker.TEXT_VIEW_FACING)].text == "red can 0.90"
    assert all(m.header.frame_id == "base_link" for m in got.markers)


@given(non_vertical())
@settings(max_examples=30)
def test_the_cone_edge_is_k_sigma_of_the_model(direction: np.ndarray) -> None:
    # Every edge direction, seen from the model's hand frame, has Mahalanobis distance k from the
    # model's mean error: D = k for the model's own distance function.
    model = load_model("NI-Elbow-Hand")
    up = np.array([0.0, 0.0, 1.0])
    origin = np.array([0.1, -0.2, 1.4])
    for correction in (True, False):
        edge = cone_directions(direction, up, model, k=2.0, correction=correction)
        assert edge is not None and edge.shape == (24, 3)
        rot = hand_frames(direction, up, frame=model.frame)
        angles, front = angles_from_points(origin + 2.0 * edge, origin, rot)
        assert np.all(front)
        d = model.distance_from_angles(angles, correction=correction)
        np.testing.assert_allclose(d, 2.0, atol=1e-6)


def test_no_cone_for_a_model_without_one_ray_statistics() -> None:
    assert cone_directions((1, 0, 0), (0, 0, 1), object()) is None
