"""deixis on a ROS 2 graph, over Cyclone DDS and without a ROS 2 installation (beyond the paper).

:class:`~deixis.ros.node.PointingNode` subscribes to skeleton TF (``openni_tracker``'s
``<joint>_<user>`` frames) and the robot's TF tree (``/tf``, ``/tf_static``), runs the paper's
recogniser (Sec. 3.2) per person, resolves each pointing gesture against the candidates (Sec. 5) in
the frame asked for, and publishes the result as JSON on ``/deixis/resolution``, as a typed
``deixis_msgs/PointingResult`` on ``/deixis/result``, the unique target as a ``PointStamped`` and RViz
markers; it honours the paper's request window on ``/deixis/request`` and shows in ``ros2 node list``.
The modules:

:mod:`deixis.ros.session`
    :class:`~deixis.ros.session.PointingSession`, the node's logic as a pure state machine (typed
    events in and out, the clock passed in, no DDS), and the checks of malformed input.
:mod:`deixis.ros.tftree`
    :class:`~deixis.ros.tftree.TFBuffer`, a TF tree with tf2's semantics in numpy.
:mod:`deixis.ros.node`
    :class:`~deixis.ros.node.PointingNode`, the thin DDS transport around a session.
:mod:`deixis.ros.results`
    A resolution as ``PointingResult``, ``PointStamped`` and a ``MarkerArray``.
:mod:`deixis.ros.params`
    ROS 2 parameters files (``--params-file``).
:mod:`deixis.ros.graph`
    :class:`~deixis.ros.graph.GraphObserver`: the graph as ``ros2 node list`` / ``info`` see it.
:mod:`deixis.ros.tools`
    :class:`~deixis.ros.tools.TFPublisher` and :func:`~deixis.ros.tools.play_stream` (a recording as
    live TF), :class:`~deixis.ros.tools.StaticTFPublisher`, :class:`~deixis.ros.tools.StringWriter`,
    :class:`~deixis.ros.tools.JsonListener`.
:mod:`deixis.ros.bag`
    :class:`~deixis.ros.bag.BagRecorder` (``deixis ros record``: topics into a rosbag2 bag with
    MCAP storage) and :class:`~deixis.ros.bag.RawListener` (samples as the bytes that arrived).
:mod:`deixis.ros.messages`, :mod:`deixis.ros.typehash`, :mod:`deixis.ros.dds`, :mod:`deixis.ros.cdr`
    The ROS 2 message types as IDL structs and their RIHS01 type hashes; QoS, participants, safe
    and raw takes; a fast ``TFMessage`` CDR reader and writer.

``docs/ROS.md`` has topics, types, QoS, frames, markers, discovery, parameters, the malformed-message
rules and the measured latency. The interface package ``deixis_msgs`` is ``ros/deixis_msgs/`` at the
repository root. Needs the ``ros`` extra (``cyclonedds``) for everything but the session, the TF tree
and the parameters. Names are imported on first use, so ``import deixis.ros`` works without it; using
them raises :class:`~deixis.errors.MissingDependencyError`.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "BagRecorder",
    "GraphObserver",
    "JsonListener",
    "NodeConfig",
    "PointingNode",
    "PointingSession",
    "RawListener",
    "SessionConfig",
    "StaticTFPublisher",
    "StringWriter",
    "TFBuffer",
    "TFPublisher",
    "TransformError",
    "candidates_from_json",
    "objects_json",
    "play_stream",
    "read_params_file",
    "ros_qos",
    "type_hash",
]

_HOMES = {
    "BagRecorder": "deixis.ros.bag",
    "GraphObserver": "deixis.ros.graph",
    "JsonListener": "deixis.ros.tools",
    "NodeConfig": "deixis.ros.node",
    "PointingNode": "deixis.ros.node",
    "PointingSession": "deixis.ros.session",
    "RawListener": "deixis.ros.bag",
    "SessionConfig": "deixis.ros.session",
    "StaticTFPublisher": "deixis.ros.tools",
    "StringWriter": "deixis.ros.tools",
    "TFBuffer": "deixis.ros.tftree",
    "TFPublisher": "deixis.ros.tools",
    "TransformError": "deixis.ros.tftree",
    "candidates_from_json": "deixis.ros.session",
    "objects_json": "deixis.ros.session",
    "play_stream": "deixis.ros.tools",
    "read_params_file": "deixis.ros.params",
    "ros_qos": "deixis.ros.dds",
    "type_hash": "deixis.ros.typehash",
}


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is not None:
        return getattr(importlib.import_module(home), name)
    raise AttributeError(f"module 'deixis.ros' has no attribute {name!r}")
