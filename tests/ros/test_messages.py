"""The IDL structs are ROS 2's wire format: byte-identical to rosbags' ROS 2 CDR serialiser, field by
field the .msg definitions rosbags parses (ROS 2 Jazzy's, and deixis_msgs' own files), with the type
hashes ROS 2 computes."""

from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds (the 'ros' extra) is not installed")

from pathlib import Path
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from deixis.errors import InputError
from deixis.ros.messages import (
    MESSAGE_TYPES,
    Header,
    Marker,
    PointingResult,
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
from deixis.ros.typehash import rihs01, type_description, type_hash, user_data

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


# -- every struct against its .msg definition, in fields, bytes and type hash ---------------------------

REPO = Path(__file__).resolve().parents[2]
MSG_DIR = REPO / "ros" / "deixis_msgs" / "msg"
JAZZY = get_typestore(Stores.ROS2_JAZZY)
JAZZY.register(
    {
        name: definition
        for path in sorted(MSG_DIR.glob("*.msg"))
        for name, definition in get_types_from_msg(path.read_text(), f"deixis_msgs/msg/{path.stem}").items()
    }
)
_BASE_IDS = {  # rosidl's FieldType ids, with rosidl_adapter's .msg -> IDL mapping (char is uint8)
    "int8": 2, "uint8": 3, "char": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7,
    "int64": 8, "uint64": 9, "float32": 10, "float64": 11, "bool": 15, "byte": 16,
}  # fmt: skip


def _field_type(node: tuple[Any, Any]) -> dict[str, Any]:
    """A rosbags field definition as a rosidl FieldType (the test's own, independent mapping)."""
    kind, detail = node
    if kind == Nodetype.BASE:
        name, bound = detail
        if name == "string":
            return {
                "type_id": 21 if bound else 17,
                "capacity": 0,
                "string_capacity": bound,
                "nested_type_name": "",
            }
        return {"type_id": _BASE_IDS[name], "capacity": 0, "string_capacity": 0, "nested_type_name": ""}
    if kind == Nodetype.NAME:
        return {"type_id": 1, "capacity": 0, "string_capacity": 0, "nested_type_name": detail}
    sub, size = detail
    inner = _field_type(sub)
    offset = 48 if kind == Nodetype.ARRAY else (96 if size else 144)
    return {**inner, "type_id": inner["type_id"] + offset, "capacity": size}


def _description(store: Any, name: str) -> dict[str, Any]:
    def individual(n: str) -> dict[str, Any]:
        return {
            "type_name": n,
            "fields": [{"name": f, "type": _field_type(node)} for f, node in store.fielddefs[n][1]],
        }

    refs: dict[str, dict[str, Any]] = {}
    todo = [f["type"]["nested_type_name"] for f in individual(name)["fields"]]
    while todo:
        n = todo.pop()
        if n and n not in refs:
            refs[n] = individual(n)
            todo += [f["type"]["nested_type_name"] for f in refs[n]["fields"]]
    return {
        "type_description": individual(name),
        "referenced_type_descriptions": [refs[k] for k in sorted(refs)],
    }


@pytest.mark.parametrize("name", sorted(MESSAGE_TYPES))
def test_structs_have_the_msg_fields_in_order(name: str) -> None:
    ours = type_description(MESSAGE_TYPES[name])
    assert ours == _description(JAZZY, name)


def test_the_deixis_msgs_package_builds_what_the_structs_are() -> None:
    # The interface package lists exactly the .msg files, and depends on what they use.
    files = sorted(p.name for p in MSG_DIR.glob("*.msg"))
    assert files == ["Candidate.msg", "PointingResult.msg"]
    cmake = (MSG_DIR.parent / "CMakeLists.txt").read_text()
    assert all(f'"msg/{f}"' in cmake for f in files)
    package = (MSG_DIR.parent / "package.xml").read_text()
    used = {
        node[1].split("/")[0]
        for f in files
        for _, node in JAZZY.fielddefs[f"deixis_msgs/msg/{f[:-4]}"][1]
        if node[0] == Nodetype.NAME
    } | {"geometry_msgs"}  # Candidate -> Point
    for pkg in used - {"deixis_msgs"}:
        assert f"<depend>{pkg}</depend>" in package and pkg in cmake
    assert "<member_of_group>rosidl_interface_packages</member_of_group>" in package
    import xml.etree.ElementTree as ET

    root = ET.fromstring(package)
    assert root.get("format") == "3" and root.findtext("name") == "deixis_msgs"
    assert {e.text for e in root.findall("buildtool_depend")} == {"ament_cmake", "rosidl_default_generators"}
    assert "project(deixis_msgs)" in cmake and "rosidl_generate_interfaces(${PROJECT_NAME}" in cmake
    # The constants of the .msg are the struct's.
    consts = {c[0]: c[2] for c in JAZZY.fielddefs["deixis_msgs/msg/PointingResult"][0]}
    assert consts == {k: getattr(PointingResult, k) for k in consts}
    marker_consts = {c[0]: c[2] for c in JAZZY.fielddefs["visualization_msgs/msg/Marker"][0]}
    for k in (
        "ARROW",
        "SPHERE",
        "LINE_LIST",
        "SPHERE_LIST",
        "TEXT_VIEW_FACING",
        "TRIANGLE_LIST",
        "DELETEALL",
    ):
        assert getattr(Marker, k) == marker_consts[k]


def _fill(cls: Any, seed: list[int]) -> Any:
    """An instance of an IDL struct with every field set to a distinct value (sequences of two)."""
    import dataclasses
    import typing

    from cyclonedds.idl.types import array, bounded_str, sequence

    def value(annotation: Any) -> Any:
        seed[0] += 1
        k = seed[0]
        if isinstance(annotation, type) and dataclasses.is_dataclass(annotation):
            return _fill(annotation, seed)
        if annotation is bool:
            return k % 2 == 0
        if annotation is str:
            return f"s{k}\u00e9"
        holders = typing.get_args(annotation)[1:] if typing.get_origin(annotation) is typing.Annotated else ()
        for h in holders:
            if isinstance(h, array):
                if h.subtype == typing.Annotated[int, "uint8"]:
                    return bytes((k + i) % 256 for i in range(h.length))
                return [value(h.subtype) for _ in range(h.length)]
            if isinstance(h, sequence):
                return [value(h.subtype) for _ in range(2)]
            if isinstance(h, bounded_str):
                return f"b{k}"
            if h in ("float32",):
                return k + 0.5
            if h in ("float64",):
                return k + 0.25
            if h in ("uint8", "int32", "uint32", "int8", "int16", "uint16", "int64", "uint64"):
                return k % 100
        raise AssertionError(f"no filler for {annotation!r}")

    hints = typing.get_type_hints(cls, include_extras=True)
    return cls(**{f.name: value(hints[f.name]) for f in dataclasses.fields(cls)})


def _as_rosbags(obj: Any, name: str) -> Any:
    """The same message as a rosbags object, built from its .msg definition."""
    fields = {}
    for field_name, node in JAZZY.fielddefs[name][1]:
        v = getattr(obj, field_name)
        kind, detail = node
        if kind == Nodetype.NAME:
            fields[field_name] = _as_rosbags(v, detail)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            sub = detail[0]
            if sub[0] == Nodetype.NAME:
                fields[field_name] = [_as_rosbags(x, sub[1]) for x in v]
            elif sub[1][0] == "string":
                fields[field_name] = list(v)
            else:
                dtype = {"uint8": np.uint8, "char": np.uint8, "float64": np.float64}[sub[1][0]]
                fields[field_name] = (
                    np.frombuffer(bytes(v), dtype=np.uint8) if dtype is np.uint8 else np.array(v, dtype=dtype)
                )
        else:
            fields[field_name] = v
    return JAZZY.types[name](**fields)


@pytest.mark.parametrize("name", sorted(MESSAGE_TYPES))
def test_every_struct_writes_the_cdr_rosbags_writes(name: str) -> None:
    cls = MESSAGE_TYPES[name]
    sample = _fill(cls, [0])
    ours = bytes(sample.serialize())
    assert ours == bytes(JAZZY.serialize_cdr(_as_rosbags(sample, name), name))
    assert bytes(cls.deserialize(ours).serialize()) == ours


@pytest.mark.parametrize("name", sorted(MESSAGE_TYPES))
def test_type_hashes(name: str) -> None:
    cls = MESSAGE_TYPES[name]
    ours = type_hash(cls)
    assert ours == rihs01(_description(JAZZY, name))
    if not name.startswith("rmw_dds_common/"):
        # rosbags hashes .msg text itself; it reads char as FIELD_TYPE_CHAR where rosidl (through the
        # .idl that rosidl_adapter writes, char -> uint8) has FIELD_TYPE_UINT8: only Gid has a char.
        assert ours == JAZZY.hash_rihs01(name)
    assert user_data(cls) == f"typehash={ours};".encode()


# Hashes ROS 2 published, for types whose definitions rosbags also ships (or that are short enough to
# spell out): the topic metadata in rosbag2's test bags (rosbag2_cpp/test/rosbag2_cpp/bags/*.mcap, Dec
# 2023). std_msgs/String's is the one rosbags computes and ROS 2 tools print (not found in a ROS 2
# repository itself).
PUBLISHED = {
    "std_msgs/msg/String": "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    "rcl_interfaces/msg/Log": "RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac",
    "rcl_interfaces/msg/ParameterEvent": (
        "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204"
    ),
}


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_the_hash_function_gives_the_hashes_ros2_published(name: str) -> None:
    assert rihs01(_description(JAZZY, name)) == PUBLISHED[name]


def test_bounded_strings_and_defaults_hash_as_ros2_does() -> None:
    # test_msgs/msg/Strings (ros2/test_interface_files msg/Strings.msg): six strings and six bounded
    # ones (<=22), most with default values, and a constant; neither defaults nor constants count.
    # rosbag2_tests/resources/*/bag_with_topics_and_service_events/metadata.yaml gives its hash.
    names = ["string_value", *(f"string_value_default{i}" for i in range(1, 6))]
    string = {"type_id": 17, "capacity": 0, "string_capacity": 0, "nested_type_name": ""}
    fields = [
        {"name": n, "type": string, "default_value": "Hello world!" if n[-1].isdigit() else ""} for n in names
    ]
    fields += [
        {"name": "bounded_" + f["name"], "type": {**f["type"], "type_id": 21, "string_capacity": 22}}
        for f in fields
    ]
    desc = {
        "type_description": {"type_name": "test_msgs/msg/Strings", "fields": fields},
        "referenced_type_descriptions": [],
    }
    assert rihs01(desc) == "RIHS01_eee55533636293ac7c94c62432eedb5777eb849847d2a17b4dcead8c4a20ab32"
    # rosbag2_interfaces/msg/WriteSplitEvent as it was in Dec 2023 (closed_file, opened_file).
    split = {
        "type_description": {
            "type_name": "rosbag2_interfaces/msg/WriteSplitEvent",
            "fields": [{"name": "closed_file", "type": string}, {"name": "opened_file", "type": string}],
        },
        "referenced_type_descriptions": [],
    }
    assert rihs01(split) == "RIHS01_5ef58f7106a5cff8f5a794028c18117ee21015850ddcc567df449f41932960f8"
    with pytest.raises(InputError, match="type description"):
        rihs01({"type_description": {}})
