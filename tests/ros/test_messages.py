"""The IDL structs are ROS 2's wire format: byte-identical to rosbags' ROS 2 CDR serialiser."""

from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds (the 'ros' extra) is not installed")

from rosbags.typesys import Stores, get_typestore

from deixis.errors import InputError
from deixis.ros.messages import (
    MESSAGE_TYPES,
    Header,
    Quaternion,
    String,
    TFMessage,
    Time,
    Transform,
    TransformStamped,
    Vector3,
    dds_topic,
    ns_from_time,
    time_from_ns,
)

STORE = get_typestore(Stores.ROS2_HUMBLE)
T = STORE.types


def _rosbags_tf(children: list[tuple[str, tuple[float, float, float]]]) -> bytes:
    tfs = [
        T["geometry_msgs/msg/TransformStamped"](
            header=T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=1_700_000_000, nanosec=123_456_789),
                frame_id="openni_depth_frame",
            ),
            child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        )
        for child, xyz in children
    ]
    msg = T["tf2_msgs/msg/TFMessage"](transforms=tfs)
    return bytes(STORE.serialize_cdr(msg, "tf2_msgs/msg/TFMessage"))


def _ours_tf(children: list[tuple[str, tuple[float, float, float]]]) -> bytes:
    stamp = Time(sec=1_700_000_000, nanosec=123_456_789)
    return bytes(
        TFMessage(
            transforms=[
                TransformStamped(Header(stamp, "openni_depth_frame"), child, Transform(Vector3(*xyz)))
                for child, xyz in children
            ]
        ).serialize()
    )


@pytest.mark.parametrize(
    "children",
    [[], [("head_1", (1.0, -2.5, 3.25))], [("head_1", (1.0, 0.0, 1.6)), ("left_hand_12", (0.5, 0.3, 1.1))]],
)
def test_tf_message_bytes_match_ros2_cdr(children: list[tuple[str, tuple[float, float, float]]]) -> None:
    ours = _ours_tf(children)
    assert ours == _rosbags_tf(children)
    assert ours[:4] == b"\x00\x01\x00\x00"  # CDR little endian: the plain (XCDR1) encoding ROS 2 uses
    back = TFMessage.deserialize(ours)
    assert [t.child_frame_id for t in back.transforms] == [c for c, _ in children]


def test_string_bytes_match_ros2_cdr() -> None:
    for text in ("", "hello", '{"decision": "unique", "target": "caf\u00e9"}'):
        ref = bytes(STORE.serialize_cdr(T["std_msgs/msg/String"](data=text), "std_msgs/msg/String"))
        assert bytes(String(data=text).serialize()) == ref
        assert String.deserialize(ref).data == text


def test_type_names_follow_the_ros2_mangling() -> None:
    for ros_name, cls in MESSAGE_TYPES.items():
        pkg, kind, name = ros_name.split("/")
        assert cls.__idl_typename__ == f"{pkg}::{kind}::dds_::{name}_"
    assert Quaternion().w == 1.0  # ROS 2's default rotation is the identity


def test_topic_names() -> None:
    assert dds_topic("/tf") == "rt/tf"
    assert dds_topic("deixis/resolution") == "rt/deixis/resolution"
    assert dds_topic("rt/tf") == "rt/tf"
    for bad in ("", "/", "a//b", "with space"):
        with pytest.raises(InputError, match="ROS 2 topic"):
            dds_topic(bad)


def test_time_conversions() -> None:
    t = time_from_ns(1_700_000_000_123_456_789)
    assert (t.sec, t.nanosec) == (1_700_000_000, 123_456_789)
    assert ns_from_time(t) == 1_700_000_000_123_456_789
    with pytest.raises(InputError, match="negative"):
        time_from_ns(-1)
