"""ROS 2 message types as Cyclone DDS IDL structs, laid out exactly as ROS 2 puts them on the wire.

ROS 2 (every RMW) maps a topic ``/foo`` to the DDS topic ``rt/foo`` and a message ``pkg/msg/Name`` to
the DDS type ``pkg::msg::dds_::Name_``, serialised as plain (XCDR1) CDR of a *final* struct whose
fields are the ``.msg`` fields in order. The classes below are those structs, so a
``DataWriter(TFMessage)`` here is a ``tf2_msgs/msg/TFMessage`` publisher to a ROS 2 graph, without
ROS 2 installed. The tests check the bytes against ``rosbags``' ROS 2 CDR serialiser.

=================================  =========================================================
ROS 2 message                      fields (``.msg`` order)
=================================  =========================================================
``builtin_interfaces/msg/Time``    ``int32 sec``, ``uint32 nanosec``
``std_msgs/msg/Header``            ``Time stamp``, ``string frame_id``
``std_msgs/msg/String``            ``string data``
``geometry_msgs/msg/Vector3``      ``float64 x, y, z``
``geometry_msgs/msg/Quaternion``   ``float64 x, y, z, w`` (``w`` defaults to 1)
``geometry_msgs/msg/Transform``    ``Vector3 translation``, ``Quaternion rotation``
``geometry_msgs/msg/               ``Header header``, ``string child_frame_id``,
TransformStamped``                 ``Transform transform``
``tf2_msgs/msg/TFMessage``         ``TransformStamped[] transforms``
=================================  =========================================================

Importing this module needs ``cyclonedds`` (the ``ros`` extra); without it, it raises
:class:`~deixis.errors.MissingDependencyError`.
"""

# No ``from __future__ import annotations``: cyclonedds reads the field annotations as objects.

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from deixis.errors import InputError, MissingDependencyError

try:
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import float64, int32, sequence, uint32
except ImportError as _err:  # pragma: no cover - exercised only without the extra
    raise MissingDependencyError(
        "deixis.ros needs Cyclone DDS: pip install 'deixis[ros]' (the cyclonedds package)"
    ) from _err

__all__ = [
    "MESSAGE_TYPES",
    "Header",
    "Quaternion",
    "String",
    "TFMessage",
    "Time",
    "Transform",
    "TransformStamped",
    "Vector3",
    "dds_topic",
    "ns_from_time",
    "time_from_ns",
]


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    """``builtin_interfaces/msg/Time``: seconds and nanoseconds since the epoch (or sim start)."""

    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    """``std_msgs/msg/Header``."""

    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    """``std_msgs/msg/String``."""

    data: str = ""


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    """``geometry_msgs/msg/Vector3``."""

    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    """``geometry_msgs/msg/Quaternion`` (the identity by default, as in ROS 2)."""

    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    """``geometry_msgs/msg/Transform``."""

    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    """``geometry_msgs/msg/TransformStamped``: ``child_frame_id`` relative to ``header.frame_id``."""

    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


# mypy does not know cyclonedds' ``sequence[...]`` (its plugin is not configured here); it is a list.
if TYPE_CHECKING:
    _Transforms = list[TransformStamped]
else:
    _Transforms = sequence[TransformStamped]


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    """``tf2_msgs/msg/TFMessage``: what ``/tf`` carries."""

    transforms: _Transforms = field(default_factory=list)


#: ROS 2 name -> IDL struct, for the types above.
MESSAGE_TYPES: dict[str, type[IdlStruct]] = {
    "builtin_interfaces/msg/Time": Time,
    "std_msgs/msg/Header": Header,
    "std_msgs/msg/String": String,
    "geometry_msgs/msg/Vector3": Vector3,
    "geometry_msgs/msg/Quaternion": Quaternion,
    "geometry_msgs/msg/Transform": Transform,
    "geometry_msgs/msg/TransformStamped": TransformStamped,
    "tf2_msgs/msg/TFMessage": TFMessage,
}


def dds_topic(name: str) -> str:
    """The DDS topic of ROS 2 topic ``name``: ``"/tf"`` -> ``"rt/tf"`` (``"tf"`` too; no namespace)."""
    text = str(name).strip()
    if text.startswith("rt/"):
        return text
    stripped = text.strip("/")
    if not stripped or "//" in stripped or any(c.isspace() for c in stripped):
        raise InputError(f"not a ROS 2 topic name: {name!r} (expected e.g. /tf or /deixis/resolution)")
    return f"rt/{stripped}"


def time_from_ns(stamp_ns: int) -> Time:
    """A :class:`Time` from integer nanoseconds (``>= 0``)."""
    ns = int(stamp_ns)
    if ns < 0:
        raise InputError(f"ROS 2 time must not be negative, got {ns} ns")
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def ns_from_time(stamp: Time) -> int:
    """Integer nanoseconds of a :class:`Time`."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
