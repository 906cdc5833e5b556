"""Recording a ROS 2 graph's topics as a rosbag2 bag with MCAP storage, as ``ros2 bag record -s mcap`` does.

``deixis ros record OUT`` is :class:`BagRecorder`: it subscribes to the node's outputs (or any topic
of :data:`TOPICS`) over DDS and writes each sample as it arrived, the CDR bytes untouched, into
``OUT/OUT.mcap``, with ``OUT/metadata.yaml`` (rosbag2's format, version 9) beside it. The MCAP file
has ROS 2's profile (``ros2``), one schema per message type with the type's full ``.msg``
definition (``ros2msg`` encoding: the type's own fields, then each type it uses after a line of
``=`` and ``MSG: pkg/Name``, rosbag2's layout), one channel per topic with its offered QoS, and each
message's log time is when the recorder took it (nanoseconds of the wall clock). ``metadata.yaml``
names the topics, types, RIHS01 type hashes, QoS profiles and message counts, which is what
``ros2 bag info`` prints and ``ros2 bag play`` reads. ``rosbags`` reads the bag back
(``AnyReader`` takes the message definitions from the file itself), so no ROS 2 installation is
needed for that; ``ros2 bag play`` of ``deixis_msgs`` topics needs the interface package built (see
``docs/ROS.md``), as for any custom type.

The definitions of the standard messages are rosbags' copies of ROS 2 Jazzy's (constants
included); those of ``deixis_msgs`` are written from the IDL structs of :mod:`deixis.ros.messages`
(:func:`message_definition`), and the tests check them against ``ros/deixis_msgs/msg/*.msg``. The
type hashes are :mod:`deixis.ros.typehash`'s, the ones the node announces.

:class:`RawListener` is the subscribing half alone: ``(topic, receive time, CDR)`` triples, for
tools that check what the node sends byte by byte.

Needs ``cyclonedds`` (the ``ros`` extra) and ``rosbags`` (a core dependency), imported when used.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import sys
import time
import typing
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from deixis.errors import InputError, OutputError
from deixis.ros.dds import (
    TF_DEPTH,
    TF_STATIC_DEPTH,
    TOPIC_DEPTH,
    dds,
    ns_from_seconds,
    participant,
    ros_qos,
    take_raw,
    wait_matched,
)

__all__ = [
    "OUTPUT_TOPICS",
    "TOPICS",
    "BagRecorder",
    "RawListener",
    "TopicSpec",
    "bag_names",
    "message_definition",
    "typestore",
]


@dataclass(frozen=True)
class TopicSpec:
    """A topic deixis knows: its ROS 2 type, history depth and durability (what the node offers)."""

    type_name: str
    depth: int = TOPIC_DEPTH
    transient_local: bool = False


#: Every topic :class:`BagRecorder` can record: the node's outputs and inputs (``docs/ROS.md``).
TOPICS: dict[str, TopicSpec] = {
    "/deixis/result": TopicSpec("deixis_msgs/msg/PointingResult"),
    "/deixis/target": TopicSpec("geometry_msgs/msg/PointStamped"),
    "/deixis/markers": TopicSpec("visualization_msgs/msg/MarkerArray"),
    "/deixis/resolution": TopicSpec("std_msgs/msg/String"),
    "/deixis/question": TopicSpec("std_msgs/msg/String"),
    "/tf": TopicSpec("tf2_msgs/msg/TFMessage", TF_DEPTH),
    "/tf_static": TopicSpec("tf2_msgs/msg/TFMessage", TF_STATIC_DEPTH, transient_local=True),
    "/deixis/request": TopicSpec("std_msgs/msg/String"),
    "/deixis/objects": TopicSpec("std_msgs/msg/String"),
    "/deixis/answer": TopicSpec("std_msgs/msg/String"),
}
#: What ``deixis ros record`` records by default: everything the node publishes.
OUTPUT_TOPICS = (
    "/deixis/result",
    "/deixis/target",
    "/deixis/markers",
    "/deixis/resolution",
    "/deixis/question",
)

# rosbag2 writes an infinite duration (deadline, lifespan, lease) as the largest rmw_time_t.
_INFINITE = (9_223_372_036, 854_775_807)
# The constants of deixis' own messages: (type, name) of each, values from the IDL struct.
_CONSTANTS: dict[str, tuple[tuple[str, str], ...]] = {
    "deixis_msgs/msg/PointingResult": (
        ("uint8", "DECISION_NONE"),
        ("uint8", "DECISION_UNIQUE"),
        ("uint8", "DECISION_AMBIGUOUS"),
    ),
}
_BASIC_NAMES = {
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "float32",
    "float64",
    "bool",
    "byte",
    "char",
}


def _check_topics(topics: Iterable[str]) -> tuple[str, ...]:
    names = tuple(dict.fromkeys(str(t) for t in topics))
    if not names:
        raise InputError("record at least one topic")
    unknown = [t for t in names if t not in TOPICS]
    if unknown:
        raise InputError(f"unknown topic {unknown[0]!r}; deixis records {', '.join(TOPICS)}")
    return names


def _field_text(annotation: Any) -> str:
    """The ``.msg`` type of one IDL struct field annotation (``float64``, ``geometry_msgs/Point[]``)."""
    from deixis.ros.typehash import FIELD_TYPE_IDS, field_type

    ftype = field_type(annotation)
    type_id, capacity = int(ftype["type_id"]), int(ftype["capacity"])
    base_id, suffix = type_id, ""
    if type_id > 144:
        base_id, suffix = type_id - 144, "[]"
    elif type_id > 96:
        base_id, suffix = type_id - 96, f"[<={capacity}]"
    elif type_id > 48:
        base_id, suffix = type_id - 48, f"[{capacity}]"
    names = {v: k for k, v in FIELD_TYPE_IDS.items()}
    base = names[base_id]
    if base == "nested":
        pkg, _, name = str(ftype["nested_type_name"]).split("/")
        base = f"{pkg}/{name}"
    elif base == "bounded_string":
        base = f"string<={int(ftype['string_capacity'])}"
    elif base not in _BASIC_NAMES and base != "string":
        raise InputError(f"no .msg type for field type {base!r}")
    return base + suffix


def message_definition(idl: type) -> str:
    """The ``.msg`` text of one of deixis' IDL structs: its constants, then its fields in order.

    For example ``string data`` for :class:`~deixis.ros.messages.String`. Comments and default
    values are not written (they do not change the type).
    """
    from deixis.ros.messages import ros_type_name

    name = ros_type_name(idl)
    lines = [f"{ctype} {const}={int(getattr(idl, const))}" for ctype, const in _CONSTANTS.get(name, ())]
    hints = typing.get_type_hints(idl, include_extras=True)
    lines += [f"{_field_text(hints[f.name])} {f.name}" for f in dataclasses.fields(idl)]
    return "\n".join(lines) + "\n"


@functools.cache
def typestore() -> Any:
    """The rosbags ROS 2 Jazzy type store with ``deixis_msgs`` added (from :func:`message_definition`)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from deixis.ros.messages import MESSAGE_TYPES

    store = get_typestore(Stores.ROS2_JAZZY)
    own = {}
    for name, idl in MESSAGE_TYPES.items():
        if name.startswith("deixis_msgs/"):
            own.update(get_types_from_msg(message_definition(idl), name))
    store.register(own)
    return store


def bag_names(name: str) -> Callable[[str], bool]:
    """The file names a bag folder named ``name`` holds (its ``metadata.yaml`` and ``name.mcap``)."""
    allowed = {"metadata.yaml", f"{name}.mcap"}
    return allowed.__contains__


class RawListener:
    """Subscribes to known topics (:data:`TOPICS`) and hands over each sample as the bytes that arrived.

    Parameters
    ----------
    domain : int
        DDS domain (``ROS_DOMAIN_ID``).
    topics : iterable of str
        ROS 2 topic names, keys of :data:`TOPICS` (default: the node's outputs).

    Each reader has the topic's QoS as the node offers it and the type's hash in its USER_DATA, as a
    ROS 2 subscription does. :meth:`receive` blocks in a WaitSet until something arrives.
    """

    def __init__(self, domain: int = 0, topics: Iterable[str] = OUTPUT_TOPICS) -> None:
        from deixis.ros.messages import MESSAGE_TYPES, dds_topic
        from deixis.ros.typehash import user_data

        m = dds()
        core = m.core
        self.topics = _check_topics(topics)
        self._participant = participant(domain)
        self._readers: list[tuple[str, Any]] = []
        for topic in self.topics:
            spec = TOPICS[topic]
            idl = MESSAGE_TYPES[spec.type_name]
            qos = ros_qos(spec.depth, transient_local=spec.transient_local)
            dds_t = m.topic.Topic(self._participant, dds_topic(topic), idl, qos=qos)
            rq = ros_qos(spec.depth, transient_local=spec.transient_local, user_data=user_data(idl))
            self._readers.append((topic, m.sub.DataReader(self._participant, dds_t, qos=rq)))
        self._waitset = core.WaitSet(self._participant)
        mask = core.SampleState.Any | core.ViewState.Any | core.InstanceState.Any
        self._conditions = [core.ReadCondition(r, mask) for _, r in self._readers]
        for c in self._conditions:
            self._waitset.attach(c)

    def wait_for_publishers(self, topic: str, timeout: float = 1.0) -> bool:
        """Block until ``topic`` has a matched writer (or ``timeout`` s); True if so."""
        readers = [r for name, r in self._readers if name == topic]
        if not readers:
            raise InputError(f"not listening to {topic!r}")
        r = readers[0]
        return wait_matched(
            r, lambda: int(r.get_subscription_matched_status().current_count), self._participant, timeout
        )

    def receive(self, timeout: float = 1.0) -> list[tuple[str, int, bytes]]:
        """Wait up to ``timeout`` s; returns every ``(topic, receive_ns, cdr)`` taken, in topic order.

        ``receive_ns`` is the wall clock (:func:`time.time_ns`) when the sample was taken.
        """
        out = self._take()
        if out or timeout <= 0:
            return out
        self._waitset.wait(ns_from_seconds(timeout))
        return self._take()

    def _take(self) -> list[tuple[str, int, bytes]]:
        out: list[tuple[str, int, bytes]] = []
        for topic, reader in self._readers:
            while True:
                got = take_raw(reader, 256)
                now = time.time_ns()
                out += [(topic, now, cdr) for cdr, _ in got]
                if len(got) < 256:
                    break
        return out

    def close(self) -> None:
        """Leave the domain."""
        for c in self._conditions:
            self._waitset.detach(c)
        self._conditions = []
        self._readers = []
        self._waitset = None
        self._participant = None

    def __enter__(self) -> RawListener:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _qos_profile(spec: TopicSpec) -> Any:
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    infinite = QosTime(*_INFINITE)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=spec.depth,
        reliability=QosReliability.RELIABLE,
        durability=QosDurability.TRANSIENT_LOCAL if spec.transient_local else QosDurability.VOLATILE,
        deadline=infinite,
        lifespan=infinite,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=infinite,
        avoid_ros_namespace_conventions=False,
    )


class BagRecorder:
    """Records topics of a DDS domain into a rosbag2 bag with MCAP storage (module docstring).

    Parameters
    ----------
    path : path
        The bag folder to write (``OUT``: ``OUT/metadata.yaml`` and ``OUT/OUT.mcap``). It appears
        whole when the recorder closes without an error; until then the bag grows in a hidden
        folder beside it (:func:`deixis.outputs.staged_directory`). An existing folder is replaced
        only if deixis wrote it and it holds nothing else.
    domain : int
        DDS domain (``ROS_DOMAIN_ID``).
    topics : iterable of str
        Keys of :data:`TOPICS` (default: the node's outputs, :data:`OUTPUT_TOPICS`).

    Use as a context manager: leaving the block normally writes the bag's index and
    ``metadata.yaml`` and moves it into place; leaving it with an exception removes it. To keep a
    recording stopped by Ctrl-C, catch the interruption inside the block (``deixis ros record``
    does).

    Attributes
    ----------
    counts : dict of str to int
        Messages written per topic.
    """

    def __init__(self, path: str | Path, domain: int = 0, topics: Iterable[str] = OUTPUT_TOPICS) -> None:
        from deixis.outputs import check_output

        self.path = check_output(Path(path), kind="folder", option="bag", names=bag_names(Path(path).name))
        if not self.path.name or self.path.name in (".", ".."):
            raise OutputError(f"bag {path}: give the bag folder a name")
        self.topics = _check_topics(topics)
        self.domain = domain
        self.counts: dict[str, int] = dict.fromkeys(self.topics, 0)
        self._listener: RawListener | None = None
        self._writer: Any = None
        self._connections: dict[str, Any] = {}
        self._stack = contextlib.ExitStack()
        self._staged: Path | None = None

    def __enter__(self) -> BagRecorder:
        from rosbags.rosbag2 import StoragePlugin, Writer

        from deixis.outputs import staged_directory
        from deixis.ros.messages import MESSAGE_TYPES
        from deixis.ros.typehash import type_hash

        try:
            self._staged = self._stack.enter_context(
                staged_directory(self.path, names=bag_names(self.path.name))
            )
            self._listener = self._stack.enter_context(RawListener(self.domain, self.topics))
            self._writer = Writer(self._staged / self.path.name, version=9, storage_plugin=StoragePlugin.MCAP)
            # A map, never null: rosbag2's reader expects one under custom_data.
            self._writer.set_custom_data("recorded_by", "deixis ros record")
            self._writer.open()
            store = typestore()
            for topic in self.topics:
                spec = TOPICS[topic]
                msgdef, _ = store.generate_msgdef(spec.type_name, ros_version=2)
                self._connections[topic] = self._writer.add_connection(
                    topic,
                    spec.type_name,
                    msgdef=msgdef,
                    rihs01=type_hash(MESSAGE_TYPES[spec.type_name]),
                    offered_qos_profiles=[_qos_profile(spec)],
                )
        except OSError as err:
            self._abort()
            self._stack.__exit__(*sys.exc_info())
            raise OutputError(f"{self.path}: cannot start the bag: {err}") from err
        except BaseException:
            self._abort()
            self._stack.__exit__(*sys.exc_info())
            raise
        return self

    def wait_for_publishers(self, topic: str = OUTPUT_TOPICS[0], timeout: float = 1.0) -> bool:
        """Block until ``topic`` has a matched writer (or ``timeout`` s); True if so."""
        return self._open().wait_for_publishers(topic, timeout)

    def spin_once(self, timeout: float = 0.1) -> int:
        """Wait up to ``timeout`` s for messages and write them; returns how many were written."""
        listener = self._open()
        got = listener.receive(timeout)
        try:
            for topic, stamp_ns, cdr in got:
                self._writer.write(self._connections[topic], stamp_ns, cdr)
                self.counts[topic] += 1
        except OSError as err:
            raise OutputError(f"{self.path}: cannot write the bag: {err}") from err
        return len(got)

    def _open(self) -> RawListener:
        if self._listener is None or self._writer is None:
            raise InputError("the recorder is not open: use it in a with block")
        return self._listener

    def _abort(self) -> None:
        if self._writer is not None:
            with contextlib.suppress(Exception):  # the bag is being thrown away anyway
                self._writer.abort()
            self._writer = None

    def __exit__(self, exc_type: Any, exc: BaseException | None, tb: Any) -> None:
        if exc is not None:
            self._abort()
            self._stack.__exit__(exc_type, exc, tb)
            return
        try:
            self._writer.close()
            self._writer = None
            assert self._staged is not None
            inner = self._staged / self.path.name
            for item in inner.iterdir():  # the bag's files, up into the staged folder itself
                item.replace(self._staged / item.name)
            inner.rmdir()
        except OSError as err:
            self._abort()
            self._stack.__exit__(*sys.exc_info())
            raise OutputError(f"{self.path}: cannot finish the bag: {err}") from err
        except BaseException:
            self._abort()
            self._stack.__exit__(*sys.exc_info())
            raise
        self._stack.__exit__(None, None, None)
