"""The fast TFMessage CDR reader and writer: against cyclonedds' and rosbags' serialisers, damaged bytes."""

from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds (the 'ros' extra) is not installed")

import struct

from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.typesys import Stores, get_typestore

from deixis.ros.cdr import CdrError, decode_tf_message, encode_tf_message
from deixis.ros.messages import Header, Quaternion, TFMessage, Time, Transform, TransformStamped, Vector3
from deixis.ros.session import TFSample

from strategies import mutated

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types

names = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=12)
numbers = st.floats(allow_nan=True, allow_infinity=True, width=64)
samples = st.builds(
    TFSample,
    parent=names,
    child=names,
    sec=st.integers(-(2**31), 2**31 - 1),
    nanosec=st.integers(0, 2**32 - 1),
    translation=st.tuples(numbers, numbers, numbers),
    rotation=st.tuples(numbers, numbers, numbers, numbers),
)
messages = st.lists(samples, max_size=6)


def _ours(transforms: list[TFSample]) -> TFMessage:
    return TFMessage(
        transforms=[
            TransformStamped(
                Header(Time(tf.sec, tf.nanosec), tf.parent),
                tf.child,
                Transform(Vector3(*tf.translation), Quaternion(*tf.rotation)),
            )
            for tf in transforms
        ]
    )


def _rosbags(transforms: list[TFSample]) -> object:
    return T["tf2_msgs/msg/TFMessage"](
        transforms=[
            T["geometry_msgs/msg/TransformStamped"](
                header=T["std_msgs/msg/Header"](
                    stamp=T["builtin_interfaces/msg/Time"](sec=tf.sec, nanosec=tf.nanosec), frame_id=tf.parent
                ),
                child_frame_id=tf.child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](*tf.translation),
                    rotation=T["geometry_msgs/msg/Quaternion"](*tf.rotation),
                ),
            )
            for tf in transforms
        ]
    )


def _same(a: tuple[TFSample, ...], b: list[TFSample]) -> bool:
    """Equal, NaN equal to NaN (compared as the float64 bytes)."""

    def key(tf: TFSample) -> tuple[object, ...]:
        floats = struct.pack("<7d", *tf.translation, *tf.rotation)
        return (tf.parent, tf.child, tf.sec, tf.nanosec, floats)

    return [key(x) for x in a] == [key(x) for x in b]


@settings(max_examples=200, deadline=None)
@given(messages)
def test_encode_writes_the_bytes_of_cyclonedds_and_rosbags(transforms: list[TFSample]) -> None:
    cdr = encode_tf_message(transforms)
    assert cdr == bytes(_ours(transforms).serialize())
    assert cdr == bytes(STORE.serialize_cdr(_rosbags(transforms), "tf2_msgs/msg/TFMessage"))


@settings(max_examples=200, deadline=None)
@given(messages, st.booleans(), st.integers(0, 3))
def test_decode_reads_what_cyclonedds_reads(transforms: list[TFSample], little: bool, pad: int) -> None:
    cdr = bytes(STORE.serialize_cdr(_rosbags(transforms), "tf2_msgs/msg/TFMessage", little_endian=little))
    cdr += b"\x00" * pad  # what Cyclone DDS adds, to a multiple of 4
    got = decode_tf_message(cdr)
    assert _same(got, transforms)
    if little:
        theirs = TFMessage.deserialize(cdr)
        assert [t.child_frame_id for t in theirs.transforms] == [tf.child for tf in got]


def test_decode_a_frame_of_one_person() -> None:
    tf = TFSample("openni_depth_frame", "head_1", 1_700_000_000, 5, (1.0, -2.0, 3.5), (0.0, 0.0, 0.0, 1.0))
    (back,) = decode_tf_message(encode_tf_message([tf]))
    assert back == tf
    assert decode_tf_message(encode_tf_message([])) == ()


@pytest.mark.parametrize(
    ("cdr", "message"),
    [
        (b"", "not plain CDR"),
        (b"\x00\x01\x00\x00", "not plain CDR"),
        (b"\x00\x02\x00\x00\x00\x00\x00\x00", "not plain CDR"),  # PL_CDR_BE: not what ROS 2 sends
        (b"\x00\x01\x00\x00\xff\xff\xff\xff", "transforms announced"),
    ],
)
def test_bad_headers_and_counts(cdr: bytes, message: str) -> None:
    with pytest.raises(CdrError, match=message):
        decode_tf_message(cdr)


def test_every_truncation_is_an_error() -> None:
    tf = TFSample("openni_depth_frame", "left_hand_1", 1, 2, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0))
    cdr = encode_tf_message([tf, tf])
    for n in range(len(cdr)):
        with pytest.raises(CdrError):
            decode_tf_message(cdr[:n])


def test_strings_must_be_utf8_and_end_in_nul() -> None:
    cdr = bytearray(encode_tf_message([TFSample("ab", "cd", 0, 0, (0.0, 0.0, 0.0))]))
    i = cdr.index(b"ab")
    bad = bytes(cdr[:i]) + b"\xff\xfe" + bytes(cdr[i + 2 :])
    with pytest.raises(CdrError, match="not UTF-8"):
        decode_tf_message(bad)
    no_nul = bytes(cdr[: i + 2]) + b"x" + bytes(cdr[i + 3 :])
    with pytest.raises(CdrError, match="final NUL"):
        decode_tf_message(no_nul)


def test_encode_refuses_what_cdr_cannot_carry() -> None:
    with pytest.raises(CdrError):
        encode_tf_message([TFSample("a", "b", 2**31, 0, (0.0, 0.0, 0.0))])
    with pytest.raises(CdrError):
        encode_tf_message([TFSample("a", "\ud800", 0, 0, (0.0, 0.0, 0.0))])


_FRAME = encode_tf_message(
    [
        TFSample("openni_depth_frame", f"{j}_1", 1_700_000_000, 1000 * k, (0.1 * k, 0.2, 1.5))
        for k, j in enumerate(("head", "neck", "left_hand", "right_hand"))
    ]
)


@settings(max_examples=300, deadline=None)
@given(mutated(_FRAME))
def test_damaged_bytes_are_a_cdr_error_or_transforms(cdr: bytes) -> None:
    try:
        got = decode_tf_message(cdr)
    except CdrError:
        return
    for tf in got:  # whatever decodes is well-typed
        assert isinstance(tf.parent, str) and isinstance(tf.child, str)
        assert all(isinstance(v, float) for v in (*tf.translation, *tf.rotation))
        assert -(2**31) <= tf.sec < 2**31 and 0 <= tf.nanosec < 2**32
