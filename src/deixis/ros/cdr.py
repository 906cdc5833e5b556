"""Fast ``tf2_msgs/msg/TFMessage`` CDR: the TF paths of the node and the player without cyclonedds' Python.

Cyclone DDS' Python binding serialises and deserialises a sample field by field in Python: about
25 us per transform to read, 5 ms for a frame of 16 people with 12 joints each, and about as much
to write. The node reads TF as bytes (:func:`~deixis.ros.dds.take_raw`) and decodes it here
(:func:`decode_tf_message`), a few ``struct`` calls per transform, into the session's
:class:`~deixis.ros.session.TFSample` directly; :class:`~deixis.ros.tools.TFPublisher` encodes
with :func:`encode_tf_message` and writes the bytes (:func:`~deixis.ros.dds.write_raw`).
``tests/ros/test_cdr.py`` checks both against cyclonedds' and rosbags' CDR on random messages, and
the decoder on damaged bytes.

The layout is plain CDR (XCDR1), as every ROS 2 RMW sends it: a 4-byte encapsulation header (``00
01`` little endian, ``00 00`` big endian, then two option bytes), then, aligned to each primitive's
size counted from the end of the header, ``uint32`` the number of transforms and for each one
``int32 sec``, ``uint32 nanosec``, ``string frame_id``, ``string child_frame_id`` (a ``uint32``
length counting a final NUL, then the UTF-8 bytes and the NUL), and seven ``float64`` (the
translation ``x, y, z`` and the rotation ``x, y, z, w``). Bytes after the last transform (Cyclone
DDS pads a sample to a multiple of 4) are ignored, as by cyclonedds.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable

from deixis.ros.session import TFSample

__all__ = ["CdrError", "decode_tf_message", "encode_tf_message"]

_HEADER = 4
# The smallest transform: two int32, two strings of one byte (just the NUL) each with its length,
# padding to 8, seven float64.
_MIN_TRANSFORM = 4 + 4 + 4 + 1 + 3 + 4 + 1 + 3 + 56


class CdrError(ValueError):
    """Bytes that are not the CDR of the message expected (truncated, inconsistent, not UTF-8)."""


def decode_tf_message(cdr: bytes) -> tuple[TFSample, ...]:
    """The transforms of one CDR-encoded ``TFMessage`` (header included), as :class:`TFSample`.

    Raises :class:`CdrError` (a :class:`ValueError`) for bytes that are not one: an unknown
    encapsulation, a length beyond the end, a string without its final NUL or not UTF-8.
    """
    data = memoryview(cdr)
    size = len(data)
    if size < _HEADER + 4 or data[0] != 0 or data[1] not in (0, 1):
        raise CdrError(f"not plain CDR: encapsulation {bytes(data[:2]).hex() or 'missing'}")
    order = "<" if data[1] == 1 else ">"
    u32 = struct.Struct(order + "I")
    time_ = struct.Struct(order + "iI")
    floats = struct.Struct(order + "7d")
    pos = _HEADER
    (count,) = u32.unpack_from(data, pos)
    pos += 4
    if count > (size - pos) // _MIN_TRANSFORM:
        raise CdrError(f"{count} transforms announced in {size} bytes")

    def text() -> str:
        nonlocal pos
        pos += -(pos - _HEADER) % 4
        if pos + 4 > size:
            raise CdrError("truncated: a string's length is missing")
        (length,) = u32.unpack_from(data, pos)
        pos += 4
        end = pos + length
        if length < 1 or end > size or data[end - 1] != 0:
            raise CdrError(f"a string of {length} bytes does not fit or lacks its final NUL")
        try:
            value = bytes(data[pos : end - 1]).decode("utf-8")
        except UnicodeDecodeError as err:
            raise CdrError(f"a string that is not UTF-8: {err}") from None
        pos = end
        return value

    out = []
    try:
        for _ in range(count):
            pos += -(pos - _HEADER) % 4
            sec, nanosec = time_.unpack_from(data, pos)
            pos += 8
            parent = text()
            child = text()
            pos += -(pos - _HEADER) % 8
            x, y, z, qx, qy, qz, qw = floats.unpack_from(data, pos)
            pos += 56
            out.append(TFSample(parent, child, sec, nanosec, (x, y, z), (qx, qy, qz, qw)))
    except struct.error as err:
        raise CdrError(f"truncated: {err}") from None
    return tuple(out)


_LE_TIME = struct.Struct("<iI")
_LE_U32 = struct.Struct("<I")
_LE_FLOATS = struct.Struct("<7d")


def encode_tf_message(transforms: Iterable[TFSample]) -> bytes:
    """One ``TFMessage`` of ``transforms`` as little-endian plain CDR, header included.

    The same bytes as cyclonedds' and rosbags' serialisers (no padding after the last field).
    Raises :class:`CdrError` for a stamp or a string CDR cannot carry.
    """
    items = list(transforms)
    out = bytearray(b"\x00\x01\x00\x00")
    out += _LE_U32.pack(len(items))

    def align(n: int) -> None:
        out.extend(b"\x00" * (-(len(out) - _HEADER) % n))

    def text(value: str) -> None:
        data = value.encode("utf-8")
        align(4)
        out.extend(_LE_U32.pack(len(data) + 1))
        out.extend(data)
        out.append(0)

    try:
        for tf in items:
            align(4)
            out.extend(_LE_TIME.pack(tf.sec, tf.nanosec))
            text(tf.parent)
            text(tf.child)
            align(8)
            out.extend(_LE_FLOATS.pack(*tf.translation, *tf.rotation))
    except (struct.error, UnicodeEncodeError) as err:
        raise CdrError(f"cannot encode a transform as CDR: {err}") from None
    return bytes(out)
