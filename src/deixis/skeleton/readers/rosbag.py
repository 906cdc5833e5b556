"""Skeletons published as TF frames, read from ROS 1 ``.bag`` and ROS 2 bags (sqlite3 ``.db3``, MCAP).

How skeleton trackers put people on ROS: ``openni_tracker`` broadcasts one TF frame per joint and
user, child frame ``<joint>_<user>`` (``head_1``, ``left_hand_1``...) with parent
``openni_depth_frame``, on ``/tf`` (``tf/tfMessage`` in old ROS 1 bags, ``tf2_msgs/TFMessage`` since).
Each joint is sent in its own message with its own ``ros::Time::now()`` stamp, so the reader groups a
user's transforms into frames: a new frame starts when a joint repeats or the stamps spread more than
``frame_tolerance`` (default 10 ms, a third of a 30 Hz frame). A frame's time is its first stamp.

Joint names are looked up in a tracker map (default ``openni``; NITE's left/right are mirrored, see
:mod:`deixis.skeleton.trackers` and the ``mirrored`` flag). Child frames that are not
``<name>_<number>``, or whose name is no joint (robot links, cameras), are skipped; a bag without any
skeleton frame is an error listing the frames it has. All skeleton transforms must share one parent
frame, which becomes the stream's frame; positions are the transforms' translations in it. ``up``
defaults to ``(0, 0, 1)``: openni_tracker's frame is x forward, y left, z up.

Reading uses ``rosbags.highlevel.AnyReader``: ROS 1 bags and recent ROS 2 bags carry their message
definitions; for ROS 2 bags without them the ROS 2 Humble type store (which has
``tf2_msgs/msg/TFMessage``) is the default. Writing (:func:`write_tf_bag`, used by the tests and for
exporting) needs the type registered by hand for ROS 1, whose Noetic store lacks ``tf2_msgs``.
"""

from __future__ import annotations

import functools
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from deixis.errors import DataFormatError, InputError, MissingDependencyError
from deixis.geometry.rays import MAX_COORDINATE
from deixis.outputs import atomic_file, check_output, staged_directory
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers._common import short, tracks_from_rows
from deixis.skeleton.stream import SkeletonStream
from deixis.skeleton.trackers import TrackerMap, get_tracker, parse_tf_frame, swap_side

__all__ = [
    "TF_TYPES",
    "GroupedFrame",
    "TFFrameGrouper",
    "bag_errors",
    "bag_messages",
    "default_typestore",
    "open_bag",
    "read_rosbag",
    "tf_joint_name",
    "tf_skeleton_joint",
    "write_tf_bag",
]

#: Message types carrying TF (ROS 2 spelling as rosbags normalises them).
TF_TYPES = ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")

_TFMESSAGE_MSG = "geometry_msgs/TransformStamped[] transforms\n"


#: One grouped skeleton frame: ``(time, user, {joint: (x, y, z)})``, time being its first stamp (s).
GroupedFrame = tuple[float, str, dict[Joint, tuple[float, float, float]]]


def tf_skeleton_joint(
    child_frame_id: str, tracker: TrackerMap, *, mirrored: bool | None = None, prefix: str = ""
) -> tuple[str, Joint] | None:
    """``"head_1"`` -> ``("1", Joint.HEAD)``: the user and joint a TF child frame is, or None.

    ``prefix`` (e.g. ``"skel_"``) must start the child frame (after any leading ``/``) and is removed
    before the ``<joint>_<user>`` name is parsed; frames without it are not skeleton frames. Names
    are looked up in ``tracker`` (``mirrored`` as in :meth:`TrackerMap.get`); unknown names give None.
    """
    child = str(child_frame_id).lstrip("/")
    if prefix:
        if not child.startswith(prefix):
            return None
        child = child[len(prefix) :]
    parsed = parse_tf_frame(child)
    if parsed is None:
        return None
    name, user = parsed
    joint = tracker.get(name, mirrored=mirrored)
    return None if joint is None else (user, joint)


class TFFrameGrouper:
    """Per-joint transforms into per-user frames, one sample at a time (the module docstring's rule).

    :meth:`add` a user's samples in time order; it returns the frame the sample *closed* (a joint
    repeated, or the stamps spread more than ``tolerance`` seconds), or None. A live reader does not
    want to wait for the next frame to start: :meth:`complete` tells when the open frame already has
    every joint the user had in its earlier frames, and :meth:`flush` closes open frames.
    :func:`read_rosbag` groups whole bags with it, so live and recorded skeletons are grouped alike.
    """

    def __init__(self, tolerance: float = 0.010) -> None:
        if not (np.isfinite(tolerance) and tolerance >= 0):
            raise InputError(f"frame tolerance must be a number of seconds >= 0, got {tolerance!r}")
        self.tolerance = float(tolerance)
        self._open: dict[str, GroupedFrame] = {}
        self._known: dict[str, set[Joint]] = {}

    def add(
        self, time: float, user: str, joint: Joint, xyz: tuple[float, float, float]
    ) -> GroupedFrame | None:
        """Add one transform; returns the user's frame it closed, if any."""
        t = float(time)
        closed: GroupedFrame | None = None
        current = self._open.get(user)
        if current is not None and (joint in current[2] or t - current[0] > self.tolerance):
            closed = self._close(user)
            current = None
        if current is None:
            current = (t, user, {})
            self._open[user] = current
        current[2][joint] = xyz
        return closed

    def _close(self, user: str) -> GroupedFrame:
        frame = self._open.pop(user)
        self._known.setdefault(user, set()).update(frame[2])
        return frame

    def complete(self, user: str) -> bool:
        """Whether ``user``'s open frame has every joint seen in the user's earlier frames (and any)."""
        current = self._open.get(user)
        known = self._known.get(user)
        return current is not None and known is not None and bool(known) and known.issubset(current[2])

    def open_users(self) -> tuple[str, ...]:
        """Users with an open frame."""
        return tuple(self._open)

    def flush(self, user: str | None = None) -> list[GroupedFrame]:
        """Close the open frame of ``user`` (default: every user's) and return the closed frames."""
        users = list(self._open) if user is None else [user] if user in self._open else []
        return [self._close(u) for u in users]


def tf_joint_name(
    joint: Joint, names: Literal["openni", "deixis"] = "openni", mirrored: bool = True
) -> str | None:
    """The TF name (before ``_<user>``) :func:`write_tf_bag` gives ``joint``, or None if it is left out.

    ``"openni"``: openni_tracker's 15 joints only, with NITE's mirrored sides when ``mirrored``;
    ``"deixis"``: every joint under its deixis name.
    """
    if names == "deixis":
        return joint.value
    if joint not in _OPENNI_JOINTS:
        return None
    return (swap_side(joint) if mirrored else joint).value


_OPENNI_JOINTS = frozenset(j for _, j in get_tracker("openni").order)


def _rosbags() -> Any:
    try:
        import rosbags.highlevel
        import rosbags.typesys
    except ImportError as err:  # pragma: no cover - rosbags is a core dependency
        raise MissingDependencyError("reading ROS bags needs rosbags: pip install rosbags") from err
    import rosbags

    return rosbags


@functools.cache
def default_typestore() -> Any:
    """The ROS 2 Humble type store, for bags that carry no message definitions (made once)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


@functools.cache
def bag_errors() -> tuple[type[BaseException], ...]:
    """What rosbags raises for a damaged or foreign bag, caught only around calls into rosbags.

    Its own errors (``AnyReaderError`` wraps the ROS 1 and ROS 2 readers' ``ReaderError``, its type
    parser's ``TypesysError`` and its deserialisers' ``SerdeError``), and what its parsers let through
    on damaged bytes: ``struct.error``, ``IndexError`` and ``KeyError`` (a record shorter than its length
    fields say, or naming a connection or chunk that is not there), ``ValueError`` (``UnicodeDecodeError``
    among them), ``TypeError`` (a ``metadata.yaml`` value of the wrong type), ``AssertionError`` (the ROS
    1 reader checks some records with ``assert``), ``MemoryError`` (a damaged length field asking for
    exabytes: the allocation fails at once), sqlite's errors (``sqlite3.Error``, and ``apsw.Error``:
    rosbags reads ``.db3`` through apsw), decompression errors (``zlib.error``, ``OSError`` and
    ``EOFError`` for bz2/lz4/zstd), ``OverflowError``.
    """
    import sqlite3
    import struct
    import zlib

    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError

    errors: tuple[type[BaseException], ...] = (
        AnyReaderError,
        Reader1Error,
        Reader2Error,
        SerdeError,
        TypesysError,
        struct.error,
        IndexError,
        KeyError,
        ValueError,
        TypeError,
        AssertionError,
        MemoryError,
        sqlite3.Error,
        zlib.error,
        OSError,
        EOFError,
        OverflowError,
    )
    try:
        import apsw
    except ImportError:  # pragma: no cover - rosbags depends on apsw
        return errors
    return (*errors, apsw.Error)


def open_bag(path: Path) -> Any:
    """An open ``rosbags.highlevel.AnyReader`` on ``path``; a damaged bag is a :class:`DataFormatError`.

    Close it with ``.close()``. Iterate with :func:`bag_messages`, so that damage found while reading
    is reported the same way.
    """
    _rosbags()
    from rosbags.highlevel import AnyReader

    reader = AnyReader([path], default_typestore=default_typestore())
    try:
        reader.open()
    except bag_errors() as err:
        raise DataFormatError(f"{path}: not a readable ROS bag ({_describe(err)})") from err
    return reader


#: Type stores of bags read before, by their message definitions: rosbags compiles a deserialiser per
#: store, so bags with the same definitions (every bag of one recorder) share one and compile once.
_STORES: dict[tuple[object, ...], Any] = {}
_MAX_STORES = 16


def _store(reader: Any) -> Any:
    key = (
        bool(reader.is2),
        *sorted((c.msgtype, c.msgdef.format.value, c.msgdef.data, c.digest) for c in reader.connections),
    )
    store = _STORES.get(key)
    if store is None:
        if len(_STORES) >= _MAX_STORES:
            _STORES.pop(next(iter(_STORES)))
        store = _STORES[key] = reader.typestore
    return store


def bag_messages(reader: Any, connections: list[Any], path: Path) -> Iterator[tuple[Any, int, Any]]:
    """``(connection, bag time in ns, deserialised message)`` for ``connections``, in bag order.

    Damage found on the way (a truncated chunk, a message that does not deserialise) raises a
    :class:`DataFormatError` naming ``path``, the topic and the message's index.
    """
    errors = bag_errors()
    store = _store(reader)
    deserialize = store.deserialize_cdr if reader.is2 else store.deserialize_ros1
    messages = reader.messages(connections=connections)
    index = 0
    while True:
        try:
            item = next(messages)
        except StopIteration:
            return
        except errors as err:
            raise DataFormatError(f"{path}: damaged bag after {index} messages ({_describe(err)})") from err
        conn, stamp, raw = item
        if isinstance(stamp, bool) or not isinstance(stamp, int):  # a damaged .db3 row
            raise DataFormatError(f"{path}: message {index} on {conn.topic}: its time is {short(stamp)}")
        try:
            msg = deserialize(raw, conn.msgtype)
        except errors as err:
            raise DataFormatError(
                f"{path}: message {index} on {conn.topic}: cannot deserialise {conn.msgtype} "
                f"({_describe(err)})"
            ) from err
        yield conn, stamp, msg
        index += 1


def _describe(err: BaseException) -> str:
    text = str(err)
    return f"{type(err).__name__}: {text[:200]}" if text else type(err).__name__


def _field(obj: Any, path: str, where: str, kind: type | tuple[type, ...]) -> Any:
    """``obj.a.b.c`` for ``path="a.b.c"``, of type ``kind``.

    Checked: the bag's own message definition could name its fields otherwise.
    """
    value = obj
    for name in path.split("."):
        value = getattr(value, name, _MISSING)
        if value is _MISSING:
            raise DataFormatError(
                f"{where}: the message has no field {path!r}; is its type really TFMessage?"
            )
    if isinstance(value, bool) or not isinstance(value, kind):
        raise DataFormatError(
            f"{where}: field {path!r} is {short(value)}, not a {getattr(kind, '__name__', kind)}"
        )
    return value


_MISSING = object()
_NUMBER = (int, float, np.integer, np.floating)


def _tf_samples(
    msg: Any,
    bag_ns: int,
    where: str,
    tmap: TrackerMap,
    mirrored: bool | None,
    seen_children: dict[str, None],
    parents: dict[str, int],
) -> Iterator[tuple[float, str, Joint, tuple[float, float, float]]]:
    """The skeleton joints among the transforms of one TF message, checked."""
    transforms = getattr(msg, "transforms", _MISSING)
    if not isinstance(transforms, list):
        raise DataFormatError(f"{where}: the message has no list 'transforms'; is it really a TFMessage?")
    for k, tfs in enumerate(transforms):
        at = f"{where}, transform {k}"
        child = _field(tfs, "child_frame_id", at, str)
        seen_children.setdefault(child, None)
        hit = tf_skeleton_joint(child, tmap, mirrored=mirrored)
        if hit is None:
            continue
        user, joint = hit
        at = f"{at} ({short(child)})"
        sec = int(_field(tfs, "header.stamp.sec", at, (int, np.integer)))
        nanosec = int(_field(tfs, "header.stamp.nanosec", at, (int, np.integer)))
        t_ns = sec * 1_000_000_000 + nanosec
        if t_ns == 0:
            t_ns = bag_ns
        xyz = tuple(float(_field(tfs, f"transform.translation.{a}", at, _NUMBER)) for a in "xyz")
        if not all(np.isfinite(v) and abs(v) <= MAX_COORDINATE for v in xyz):
            raise DataFormatError(
                f"{at}: translation {short(list(xyz), 80)} is not a position (NaN, infinite or beyond "
                f"±{MAX_COORDINATE:,.0f} m)"
            )
        parent = _field(tfs, "header.frame_id", at, str).lstrip("/")
        parents[parent] = parents.get(parent, 0) + 1
        yield t_ns * 1e-9, user, joint, (xyz[0], xyz[1], xyz[2])


def read_rosbag(
    path: str | os.PathLike[str],
    *,
    topic: str | None = None,
    tracker: str | TrackerMap = "openni",
    mirrored: bool | None = None,
    up: ArrayLike | None = None,
    frame_tolerance: float = 0.010,
) -> SkeletonStream:
    """Read skeleton TF frames from a ROS 1 or ROS 2 bag (module docstring).

    Parameters
    ----------
    path : path
        A ROS 1 ``.bag``, a ROS 2 bag folder, or a single ``.db3`` / ``.mcap`` file.
    topic : str, optional
        Only this topic (default: every TF topic, e.g. ``/tf`` and ``/tf_static``).
    tracker : str or TrackerMap
        Joint names of the publishing tracker (default ``openni``: openni_tracker's names).
    mirrored : bool, optional
        Swap left and right (default: the tracker's; ``openni`` is mirrored).
    up : array-like of shape (3,), optional
        Up in the parent frame (default ``(0, 0, 1)``).
    frame_tolerance : float
        Seconds: transforms of one user closer than this belong to one frame.
    """
    p = Path(path)
    if not p.exists():
        raise DataFormatError(f"{p}: no such file or directory")
    tmap = get_tracker(tracker)
    samples: list[tuple[float, str, Joint, tuple[float, float, float]]] = []
    parents: dict[str, int] = {}
    seen_children: dict[str, None] = {}
    reader = open_bag(p)
    try:
        conns = [
            c for c in reader.connections if c.msgtype in TF_TYPES and (topic is None or c.topic == topic)
        ]
        if not conns:
            found = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
            want = f"topic {topic!r}" if topic else "a TF topic"
            raise DataFormatError(
                f"{p}: no {want} with tf2_msgs/TFMessage; the bag has: {', '.join(found[:20]) or 'no topics'}"
            )
        for index, (conn, bag_ns, msg) in enumerate(bag_messages(reader, conns, p)):
            where = f"{p}: message {index} on {conn.topic}"
            samples.extend(_tf_samples(msg, bag_ns, where, tmap, mirrored, seen_children, parents))
    finally:
        reader.close()
    if not samples:
        some = [short(c) for c in list(seen_children)[:12]]
        raise DataFormatError(
            f"{p}: no skeleton TF frames (child frames named <joint>_<user> such as head_1 for tracker "
            f"{tmap.name}); the bag's child frames are: {', '.join(some) or 'none'}"
        )
    if len(parents) > 1:
        raise DataFormatError(
            f"{p}: skeleton frames have several parents "
            f"({', '.join(short(x) for x in sorted(parents)[:5])}); deixis reads skeletons relative to one "
            "sensor frame"
        )
    return _group(samples, p, next(iter(parents)), up, frame_tolerance)


def _group(
    samples: list[tuple[float, str, Joint, tuple[float, float, float]]],
    path: Path,
    parent: str,
    up: ArrayLike | None,
    tolerance: float,
) -> SkeletonStream:
    """Group per-joint transforms into per-user frames (see the module docstring)."""
    samples.sort(key=lambda s: (s[1], s[0]))
    joints: dict[Joint, int] = {}
    for s in samples:
        joints.setdefault(s[2], len(joints))
    grouper = TFFrameGrouper(tolerance)
    frames: list[GroupedFrame] = []
    for t, user, joint, xyz in samples:
        closed = grouper.add(t, user, joint, xyz)
        if closed is not None:
            frames.append(closed)
    frames += grouper.flush()
    rows_t = [f[0] for f in frames]
    rows_person = [f[1] for f in frames]
    rows_pos = [f[2] for f in frames]
    order = list(joints)
    pos = np.full((len(rows_t), len(order), 3), np.nan)
    for r, frame in enumerate(rows_pos):
        for joint, xyz in frame.items():
            pos[r, joints[joint]] = xyz
    tracks, _ = tracks_from_rows(
        np.asarray(rows_t), rows_person, order, pos, np.ones(pos.shape[:2]), source=str(path), what="frame"
    )
    try:
        return SkeletonStream(
            tuple(tracks),
            frame=parent,
            up=np.asarray(up if up is not None else (0.0, 0.0, 1.0), dtype=np.float64),
            source=str(path),
        )
    except InputError as err:
        raise DataFormatError(f"{path}: {err}") from err


def write_tf_bag(
    stream: SkeletonStream,
    path: str | os.PathLike[str],
    *,
    version: Literal[1, 2] = 2,
    storage: Literal["sqlite3", "mcap"] = "sqlite3",
    topic: str = "/tf",
    names: Literal["openni", "deixis"] = "openni",
    mirrored: bool = True,
    per_joint: bool = True,
    joint_spacing: float = 1e-4,
) -> None:
    """Write ``stream`` as TF frames ``<joint>_<person>`` (parent: the stream's frame) into a new bag.

    ``names="openni"`` writes openni_tracker's 15 joints (other joints are left out), with NITE's
    mirrored sides when ``mirrored``; ``"deixis"`` writes every joint under its deixis name.
    ``per_joint`` sends one message per joint, ``joint_spacing`` seconds apart, as openni_tracker
    does. Person ids must be whole numbers (TF frame suffixes). ROS 2 bags are written as version 8
    (``storage`` sqlite3 or mcap) in the folder ``path``; ROS 1 bags to the file ``path``. The bag
    appears whole or not at all (:mod:`deixis.outputs`); ``path`` must not exist yet.
    """
    _rosbags()
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    p = Path(path)
    if p.exists():
        raise InputError(f"{p} exists already; rosbags writes new bags only")
    for person in stream.people:
        if not person.isdigit():
            raise InputError(f"person id {person!r} is not a whole number; TF frames are named <joint>_<id>")
    if version == 1:
        store = get_typestore(Stores.ROS1_NOETIC)
        store.register(get_types_from_msg(_TFMESSAGE_MSG, "tf2_msgs/msg/TFMessage"))
    elif version == 2:
        store = get_typestore(Stores.ROS2_HUMBLE)
    else:
        raise InputError(f"ROS bag version must be 1 or 2, got {version!r}")
    msgtype = "tf2_msgs/msg/TFMessage"
    types = store.types
    header_t, time_t = types["std_msgs/msg/Header"], types["builtin_interfaces/msg/Time"]
    tf_t, trans_t = types["geometry_msgs/msg/TransformStamped"], types["geometry_msgs/msg/Transform"]
    vec_t, quat_t, msg_t = (
        types["geometry_msgs/msg/Vector3"],
        types["geometry_msgs/msg/Quaternion"],
        types[msgtype],
    )

    def stamped(t: float, child: str, xyz: np.ndarray) -> Any:
        ns = round(t * 1e9)
        stamp = time_t(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        header = (
            header_t(seq=0, stamp=stamp, frame_id=stream.frame)
            if version == 1
            else header_t(stamp=stamp, frame_id=stream.frame)
        )
        return tf_t(
            header=header,
            child_frame_id=child,
            transform=trans_t(
                translation=vec_t(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
                rotation=quat_t(x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        )

    messages: list[tuple[float, list[Any]]] = []
    for track in stream.tracks:
        for i in range(len(track)):
            t0 = float(track.time[i])
            batch: list[Any] = []
            k = 0
            for c, joint in enumerate(track.joints):
                xyz = track.positions[i, c]
                if np.isnan(xyz[0]):
                    continue
                name = tf_joint_name(joint, names, mirrored)
                if name is None:
                    continue
                t_joint = t0 + (k * joint_spacing if per_joint else 0.0)
                k += 1
                tf = stamped(t_joint, f"{name}_{track.person}", xyz)
                if per_joint:
                    messages.append((t_joint, [tf]))
                else:
                    batch.append(tf)
            if batch:
                messages.append((t0, batch))
    messages.sort(key=lambda m: m[0])
    serialize = store.serialize_ros1 if version == 1 else store.serialize_cdr
    plugin = None
    if version == 2:
        from rosbags.rosbag2 import StoragePlugin

        plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}.get(storage)
        if plugin is None:
            raise InputError(f"ROS 2 storage must be sqlite3 or mcap, got {storage!r}")
    check_output(p, kind="file" if version == 1 else "folder", option="bag")
    p.parent.mkdir(parents=True, exist_ok=True)
    # rosbags writes into a scratch folder beside the target; deixis.outputs then makes the bag appear
    # whole (ROS 1: one file; ROS 2: a folder) or not at all.
    with tempfile.TemporaryDirectory(prefix=f".{p.name}.", suffix=".bag.tmp", dir=p.parent) as scratch:
        bag = Path(scratch) / p.name
        if version == 1:
            from rosbags.rosbag1 import Writer as Writer1

            with Writer1(bag) as writer1:
                conn1 = writer1.add_connection(topic, msgtype, typestore=store)
                for t, tfs in messages:
                    writer1.write(conn1, round(t * 1e9), serialize(msg_t(transforms=tfs), msgtype))
            with atomic_file(p, "wb") as out, bag.open("rb") as written:
                shutil.copyfileobj(written, out)
            return
        from rosbags.rosbag2 import Writer as Writer2

        assert plugin is not None  # checked above, before any work
        with Writer2(bag, version=8, storage_plugin=plugin) as writer2:
            conn2 = writer2.add_connection(topic, msgtype, typestore=store)
            for t, tfs in messages:
                writer2.write(conn2, round(t * 1e9), serialize(msg_t(transforms=tfs), msgtype))
        with staged_directory(p) as stage:
            for part in bag.iterdir():
                part.replace(stage / part.name)
