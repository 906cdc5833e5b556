"""The node as a ROS 2 graph citizen, over a real in-process DDS transport: typed results, the target
point, RViz markers, /tf_static, and the announcement ``ros2 node list`` reads.

Subscribers here are plain DDS readers of the IDL structs, as a ROS 2 node's would be; the raw bytes of
the discovery sample are decoded with rosbags from rmw_dds_common's own .msg definitions.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from deixis.gesture.synthetic import pointing_script, scripted_stream
from deixis.model import load_model
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.ros.dds import TF_STATIC_DEPTH, ros_qos, take_samples, wait_matched
from deixis.ros.messages import dds_topic
from deixis.ros.node import DISCOVERY_TOPIC, NodeConfig, PointingNode
from deixis.ros.tools import TFPublisher
from deixis.ros.typehash import type_hash
from deixis.skeleton.stream import SkeletonStream

A = (2.0, 0.8, 0.8)
B = (2.0, -0.8, 0.8)
MODEL = load_model("NI-Head-Hand")
RESOLVER = ResolverConfig(correction=False)
CANDS = Candidates.from_points(["a", "b"], np.array([A, B]), labels=["red can", "blue can"])


def _stream(start: float | None = None) -> SkeletonStream:
    short = {"before": 0.5, "move": 0.4, "hold": 1.0, "after": 0.3}
    t0 = time.time() if start is None else start
    stream, _ = scripted_stream(pointing_script(A, **short), rate=30, start=t0, noise=0.002, rng=0)
    return stream


class _Reader:
    """A plain DDS reader of one IDL struct on a ROS 2 topic (a typed ROS 2 subscriber)."""

    def __init__(self, domain: int, topic: str, idl: Any, *, transient_local: bool = False, depth: int = 10):
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self.participant = DomainParticipant(domain)
        qos = ros_qos(depth, transient_local=transient_local)
        name = topic if topic == DISCOVERY_TOPIC else dds_topic(topic)
        self.reader = DataReader(self.participant, Topic(self.participant, name, idl, qos=qos), qos=qos)

    def connected(self, timeout: float = 15.0) -> bool:
        r = self.reader
        return wait_matched(
            r, lambda: int(r.get_subscription_matched_status().current_count), self.participant, timeout
        )

    def take(self) -> list[Any]:
        return take_samples(self.reader, 100)


def _until(done: Callable[[], bool], spin: Callable[[], Any], timeout: float = 15.0) -> None:
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        spin()
    assert done()


def test_a_gesture_is_published_typed_as_a_point_and_as_markers(domain: int) -> None:
    from deixis.ros.messages import Marker, MarkerArray, PointingResult, PointStamped

    cfg = NodeConfig(domain=domain, tracker="deixis")
    with (
        PointingNode(MODEL, CANDS, config=cfg, resolver=RESOLVER) as node,
        TFPublisher(domain, names="deixis") as pub,
    ):
        readers = {
            "result": _Reader(domain, "/deixis/result", PointingResult),
            "target": _Reader(domain, "/deixis/target", PointStamped),
            "markers": _Reader(domain, "/deixis/markers", MarkerArray),
        }
        assert pub.wait_for_subscribers(15.0) and all(r.connected() for r in readers.values())
        stream = _stream()
        published = []
        for frame in stream.frames():
            pub.publish(frame.time, frame.people, stream.frame)
            published += node.spin_once(0.0)
        got: dict[str, list[Any]] = {k: [] for k in readers}
        _until(lambda: all(got.values()), lambda: [got[k].extend(r.take()) for k, r in readers.items()])
    (payload,) = published
    (result,) = got["result"]
    assert (result.person, result.arm, result.decision, result.target_id) == ("1", "right", 1, "a")
    assert result.decision == PointingResult.DECISION_UNIQUE and result.final is False
    assert result.header.frame_id == "world"
    stamp = result.header.stamp.sec + result.header.stamp.nanosec * 1e-9
    assert stamp == pytest.approx(payload["fired"], abs=1e-6)
    assert [c.id for c in result.candidates] == [c["id"] for c in payload["candidates"]]
    assert [c.label for c in result.candidates] == ["red can", "blue can"]
    assert result.candidates[0].distance == pytest.approx(payload["candidates"][0]["distance"], abs=1e-6)
    np.testing.assert_allclose(
        [result.ray_direction.x, result.ray_direction.y, result.ray_direction.z], payload["ray"]["direction"]
    )
    (target,) = got["target"]
    assert (target.point.x, target.point.y, target.point.z) == pytest.approx(A)
    assert target.header == result.header
    (markers,) = got["markers"]
    kinds = [(m.id, m.type, m.action) for m in markers.markers]
    assert kinds[0][2] == Marker.DELETEALL
    assert (0, Marker.ARROW, Marker.ADD) in kinds and (1, Marker.TRIANGLE_LIST, Marker.ADD) in kinds
    spheres = [m for m in markers.markers if m.type == Marker.SPHERE]
    assert [(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in spheres] == [
        pytest.approx(A),
        pytest.approx(B),
    ]
    # The target is greener and more opaque than the other candidate.
    assert spheres[0].color.g > spheres[1].color.g and spheres[0].color.a > spheres[1].color.a
    assert all(m.header.frame_id == "world" and m.ns == "deixis" for m in markers.markers)


def test_static_transforms_published_before_the_node_starts_reach_it(domain: int) -> None:
    # /tf_static is transient local: a static broadcaster that ran first still gives the node the
    # camera's mount; the skeleton comes in the camera's optical frame, the answer in base_link.
    from deixis.ros.messages import (
        Header,
        PointingResult,
        Quaternion,
        TFMessage,
        Transform,
        TransformStamped,
        Vector3,
    )

    optical2base = Rotation.from_matrix([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    camera = np.array([-0.2, 0.0, 1.3])
    q = optical2base.as_quat()
    mount = TransformStamped(
        Header(frame_id="base_link"),
        "camera_optical_frame",
        Transform(Vector3(*camera), Quaternion(*(float(v) for v in q))),
    )
    broadcaster = _Writer(domain, "/tf_static", TFMessage, depth=1, transient_local=True)
    broadcaster.writer.write(TFMessage(transforms=[mount]))
    rot = optical2base.as_matrix().T
    stream = _stream().transformed(rot, -rot @ camera, frame="camera_optical_frame")
    cfg = NodeConfig(domain=domain, tracker="deixis", target_frame="base_link")
    with (
        PointingNode(MODEL, CANDS, config=cfg, resolver=RESOLVER) as node,
        TFPublisher(domain, names="deixis") as pub,
    ):
        results = _Reader(domain, "/deixis/result", PointingResult)
        assert pub.wait_for_subscribers(15.0) and results.connected()
        _until(lambda: node.stats["tree_transforms"] == 1, lambda: node.spin_once(0.1))
        published = []
        for frame in stream.frames():
            pub.publish(frame.time, frame.people, stream.frame)
            published += node.spin_once(0.0)
        got: list[Any] = []
        _until(lambda: bool(got), lambda: got.extend(results.take()))
    assert [(p["decision"], p["target"]) for p in published] == [("unique", "a")]
    assert got[0].header.frame_id == "base_link" and node.frame == "camera_optical_frame"
    assert node.stats["tf_static_messages"] == 1


class _Writer:
    def __init__(self, domain: int, topic: str, idl: Any, *, depth: int, transient_local: bool) -> None:
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.topic import Topic

        self.participant = DomainParticipant(domain)
        qos = ros_qos(depth, transient_local=transient_local)
        self.writer = DataWriter(
            self.participant, Topic(self.participant, dds_topic(topic), idl, qos=qos), qos=qos
        )


def test_the_node_announces_itself_as_ros2_nodes_do(domain: int, monkeypatch: pytest.MonkeyPatch) -> None:
    from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsParticipant

    from deixis.ros.graph import GraphObserver
    from deixis.ros.messages import ParticipantEntitiesInfo

    raw: list[bytes] = []
    original = ParticipantEntitiesInfo.deserialize.__func__  # type: ignore[attr-defined]

    def recording(cls: Any, data: bytes, **kw: Any) -> Any:
        raw.append(bytes(data))
        return original(cls, data, **kw)

    monkeypatch.setattr(ParticipantEntitiesInfo, "deserialize", classmethod(recording))
    cfg = NodeConfig(domain=domain, node_name="pointing", namespace="/robot1")
    with PointingNode(MODEL, CANDS, config=cfg) as node:
        # A late joiner (transient local) still gets the announcement, as `ros2 node list` would.
        discovery = _Reader(domain, DISCOVERY_TOPIC, ParticipantEntitiesInfo, transient_local=True, depth=100)
        samples: list[Any] = []
        _until(lambda: bool(samples), lambda: (samples.extend(discovery.take()), time.sleep(0.02)))
        with GraphObserver(domain) as graph:
            seen = graph.wait_for_node("/robot1/pointing", 15.0)
        participants = BuiltinDataReader(discovery.participant, BuiltinTopicDcpsParticipant)
        user_data = [
            bytes(p.qos[_userdata()].data)
            for p in participants.take(N=64)
            if p.key.bytes == node.participant_guid
        ]
    assert user_data == [b"enclave=/;"]
    # rmw_dds_common's own definitions (rosbags' Jazzy store) decode what went on the wire.
    store = get_typestore(Stores.ROS2_JAZZY)
    decoded = store.deserialize_cdr(raw[0], "rmw_dds_common/msg/ParticipantEntitiesInfo")
    assert bytes(decoded.gid.data) == node.participant_guid
    (info,) = decoded.node_entities_info_seq
    assert (info.node_namespace, info.node_name) == ("/robot1", "pointing")
    readers = {bytes(g.data) for g in info.reader_gid_seq}
    writers = {bytes(g.data) for g in info.writer_gid_seq}
    assert len(readers) == 5 and len(writers) == 5
    # ... and they are the endpoints DDS discovery shows, with the topics, types and hashes ROS 2 lists.
    assert seen is not None
    assert {e.gid for e in seen.subscriptions} == readers and {e.gid for e in seen.publishers} == writers
    pubs = {e.topic: (e.type, e.type_hash) for e in seen.publishers}
    subs = {e.topic: (e.type, e.type_hash) for e in seen.subscriptions}
    from deixis.ros.messages import MarkerArray, PointingResult, PointStamped, String, TFMessage

    assert pubs == {
        "/deixis/resolution": ("std_msgs/msg/String", type_hash(String)),
        "/deixis/question": ("std_msgs/msg/String", type_hash(String)),
        "/deixis/result": ("deixis_msgs/msg/PointingResult", type_hash(PointingResult)),
        "/deixis/target": ("geometry_msgs/msg/PointStamped", type_hash(PointStamped)),
        "/deixis/markers": ("visualization_msgs/msg/MarkerArray", type_hash(MarkerArray)),
    }
    assert subs == {
        "/tf": ("tf2_msgs/msg/TFMessage", type_hash(TFMessage)),
        "/tf_static": ("tf2_msgs/msg/TFMessage", type_hash(TFMessage)),
        "/deixis/request": ("std_msgs/msg/String", type_hash(String)),
        "/deixis/objects": ("std_msgs/msg/String", type_hash(String)),
        "/deixis/answer": ("std_msgs/msg/String", type_hash(String)),
    }
    assert TF_STATIC_DEPTH == 100


def _userdata() -> Any:
    from cyclonedds.core import Policy

    return Policy.Userdata


def test_a_node_that_does_not_announce_is_not_listed(domain: int) -> None:
    from deixis.ros.graph import GraphObserver

    with (
        PointingNode(MODEL, CANDS, config=NodeConfig(domain=domain, announce=False)),
        GraphObserver(domain) as graph,
    ):
        assert graph.wait_for_node("/deixis", 1.0) is None
