"""deixis on a ROS 2 graph, over Cyclone DDS and without a ROS 2 installation (beyond the paper).

:class:`~deixis.ros.node.PointingNode` subscribes to skeleton TF (``openni_tracker``'s
``<joint>_<user>`` frames), runs the paper's recogniser (Sec. 3.2) per person, resolves each pointing
gesture against the candidates (Sec. 5) and publishes the result as JSON on ``/deixis/resolution``,
honouring the paper's request window on ``/deixis/request``. The modules:

:mod:`deixis.ros.session`
    :class:`~deixis.ros.session.PointingSession`, the node's logic as a pure state machine (typed
    events in and out, the clock passed in, no DDS), and the checks of malformed input.
:mod:`deixis.ros.node`
    :class:`~deixis.ros.node.PointingNode`, the thin DDS transport around a session.
:mod:`deixis.ros.tools`
    :class:`~deixis.ros.tools.TFPublisher` and :func:`~deixis.ros.tools.play_stream` (a recording as
    live TF), :class:`~deixis.ros.tools.StringWriter`, :class:`~deixis.ros.tools.JsonListener`.
:mod:`deixis.ros.messages`, :mod:`deixis.ros.dds`
    The ROS 2 message types as IDL structs; QoS, participants and safe takes.

``docs/ROS.md`` has topics, types, QoS, frames, the malformed-message rules and the measured latency.
Needs the ``ros`` extra (``cyclonedds``) for everything but the session. Names are imported on first
use, so ``import deixis.ros`` works without it; using them raises
:class:`~deixis.errors.MissingDependencyError`.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "JsonListener",
    "NodeConfig",
    "PointingNode",
    "PointingSession",
    "SessionConfig",
    "StringWriter",
    "TFPublisher",
    "candidates_from_json",
    "play_stream",
    "ros_qos",
]

_HOMES = {
    "JsonListener": "deixis.ros.tools",
    "NodeConfig": "deixis.ros.node",
    "PointingNode": "deixis.ros.node",
    "PointingSession": "deixis.ros.session",
    "SessionConfig": "deixis.ros.session",
    "StringWriter": "deixis.ros.tools",
    "TFPublisher": "deixis.ros.tools",
    "candidates_from_json": "deixis.ros.session",
    "play_stream": "deixis.ros.tools",
    "ros_qos": "deixis.ros.dds",
}


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is not None:
        return getattr(importlib.import_module(home), name)
    raise AttributeError(f"module 'deixis.ros' has no attribute {name!r}")
