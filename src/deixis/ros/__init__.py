"""deixis on a ROS 2 graph, over Cyclone DDS and without a ROS 2 installation (beyond the paper).

:class:`~deixis.ros.node.PointingNode` subscribes to skeleton TF (``openni_tracker``'s
``<joint>_<user>`` frames), runs the paper's recogniser (Sec. 3.2) per person, resolves each pointing
gesture against the candidates (Sec. 5) and publishes the result as JSON on ``/deixis/resolution``,
honouring the paper's request window on ``/deixis/request``. :mod:`deixis.ros.messages` holds the
ROS 2 message types as IDL structs; :class:`~deixis.ros.node.TFPublisher` and
:func:`~deixis.ros.node.play_stream` replay a recording as live TF. ``docs/ROS.md`` has topics, types,
QoS, frames and the measured latency.

Needs the ``ros`` extra (``cyclonedds``). Names are imported on first use, so ``import deixis.ros``
works without it; using them raises :class:`~deixis.errors.MissingDependencyError`.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "JsonListener",
    "NodeConfig",
    "PointingNode",
    "StringWriter",
    "TFPublisher",
    "candidates_from_json",
    "play_stream",
    "ros_qos",
]


def __getattr__(name: str) -> Any:
    if name in __all__:
        return getattr(importlib.import_module("deixis.ros.node"), name)
    raise AttributeError(f"module 'deixis.ros' has no attribute {name!r}")
