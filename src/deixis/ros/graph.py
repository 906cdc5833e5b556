"""The ROS 2 graph as ``ros2 node list`` and ``ros2 node info`` see it, from DDS alone (beyond the paper).

ROS 2's DDS layers (``rmw_dds_common``'s graph cache, which ``rmw_cyclonedds`` fills) learn the graph
from three sources, and so does :class:`GraphObserver`:

- DDS discovery of participants; a participant counts if its USER_DATA has ``enclave=...;``;
- DDS discovery of readers and writers (the ``DCPSSubscription`` and ``DCPSPublication`` built-in
  topics): topic ``rt/<name>`` is ROS 2 topic ``/<name>``, DDS type ``pkg::msg::dds_::Name_`` is
  ``pkg/msg/Name``, and the type hash is ``typehash=RIHS01_...;`` in the endpoint's USER_DATA;
- the ``ros_discovery_info`` topic (``rmw_dds_common/msg/ParticipantEntitiesInfo``, transient local):
  each participant's nodes, with the GIDs (16-byte DDS GUIDs) of each node's readers and writers.

A node's publishers and subscriptions are the endpoints whose GIDs its ``NodeEntitiesInfo`` lists.
``deixis ros nodes`` prints this, so a graph can be checked without a ROS 2 installation. Needs
``cyclonedds`` (the ``ros`` extra).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from deixis.ros.dds import dds, ns_from_seconds, participant, ros_qos, take_samples

__all__ = ["Endpoint", "GraphNode", "GraphObserver", "ros_topic_name", "ros_type_from_dds"]


def ros_topic_name(dds_name: str) -> str | None:
    """``rt/deixis/result`` -> ``/deixis/result``; None for a DDS topic that is not a ROS 2 topic."""
    return "/" + dds_name[3:] if dds_name.startswith("rt/") else None


def ros_type_from_dds(dds_type: str) -> str:
    """``std_msgs::msg::dds_::String_`` -> ``std_msgs/msg/String`` (other names are returned as they are)."""
    parts = dds_type.split("::")
    if len(parts) == 4 and parts[2] == "dds_" and parts[3].endswith("_"):
        return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"
    return dds_type


def _user_data(qos: Any) -> dict[str, str]:
    """``key=value;`` pairs of a QoS's USER_DATA (as ``rmw::impl::cpp::parse_key_value`` reads them)."""
    from cyclonedds.core import Policy

    data = b""
    try:
        data = bytes(qos[Policy.Userdata].data)
    except (KeyError, TypeError, AttributeError):
        return {}
    out = {}
    for item in data.decode("utf-8", errors="replace").split(";"):
        key, sep, value = item.partition("=")
        if sep and key:
            out[key] = value
    return out


@dataclass(frozen=True)
class Endpoint:
    """A reader or writer on a ROS 2 topic."""

    gid: bytes
    topic: str
    type: str
    type_hash: str | None


@dataclass
class GraphNode:
    """A node and the topics it publishes and subscribes to (``ros2 node info``)."""

    namespace: str
    name: str
    publishers: list[Endpoint] = field(default_factory=list)
    subscriptions: list[Endpoint] = field(default_factory=list)

    @property
    def full_name(self) -> str:
        """The fully qualified node name (``/robot1/deixis``; ``/deixis`` in the root namespace)."""
        return self.namespace.rstrip("/") + "/" + self.name


class GraphObserver:
    """Watches a domain's graph (module docstring).

    Use :meth:`nodes` after :meth:`update` has run a while; discovery takes some tens of milliseconds on one
    host.
    """

    def __init__(self, domain: int) -> None:
        from cyclonedds.builtin import (
            BuiltinDataReader,
            BuiltinTopicDcpsParticipant,
            BuiltinTopicDcpsPublication,
            BuiltinTopicDcpsSubscription,
        )

        from deixis.ros.messages import ParticipantEntitiesInfo
        from deixis.ros.node import DISCOVERY_TOPIC

        m = dds()
        self._participant = participant(domain)
        p = self._participant
        self._own = bytes(p.guid.bytes)
        self._participants_reader = BuiltinDataReader(p, BuiltinTopicDcpsParticipant)
        self._publications = BuiltinDataReader(p, BuiltinTopicDcpsPublication)
        self._subscriptions = BuiltinDataReader(p, BuiltinTopicDcpsSubscription)
        qos = ros_qos(100, transient_local=True)
        self._info_reader = m.sub.DataReader(
            p, m.topic.Topic(p, DISCOVERY_TOPIC, ParticipantEntitiesInfo, qos=qos), qos=qos
        )
        self.participants: dict[bytes, str] = {}  # participant GUID -> enclave
        self.endpoints: dict[
            bytes, tuple[bytes, Endpoint, bool]
        ] = {}  # gid -> (participant, endpoint, is_reader)
        self.infos: dict[bytes, Any] = {}  # participant GUID -> ParticipantEntitiesInfo
        self._waitset = m.core.WaitSet(p)
        mask = m.core.SampleState.Any | m.core.ViewState.Any | m.core.InstanceState.Any
        self._conditions = [
            m.core.ReadCondition(r, mask)
            for r in (self._participants_reader, self._publications, self._subscriptions, self._info_reader)
        ]
        for c in self._conditions:
            self._waitset.attach(c)

    def update(self, timeout: float = 0.0) -> None:
        """Take what discovery brought (waiting up to ``timeout`` s for something to arrive)."""
        if timeout > 0:
            self._waitset.wait(ns_from_seconds(timeout))
        for sample in self._participants_reader.take(N=256):
            info = getattr(sample, "sample_info", None)
            key = bytes(sample.key.bytes) if hasattr(sample, "key") else None
            if key is None or key == self._own:
                continue
            if info is not None and not info.valid_data:
                self.participants.pop(key, None)
                continue
            enclave = _user_data(sample.qos).get("enclave")
            if enclave is not None:
                self.participants[key] = enclave
        for reader, is_reader in ((self._publications, False), (self._subscriptions, True)):
            for sample in reader.take(N=1024):
                if not hasattr(sample, "topic_name"):
                    continue
                topic = ros_topic_name(str(sample.topic_name))
                if topic is None:
                    continue
                gid = bytes(sample.key.bytes)
                endpoint = Endpoint(
                    gid=gid,
                    topic=topic,
                    type=ros_type_from_dds(str(sample.type_name)),
                    type_hash=_user_data(sample.qos).get("typehash"),
                )
                self.endpoints[gid] = (bytes(sample.participant_key.bytes), endpoint, is_reader)
        for sample in take_samples(self._info_reader, 256):
            if hasattr(sample, "gid"):
                self.infos[bytes(sample.gid.data)] = sample

    def nodes(self) -> list[GraphNode]:
        """The nodes announced on ``ros_discovery_info`` by participants that count, sorted by name."""
        out = []
        for gid, info in self.infos.items():
            if gid not in self.participants:
                continue
            for n in info.node_entities_info_seq:
                node = GraphNode(str(n.node_namespace), str(n.node_name))
                for seq, dest in (
                    (n.reader_gid_seq, node.subscriptions),
                    (n.writer_gid_seq, node.publishers),
                ):
                    for g in seq:
                        found = self.endpoints.get(bytes(g.data))
                        if found is not None:
                            dest.append(found[1])
                node.publishers.sort(key=lambda e: e.topic)
                node.subscriptions.sort(key=lambda e: e.topic)
                out.append(node)
        return sorted(out, key=lambda node: node.full_name)

    def wait_for_node(self, name: str, timeout: float = 5.0) -> GraphNode | None:
        """Update until a node named ``name`` (``/deixis`` or ``deixis``) shows with its endpoints."""
        deadline = time.monotonic() + timeout
        while True:
            for node in self.nodes():
                if name in (node.full_name, node.name) and node.publishers:
                    return node
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            self.update(min(0.1, left))

    def close(self) -> None:
        """Leave the domain."""
        for c in self._conditions:
            self._waitset.detach(c)
        self._conditions = []
        self._waitset = None
        self._participant = None

    def __enter__(self) -> GraphObserver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
