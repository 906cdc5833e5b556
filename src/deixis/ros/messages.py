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

and what the node publishes besides (their fields in ``.msg`` order, as the classes below list them):
``builtin_interfaces/msg/Duration``, ``geometry_msgs/msg/Point``, ``PointStamped``, ``Pose``,
``std_msgs/msg/ColorRGBA``, ``sensor_msgs/msg/CompressedImage``, ``visualization_msgs/msg/Marker``
(its layout from Humble on: ``texture``, ``uv_coordinates`` and ``mesh_file`` included),
``MarkerArray``, ``UVCoordinate``, ``MeshFile``; the camera inputs ``sensor_msgs/msg/Image``,
``CameraInfo`` (with ``RegionOfInterest``), ``PointCloud2`` and ``PointField`` (decoded by
:mod:`deixis.ros.camera` from their bytes, not by these classes: an image is a megabyte);
deixis' own ``deixis_msgs/msg/PointingResult`` and
``Candidate`` (the ``.msg`` files in ``ros/deixis_msgs/`` at the repository root); and the graph
announcement ``rmw_dds_common/msg/ParticipantEntitiesInfo`` with ``NodeEntitiesInfo`` and ``Gid``
(``char[16]``: the layout of Iron and later; Humble's was ``char[24]``).

A ``.msg`` ``char`` is an IDL ``uint8`` (``rosidl_adapter`` maps it so), a bounded ``string<=N`` a
``bounded_str[N]`` (same bytes on the wire, a different type hash). :mod:`deixis.ros.typehash` reads
these classes to compute the ROS 2 type hashes the node announces.

Importing this module needs ``cyclonedds`` (the ``ros`` extra); without it, it raises
:class:`~deixis.errors.MissingDependencyError`.
"""

# No ``from __future__ import annotations``: cyclonedds reads the field annotations as objects.

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from deixis.errors import InputError, MissingDependencyError

try:
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import array, bounded_str, float32, float64, int32, sequence, uint8, uint32
except ImportError as _err:  # pragma: no cover - exercised only without the extra
    raise MissingDependencyError(
        "deixis.ros needs Cyclone DDS: pip install 'deixis[ros]' (the cyclonedds package)"
    ) from _err

__all__ = [
    "MESSAGE_TYPES",
    "CameraInfo",
    "Candidate",
    "ColorRGBA",
    "CompressedImage",
    "Duration",
    "Gid",
    "Header",
    "Image",
    "Marker",
    "MarkerArray",
    "MeshFile",
    "NodeEntitiesInfo",
    "ParticipantEntitiesInfo",
    "Point",
    "PointCloud2",
    "PointField",
    "PointStamped",
    "PointingResult",
    "Pose",
    "Quaternion",
    "RegionOfInterest",
    "String",
    "TFMessage",
    "Time",
    "Transform",
    "TransformStamped",
    "UVCoordinate",
    "Vector3",
    "dds_topic",
    "ns_from_time",
    "ros_type_name",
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


# mypy does not know cyclonedds' ``sequence[...]``, ``array[...]`` or ``bounded_str[...]`` (its plugin is
# not configured here): to mypy they are lists and strings, to cyclonedds (at run time) the IDL types.
if TYPE_CHECKING:
    _Transforms = list[TransformStamped]
    _Bytes = list[int]
    _Gid16 = bytes
    _Str256 = str
else:
    _Transforms = sequence[TransformStamped]
    _Bytes = sequence[uint8]
    _Gid16 = array[uint8, 16]
    _Str256 = bounded_str[256]


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    """``tf2_msgs/msg/TFMessage``: what ``/tf`` and ``/tf_static`` carry."""

    transforms: _Transforms = field(default_factory=list)


@dataclass
class Duration(IdlStruct, typename="builtin_interfaces::msg::dds_::Duration_"):
    """``builtin_interfaces/msg/Duration``."""

    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    """``geometry_msgs/msg/Point``."""

    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class PointStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PointStamped_"):
    """``geometry_msgs/msg/PointStamped``: what ``/deixis/target`` carries."""

    header: Header = field(default_factory=Header)
    point: Point = field(default_factory=Point)


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    """``geometry_msgs/msg/Pose``."""

    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class ColorRGBA(IdlStruct, typename="std_msgs::msg::dds_::ColorRGBA_"):
    """``std_msgs/msg/ColorRGBA`` (``float32`` components in 0..1)."""

    r: float32 = 0.0
    g: float32 = 0.0
    b: float32 = 0.0
    a: float32 = 0.0


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    """``sensor_msgs/msg/CompressedImage`` (a marker's texture; deixis leaves it empty)."""

    header: Header = field(default_factory=Header)
    format: str = ""
    data: _Bytes = field(default_factory=list)


@dataclass
class UVCoordinate(IdlStruct, typename="visualization_msgs::msg::dds_::UVCoordinate_"):
    """``visualization_msgs/msg/UVCoordinate``."""

    u: float32 = 0.0
    v: float32 = 0.0


@dataclass
class MeshFile(IdlStruct, typename="visualization_msgs::msg::dds_::MeshFile_"):
    """``visualization_msgs/msg/MeshFile``."""

    filename: str = ""
    data: _Bytes = field(default_factory=list)


if TYPE_CHECKING:
    _Points = list[Point]
    _Colors = list[ColorRGBA]
    _UVs = list[UVCoordinate]
else:
    _Points = sequence[Point]
    _Colors = sequence[ColorRGBA]
    _UVs = sequence[UVCoordinate]


@dataclass
class Marker(IdlStruct, typename="visualization_msgs::msg::dds_::Marker_"):
    """``visualization_msgs/msg/Marker``, Humble's layout and later's.

    The type and action constants are the class attributes in capitals (not fields).
    """

    ARROW = 0
    SPHERE = 2
    LINE_STRIP = 4
    LINE_LIST = 5
    SPHERE_LIST = 7
    TEXT_VIEW_FACING = 9
    TRIANGLE_LIST = 11
    ADD = 0
    DELETE = 2
    DELETEALL = 3

    header: Header = field(default_factory=Header)
    ns: str = ""
    id: int32 = 0
    type: int32 = 0
    action: int32 = 0
    pose: Pose = field(default_factory=Pose)
    scale: Vector3 = field(default_factory=Vector3)
    color: ColorRGBA = field(default_factory=ColorRGBA)
    lifetime: Duration = field(default_factory=Duration)
    frame_locked: bool = False
    points: _Points = field(default_factory=list)
    colors: _Colors = field(default_factory=list)
    texture_resource: str = ""
    texture: CompressedImage = field(default_factory=CompressedImage)
    uv_coordinates: _UVs = field(default_factory=list)
    text: str = ""
    mesh_resource: str = ""
    mesh_file: MeshFile = field(default_factory=MeshFile)
    mesh_use_embedded_materials: bool = False


if TYPE_CHECKING:
    _Markers = list[Marker]
else:
    _Markers = sequence[Marker]


@dataclass
class MarkerArray(IdlStruct, typename="visualization_msgs::msg::dds_::MarkerArray_"):
    """``visualization_msgs/msg/MarkerArray``: what ``/deixis/markers`` carries (RViz)."""

    markers: _Markers = field(default_factory=list)


@dataclass
class Candidate(IdlStruct, typename="deixis_msgs::msg::dds_::Candidate_"):
    """``deixis_msgs/msg/Candidate`` (``ros/deixis_msgs/msg/Candidate.msg``)."""

    id: str = ""
    label: str = ""
    distance: float64 = 0.0
    probability: float64 = 0.0
    position: Point = field(default_factory=Point)


if TYPE_CHECKING:
    _Candidates = list[Candidate]
    _Strings = list[str]
else:
    _Candidates = sequence[Candidate]
    _Strings = sequence[str]


@dataclass
class PointingResult(IdlStruct, typename="deixis_msgs::msg::dds_::PointingResult_"):
    """``deixis_msgs/msg/PointingResult`` (``ros/deixis_msgs/msg/PointingResult.msg``).

    What ``/deixis/result`` carries. The ``DECISION_*`` constants are class attributes (not fields).
    """

    DECISION_NONE = 0
    DECISION_UNIQUE = 1
    DECISION_AMBIGUOUS = 2

    header: Header = field(default_factory=Header)
    person: str = ""
    arm: str = ""
    decision: uint8 = 0
    target_id: str = ""
    candidates: _Candidates = field(default_factory=list)
    probability_none: float64 = 0.0
    question: str = ""
    ambiguous_ids: _Strings = field(default_factory=list)
    ray_origin: Point = field(default_factory=Point)
    ray_direction: Vector3 = field(default_factory=Vector3)
    final: bool = False
    answered: bool = False
    request: str = ""
    note: str = ""


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    """``sensor_msgs/msg/Image``: ``height`` rows of ``step`` bytes, pixels in ``encoding`` (``rgb8``...)."""

    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    encoding: str = ""
    is_bigendian: uint8 = 0
    step: uint32 = 0
    data: _Bytes = field(default_factory=list)


if TYPE_CHECKING:
    _Floats = list[float]
    _Floats9 = list[float]
    _Floats12 = list[float]
else:
    _Floats = sequence[float64]
    _Floats9 = array[float64, 9]
    _Floats12 = array[float64, 12]


@dataclass
class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::dds_::RegionOfInterest_"):
    """``sensor_msgs/msg/RegionOfInterest``."""

    x_offset: uint32 = 0
    y_offset: uint32 = 0
    height: uint32 = 0
    width: uint32 = 0
    do_rectify: bool = False


@dataclass
class CameraInfo(IdlStruct, typename="sensor_msgs::msg::dds_::CameraInfo_"):
    """``sensor_msgs/msg/CameraInfo``: ``k`` is the 3x3 intrinsic matrix, row by row."""

    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    distortion_model: str = ""
    d: _Floats = field(default_factory=list)
    k: _Floats9 = field(default_factory=lambda: [0.0] * 9)
    r: _Floats9 = field(default_factory=lambda: [0.0] * 9)
    p: _Floats12 = field(default_factory=lambda: [0.0] * 12)
    binning_x: uint32 = 0
    binning_y: uint32 = 0
    roi: RegionOfInterest = field(default_factory=RegionOfInterest)


@dataclass
class PointField(IdlStruct, typename="sensor_msgs::msg::dds_::PointField_"):
    """``sensor_msgs/msg/PointField``; the datatype constants are the class attributes in capitals."""

    INT8 = 1
    UINT8 = 2
    INT16 = 3
    UINT16 = 4
    INT32 = 5
    UINT32 = 6
    FLOAT32 = 7
    FLOAT64 = 8

    name: str = ""
    offset: uint32 = 0
    datatype: uint8 = 0
    count: uint32 = 0


if TYPE_CHECKING:
    _PointFields = list[PointField]
else:
    _PointFields = sequence[PointField]


@dataclass
class PointCloud2(IdlStruct, typename="sensor_msgs::msg::dds_::PointCloud2_"):
    """``sensor_msgs/msg/PointCloud2``: ``height`` rows of ``width`` points of ``point_step`` bytes."""

    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    fields: _PointFields = field(default_factory=list)
    is_bigendian: bool = False
    point_step: uint32 = 0
    row_step: uint32 = 0
    data: _Bytes = field(default_factory=list)
    is_dense: bool = False


@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    """``rmw_dds_common/msg/Gid`` (Iron and later): a DDS entity's GUID, 16 bytes."""

    data: _Gid16 = bytes(16)


if TYPE_CHECKING:
    _Gids = list[Gid]
else:
    _Gids = sequence[Gid]


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    """``rmw_dds_common/msg/NodeEntitiesInfo``: one node and the GIDs of its readers and writers."""

    node_namespace: _Str256 = ""
    node_name: _Str256 = ""
    reader_gid_seq: _Gids = field(default_factory=list)
    writer_gid_seq: _Gids = field(default_factory=list)


if TYPE_CHECKING:
    _Nodes = list[NodeEntitiesInfo]
else:
    _Nodes = sequence[NodeEntitiesInfo]


@dataclass
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    """``rmw_dds_common/msg/ParticipantEntitiesInfo``: what ``ros_discovery_info`` carries."""

    gid: Gid = field(default_factory=Gid)
    node_entities_info_seq: _Nodes = field(default_factory=list)


_ALL: tuple[type[IdlStruct], ...] = (
    Time,
    Duration,
    Header,
    String,
    ColorRGBA,
    Vector3,
    Point,
    Quaternion,
    Pose,
    Transform,
    TransformStamped,
    PointStamped,
    TFMessage,
    CompressedImage,
    UVCoordinate,
    MeshFile,
    Marker,
    MarkerArray,
    Candidate,
    PointingResult,
    Image,
    RegionOfInterest,
    CameraInfo,
    PointField,
    PointCloud2,
    Gid,
    NodeEntitiesInfo,
    ParticipantEntitiesInfo,
)


def ros_type_name(cls: type[IdlStruct]) -> str:
    """The ROS 2 name of an IDL struct: ``pkg::msg::dds_::Name_`` -> ``pkg/msg/Name``."""
    idl = str(cls.__idl_typename__)
    parts = idl.split("::")
    if len(parts) != 4 or parts[2] != "dds_" or not parts[3].endswith("_"):
        raise InputError(f"not a ROS 2 DDS type name: {idl!r}")
    return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"


#: ROS 2 name -> IDL struct, for the types above.
MESSAGE_TYPES: dict[str, type[IdlStruct]] = {ros_type_name(cls): cls for cls in _ALL}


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
