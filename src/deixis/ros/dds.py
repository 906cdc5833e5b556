"""The Cyclone DDS plumbing shared by the node and the tools: QoS, participants, matching, safe takes.

Everything here imports ``cyclonedds`` (the ``ros`` extra) when called, never at import time, and
raises :class:`~deixis.errors.MissingDependencyError` without it.

:func:`take_samples` is how every reader of deixis takes data: one sample at a time, so that a sample
whose bytes do not deserialise (invalid UTF-8 in a string, truncated CDR from a foreign writer) is
reported as an :class:`Undecodable` on its own and costs nothing else; cyclonedds' ``take(N=k)``
raises on the first bad sample and loses the batch with it. :func:`take_raw` takes samples as the
bytes that arrived (CDR with its 4-byte encapsulation header), without deserialising them: what a
recorder stores, and how the node empties its TF readers quickly (it decodes them later);
:func:`write_raw` is the other way round.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from deixis.errors import DeixisError, InputError, MissingDependencyError

__all__ = [
    "TF_DEPTH",
    "TF_STATIC_DEPTH",
    "TOPIC_DEPTH",
    "Undecodable",
    "check_domain",
    "dds",
    "ns_from_seconds",
    "participant",
    "ros_qos",
    "take_raw",
    "take_samples",
    "wait_matched",
    "write_raw",
]

#: History depth of ``/tf`` (tf2's dynamic listener and broadcaster QoS).
TF_DEPTH = 100
#: History depth of every other topic (ROS 2's default QoS profile).
TOPIC_DEPTH = 10
#: History depth of a ``/tf_static`` reader (tf2's StaticListenerQoS; its writers keep 1).
TF_STATIC_DEPTH = 100

# What cyclonedds' Python deserialiser raises on bytes that are not a valid sample of the type:
# UnicodeDecodeError (a ValueError) for a string that is not UTF-8, struct.error and IndexError for
# truncated or inconsistent CDR. Transport failures (DDSException) are not among them.
_UNDECODABLE = (ValueError, struct.error, IndexError, OverflowError)


@dataclass(frozen=True, slots=True)
class Undecodable:
    """A sample that arrived but could not be deserialised; ``detail`` is the decoder's message."""

    detail: str


def dds() -> Any:
    """The cyclonedds package with the submodules deixis uses, or a :class:`MissingDependencyError`."""
    try:
        import cyclonedds.core
        import cyclonedds.domain
        import cyclonedds.pub
        import cyclonedds.sub
        import cyclonedds.topic
        import cyclonedds.util
    except ImportError as err:
        raise MissingDependencyError(
            "deixis.ros needs Cyclone DDS: pip install 'deixis[ros]' (the cyclonedds package)"
        ) from err
    import cyclonedds

    return cyclonedds


def ros_qos(
    depth: int = TOPIC_DEPTH,
    *,
    transient_local: bool = False,
    user_data: bytes | None = None,
    best_effort: bool = False,
) -> Any:
    """ROS 2's default QoS with history ``depth``: reliable, volatile, keep-last, plain CDR.

    ``transient_local``: late readers get the last ``depth`` samples (``/tf_static``,
    ``ros_discovery_info``). ``best_effort``: ROS 2's sensor data QoS (a best-effort reader matches
    reliable and best-effort writers alike; camera drivers publish either).
    ``user_data``: the endpoint's USER_DATA (``typehash=RIHS01_...;``, see
    :func:`deixis.ros.typehash.user_data`).
    """
    m = dds()
    policy = m.core.Policy
    policies = [
        policy.Reliability.BestEffort
        if best_effort
        else policy.Reliability.Reliable(m.util.duration(milliseconds=100)),
        policy.Durability.TransientLocal if transient_local else policy.Durability.Volatile,
        policy.History.KeepLast(depth),
        policy.DataRepresentation(use_cdrv0_representation=True),
    ]
    if user_data is not None:
        policies.append(policy.Userdata(bytes(user_data)))
    return m.core.Qos(*policies)


def check_domain(domain: int) -> int:
    """``domain`` as an int, or an :class:`InputError` unless it is a whole number in 0..232."""
    if isinstance(domain, bool) or not isinstance(domain, int | np.integer) or not 0 <= int(domain) <= 232:
        raise InputError(f"DDS domain id must be a whole number in 0..232 (ROS_DOMAIN_ID), got {domain!r}")
    return int(domain)


def participant(domain: int, *, enclave: str | None = None) -> Any:
    """A DomainParticipant on ``domain``; a :class:`DeixisError` when Cyclone DDS cannot start one.

    ``enclave``: announce the participant as ROS 2's Cyclone DDS layer does (USER_DATA
    ``enclave=/;``), which ``ros2 node list`` needs to count its nodes.
    """
    m = dds()
    qos = None if enclave is None else m.core.Qos(m.core.Policy.Userdata(f"enclave={enclave};".encode()))
    try:
        return m.domain.DomainParticipant(check_domain(domain), qos=qos)
    except m.core.DDSException as err:
        raise DeixisError(f"cannot join DDS domain {domain}: {err}") from err


def ns_from_seconds(seconds: float) -> int:
    """A DDS timeout in integer nanoseconds (negative times are 0)."""
    return max(0, round(seconds * 1e9))


def wait_matched(entity: Any, count: Callable[[], int], participant: Any, timeout: float) -> bool:
    """Block (in a WaitSet on the entity's matched status) until ``count() > 0`` or ``timeout``."""
    m = dds()
    if count() > 0:
        return True
    status = m.core.DDSStatus
    is_writer = isinstance(entity, m.pub.DataWriter)
    entity.set_status_mask(status.PublicationMatched if is_writer else status.SubscriptionMatched)
    waitset = m.core.WaitSet(participant)
    waitset.attach(entity)
    deadline = time.monotonic() + max(0.0, timeout)
    try:
        while count() == 0:
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            waitset.wait(ns_from_seconds(min(left, 0.1)))
            entity.take_status()
        return True
    finally:
        waitset.detach(entity)


def take_samples(reader: Any, n: int) -> list[Any]:
    """Take up to ``n`` samples from ``reader``, one at a time.

    Valid samples, and an :class:`Undecodable` for each sample whose bytes do not deserialise. Instance-state
    notices (disposed, no writers: samples without data) are left out.
    """
    out: list[Any] = []
    for _ in range(n):
        try:
            got = reader.take(N=1)
        except _UNDECODABLE as err:  # the sample is taken (gone from the queue) even so
            out.append(Undecodable(f"{type(err).__name__}: {err}"))
            continue
        if not got:
            break
        sample = got[0]
        info = getattr(sample, "sample_info", None)
        if info is not None and info.valid_data:
            out.append(sample)
    return out


def take_raw(reader: Any, n: int) -> list[tuple[bytes, int]]:
    """Take up to ``n`` samples from ``reader`` as they arrived: ``(cdr, source_timestamp_ns)`` pairs.

    ``cdr`` is the serialised sample with its encapsulation header, as the writer sent it (Cyclone
    DDS pads it with zeros to a multiple of 4 bytes). Nothing is deserialised, so this costs
    microseconds per sample whatever the type. Instance-state notices (samples without data) are
    left out.
    """
    m = dds()
    # cyclonedds' own take() is this call followed by deserialising each sample in Python.
    from cyclonedds._clayer import ddspy_take

    mask = m.core.SampleState.Any | m.core.ViewState.Any | m.core.InstanceState.Any
    got = ddspy_take(reader._ref, mask, int(n))
    if isinstance(got, int):  # a DDS return code
        raise DeixisError(f"cannot take samples from a DDS reader: {m.core.DDSException(got, 'take')}")
    return [(bytes(data), int(info.source_timestamp)) for data, info in got if info.valid_data]


def write_raw(writer: Any, cdr: bytes) -> None:
    """Write one serialised sample (encapsulation header first) as ``writer.write`` would write it.

    Padded with zeros to a multiple of 4 bytes, as cyclonedds' own ``write`` does; the bytes must
    be a valid sample of the writer's type (:mod:`deixis.ros.cdr` makes ``TFMessage`` ones).
    """
    m = dds()
    from cyclonedds._clayer import ddspy_write

    data = bytes(cdr)
    data += b"\x00" * (-len(data) % 4)
    ret = ddspy_write(writer._ref, data)
    if ret < 0:
        raise DeixisError(f"cannot write a sample to DDS: {m.core.DDSException(ret, 'write')}")
