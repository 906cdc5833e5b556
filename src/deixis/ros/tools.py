"""Replay and command-line helpers around the node: a recording as live TF, String topics in and out.

:class:`TFPublisher` and :func:`play_stream` publish skeleton frames as ``openni_tracker`` does (one
TF child frame ``<joint>_<person>`` per joint), so a node can be tested without a robot;
:class:`StringWriter` sends requests, objects and answers; :class:`JsonListener` receives the
resolutions; :class:`CameraPublisher` and :func:`play_rgbd` publish RGB-D frames as a ROS 2 camera
driver does (colour, aligned depth and the colour camera's info). ``deixis ros play / play-rgbd /
request / echo`` are these, and the tests and the benchmark use them.
Everything needs ``cyclonedds`` (the ``ros`` extra), imported when used.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from deixis.errors import DataFormatError, InputError
from deixis.parsing import loads_json
from deixis.ros.cdr import encode_tf_message
from deixis.ros.dds import (
    TF_DEPTH,
    TOPIC_DEPTH,
    Undecodable,
    dds,
    ns_from_seconds,
    participant,
    ros_qos,
    take_samples,
    wait_matched,
    write_raw,
)
from deixis.ros.session import TFSample
from deixis.skeleton.joints import Joint, parse_joint
from deixis.skeleton.pose import Pose
from deixis.skeleton.readers.rosbag import tf_joint_name
from deixis.skeleton.stream import SkeletonStream

__all__ = [
    "CameraPublisher",
    "JsonListener",
    "StaticTFPublisher",
    "StringWriter",
    "TFPublisher",
    "play_rgbd",
    "play_stream",
]

#: Nesting limit of what :class:`JsonListener` parses (deeper text is handed on as text).
_LISTEN_DEPTH = 64


class TFPublisher:
    """Publishes skeleton frames as TF, named as ``openni_tracker`` names them (``<joint>_<person>``).

    Parameters
    ----------
    domain : int
        DDS domain (``ROS_DOMAIN_ID``).
    topic : str
        ROS 2 topic (default ``/tf``).
    names : "openni" or "deixis"
        ``openni``: openni_tracker's 15 joints with NITE's mirrored sides when ``mirrored``;
        ``deixis``: every joint under its deixis name (read it with ``tracker="deixis"``).
    """

    def __init__(
        self,
        domain: int = 0,
        topic: str = "/tf",
        *,
        names: Literal["openni", "deixis"] = "openni",
        mirrored: bool = True,
    ) -> None:
        from deixis.ros.messages import TFMessage, dds_topic

        if names not in ("openni", "deixis"):
            raise InputError(f"names must be 'openni' or 'deixis', got {names!r}")
        m = dds()
        self.names: Literal["openni", "deixis"] = names
        self.mirrored = mirrored
        self._participant = participant(domain)
        qos = ros_qos(TF_DEPTH)
        topic_obj = m.topic.Topic(self._participant, dds_topic(topic), TFMessage, qos=qos)
        self._writer = m.pub.DataWriter(self._participant, topic_obj, qos=qos)

    def wait_for_subscribers(self, timeout: float = 1.0) -> bool:
        """Block until a TF reader matched (or ``timeout`` s); True if so."""
        w = self._writer
        return wait_matched(
            w, lambda: int(w.get_publication_matched_status().current_count), self._participant, timeout
        )

    def transforms(
        self,
        time_s: float,
        people: Mapping[str, Pose | Mapping[Joint | str, ArrayLike]],
        frame: str,
        *,
        per_joint: bool = False,
        joint_spacing: float = 1e-4,
    ) -> list[list[TFSample]]:
        """The transforms of one frame, grouped into messages (see :meth:`messages`)."""
        out: list[list[TFSample]] = []
        batch: list[TFSample] = []
        for person, pose in people.items():
            if not str(person).isdigit():
                raise InputError(
                    f"person id {person!r} is not a whole number; TF frames are named <joint>_<id>"
                )
            joints = pose.joints if isinstance(pose, Pose) else pose
            k = 0
            for key, xyz in joints.items():
                joint = key if isinstance(key, Joint) else parse_joint(str(key))
                p = np.asarray(xyz, dtype=np.float64)
                if p.shape != (3,) or not np.all(np.isfinite(p)):
                    continue
                name = tf_joint_name(joint, self.names, self.mirrored)
                if name is None:
                    continue
                t = time_s + (k * joint_spacing if per_joint else 0.0)
                k += 1
                ns = round(t * 1e9)
                if ns < 0:
                    raise InputError(f"ROS 2 time must not be negative, got {t!r} s")
                tf = TFSample(
                    frame,
                    f"{name}_{person}",
                    ns // 1_000_000_000,
                    ns % 1_000_000_000,
                    (float(p[0]), float(p[1]), float(p[2])),
                )
                if per_joint:
                    out.append([tf])
                else:
                    batch.append(tf)
        if batch:
            out.append(batch)
        return out

    def messages(
        self,
        time_s: float,
        people: Mapping[str, Pose | Mapping[Joint | str, ArrayLike]],
        frame: str,
        *,
        per_joint: bool = False,
        joint_spacing: float = 1e-4,
    ) -> list[Any]:
        """The TFMessages of one frame (:class:`~deixis.ros.messages.TFMessage`).

        One per joint (``per_joint``, stamps ``joint_spacing`` apart, as openni_tracker sends them) or one
        with every transform.
        """
        from deixis.ros.messages import (
            Header,
            Quaternion,
            TFMessage,
            Time,
            Transform,
            TransformStamped,
            Vector3,
        )

        return [
            TFMessage(
                transforms=[
                    TransformStamped(
                        header=Header(stamp=Time(tf.sec, tf.nanosec), frame_id=tf.parent),
                        child_frame_id=tf.child,
                        transform=Transform(Vector3(*tf.translation), Quaternion(*tf.rotation)),
                    )
                    for tf in group
                ]
            )
            for group in self.transforms(
                time_s, people, frame, per_joint=per_joint, joint_spacing=joint_spacing
            )
        ]

    def publish(
        self,
        time_s: float,
        people: Mapping[str, Pose | Mapping[Joint | str, ArrayLike]],
        frame: str,
        *,
        per_joint: bool = False,
        joint_spacing: float = 1e-4,
    ) -> int:
        """Publish one frame (see :meth:`messages`); returns the number of messages written.

        The messages are encoded by :func:`deixis.ros.cdr.encode_tf_message` (the same bytes as
        :meth:`messages` serialised, several times faster).
        """
        groups = self.transforms(time_s, people, frame, per_joint=per_joint, joint_spacing=joint_spacing)
        for group in groups:
            write_raw(self._writer, encode_tf_message(group))
        return len(groups)

    def close(self) -> None:
        """Leave the domain."""
        self._writer = None
        self._participant = None

    def __enter__(self) -> TFPublisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class StaticTFPublisher:
    """Publishes fixed transforms on ``/tf_static`` as tf2's static broadcaster does.

    Every transform sent so far in one ``TFMessage`` (a child's newest replaces its older one), transient
    local, so a node that starts later still gets them while this publisher lives.

    ``deixis ros static-tf`` is this (``ros2 run tf2_ros static_transform_publisher`` without ROS 2).
    """

    def __init__(self, domain: int = 0, topic: str = "/tf_static") -> None:
        from deixis.ros.messages import TFMessage, dds_topic
        from deixis.ros.typehash import user_data

        m = dds()
        self._participant = participant(domain, enclave="/")
        qos = ros_qos(1, transient_local=True, user_data=user_data(TFMessage))
        topic_obj = m.topic.Topic(
            self._participant, dds_topic(topic), TFMessage, qos=ros_qos(1, transient_local=True)
        )
        self._writer = m.pub.DataWriter(self._participant, topic_obj, qos=qos)
        self._transforms: dict[str, Any] = {}

    def publish(
        self,
        parent: str,
        child: str,
        translation: ArrayLike = (0.0, 0.0, 0.0),
        rotation: ArrayLike = (0.0, 0.0, 0.0, 1.0),
        *,
        stamp_ns: int = 0,
    ) -> None:
        """Add (or replace) the transform placing ``child`` in ``parent`` and send them all."""
        from deixis.ros.messages import (
            Header,
            Quaternion,
            TFMessage,
            Transform,
            TransformStamped,
            Vector3,
            time_from_ns,
        )

        t = np.asarray(translation, dtype=np.float64)
        q = np.asarray(rotation, dtype=np.float64)
        if t.shape != (3,) or q.shape != (4,) or not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
            raise InputError(f"expected a finite translation (3) and quaternion (4), got {t!r}, {q!r}")
        if not np.linalg.norm(q) > 0 or not parent.strip("/") or not child.strip("/") or parent == child:
            raise InputError(
                f"a static transform needs two frames and a non-zero quaternion: {parent!r} -> {child!r}"
            )
        q = q / np.linalg.norm(q)
        self._transforms[child] = TransformStamped(
            header=Header(stamp=time_from_ns(stamp_ns), frame_id=parent),
            child_frame_id=child,
            transform=Transform(Vector3(*(float(v) for v in t)), Quaternion(*(float(v) for v in q))),
        )
        self._writer.write(TFMessage(transforms=list(self._transforms.values())))

    def wait_for_subscribers(self, timeout: float = 1.0) -> bool:
        """Block until a ``/tf_static`` reader matched (or ``timeout`` s); True if so."""
        w = self._writer
        return wait_matched(
            w, lambda: int(w.get_publication_matched_status().current_count), self._participant, timeout
        )

    def close(self) -> None:
        """Leave the domain (late readers no longer get the transforms)."""
        self._writer = None
        self._participant = None

    def __enter__(self) -> StaticTFPublisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def play_stream(
    stream: SkeletonStream,
    publisher: TFPublisher,
    *,
    speed: float = 1.0,
    restamp: bool = True,
    per_joint: bool = False,
    stop: threading.Event | None = None,
    on_frame: Callable[[float, int], None] | None = None,
) -> int:
    """Publish ``stream`` as TF at its original rate (times ``speed``); returns the messages sent.

    ``restamp`` shifts the stamps so that the first frame is stamped now (a live sensor's clock);
    otherwise the recording's stamps are kept. Person ids that are not whole numbers become 1, 2...
    in track order. ``stop`` ends the replay early; ``on_frame(stamp, messages)`` is called after
    each frame is sent. Sleeps between frames (``Event.wait``), never spins.
    """
    if not (np.isfinite(speed) and speed > 0):
        raise InputError(f"speed must be a positive number, got {speed!r}")
    if not stream.n_samples:
        raise InputError(f"{stream.source}: the recording has no skeleton frames")
    if not restamp and not stream.start > 0:
        raise InputError(
            f"{stream.source}: the recording's stamps start at {stream.start!r} s; ROS reads a zero stamp "
            f"as 'no stamp' and has no negative times: restamp it (the default)"
        )
    ids = {p: p if p.isdigit() else str(i + 1) for i, p in enumerate(stream.people)}
    if len(set(ids.values())) != len(ids):
        ids = {p: str(i + 1) for i, p in enumerate(stream.people)}
    event = stop if stop is not None else threading.Event()
    t_first = stream.start
    offset = (time.time() - t_first) if restamp else 0.0
    wall0 = time.monotonic()
    sent = 0
    for frame in stream.frames():
        due = wall0 + (frame.time - t_first) / speed
        delay = due - time.monotonic()
        if delay > 0 and event.wait(delay):
            break
        if event.is_set():
            break
        stamp = frame.time + offset
        n = publisher.publish(
            stamp, {ids[p]: pose for p, pose in frame.people.items()}, stream.frame, per_joint=per_joint
        )
        sent += n
        if on_frame is not None:
            on_frame(stamp, n)
    return sent


class CameraPublisher:
    """Publishes RGB-D frames as a ROS 2 camera driver does (RealSense's topic names by default).

    ``sensor_msgs/msg/Image`` colour (``rgb8``) and aligned depth (``16UC1`` millimetres for uint16
    depth, ``32FC1`` metres for float), and ``sensor_msgs/msg/CameraInfo``, every one stamped alike
    and in ``frame_id`` (an optical frame), reliable keep-last 5 (readers of either reliability
    match). The bytes are written by :mod:`deixis.ros.camera`'s encoders.
    """

    def __init__(
        self,
        domain: int = 0,
        *,
        color_topic: str = "/camera/color/image_raw",
        depth_topic: str = "/camera/aligned_depth_to_color/image_raw",
        info_topic: str = "/camera/color/camera_info",
        frame_id: str = "camera_color_optical_frame",
        cloud_topic: str | None = None,
    ) -> None:
        from deixis.ros.messages import CameraInfo, Image, PointCloud2, dds_topic
        from deixis.ros.typehash import user_data

        if not frame_id.strip("/"):
            raise InputError("a camera frame_id is needed (e.g. camera_color_optical_frame)")
        m = dds()
        self.frame_id = frame_id
        self._participant = participant(domain, enclave="/")
        self._writers: dict[str, Any] = {}
        roles: tuple[tuple[str, str, Any], ...] = (
            ("color", color_topic, Image),
            ("depth", depth_topic, Image),
            ("info", info_topic, CameraInfo),
        )
        if cloud_topic is not None:
            roles = (("cloud", cloud_topic, PointCloud2),)
        self.cloud = cloud_topic is not None
        for role, topic, idl in roles:
            qos = ros_qos(5, user_data=user_data(idl))
            t = m.topic.Topic(self._participant, dds_topic(topic), idl, qos=ros_qos(5))
            self._writers[role] = m.pub.DataWriter(self._participant, t, qos=qos)

    def wait_for_subscribers(self, timeout: float = 1.0) -> bool:
        """Block until a reader of the colour (or cloud) topic matched (or ``timeout`` s); True if so."""
        w = self._writers["cloud" if self.cloud else "color"]
        return wait_matched(
            w, lambda: int(w.get_publication_matched_status().current_count), self._participant, timeout
        )

    def publish(self, stamp_ns: int, color: Any, depth: Any, intrinsics: Any) -> None:
        """Publish one frame: camera info, colour, then depth, all stamped ``stamp_ns``.

        With a ``cloud_topic``: one organised ``PointCloud2`` instead, the depth's points (NaN where
        there is no depth) with the colour packed in ``rgb``.
        """
        from deixis.ros.camera import encode_camera_info, encode_image, encode_point_cloud

        if self.cloud:
            z = np.asarray(depth, dtype=np.float64)
            if np.asarray(depth).dtype == np.uint16:
                z = z / 1000.0
            z = np.where(z > 0, z, np.nan)
            v, u = np.indices(z.shape, dtype=np.float64)
            k = intrinsics
            xyz = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=2)
            write_raw(
                self._writers["cloud"], encode_point_cloud(stamp_ns, self.frame_id, xyz, np.asarray(color))
            )
            return

        depth_arr = np.asarray(depth)
        encoding = "16UC1" if depth_arr.dtype == np.uint16 else "32FC1"
        if encoding == "32FC1":
            depth_arr = depth_arr.astype(np.float32)
        write_raw(self._writers["info"], encode_camera_info(stamp_ns, self.frame_id, intrinsics))
        write_raw(self._writers["color"], encode_image(stamp_ns, self.frame_id, "rgb8", np.asarray(color)))
        write_raw(self._writers["depth"], encode_image(stamp_ns, self.frame_id, encoding, depth_arr))

    def write(self, role: Literal["color", "depth", "info", "cloud"], cdr: bytes) -> None:
        """Write one serialised sample on ``role``'s topic as it is (recorded bytes, a foreign driver's)."""
        if role not in self._writers:
            raise InputError(f"role must be one of {', '.join(self._writers)}, got {role!r}")
        write_raw(self._writers[role], cdr)

    def publish_info(self, stamp_ns: int, intrinsics: Any) -> None:
        """Publish the camera info alone."""
        from deixis.ros.camera import encode_camera_info

        write_raw(self._writers["info"], encode_camera_info(stamp_ns, self.frame_id, intrinsics))

    def close(self) -> None:
        """Leave the domain."""
        self._writers = {}
        self._participant = None

    def __enter__(self) -> CameraPublisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def play_rgbd(
    source: Any,
    publisher: CameraPublisher,
    *,
    speed: float = 1.0,
    start_ns: int | None = None,
    on_frame: Callable[[int, Any], None] | None = None,
    stop: threading.Event | None = None,
    lead: float = 0.0,
) -> int:
    """Publish an :class:`~deixis.rgbd.sources.RGBDSource`'s frames at their times; returns how many.

    Frame ``i`` is stamped ``start_ns`` (default: now) plus its time since the first frame, and sent
    when the wall clock is that far (divided by ``speed``) past the start: ``speed`` changes only the
    pacing, the stamps keep their spacing. ``on_frame(stamp_ns, frame)`` is called after each frame
    went out; ``stop`` ends the replay early. ``lead`` (s): publish the camera info that long before
    the first frame (stamped a ``lead`` earlier), so that a node can prepare for the camera's size.
    """
    if not (np.isfinite(speed) and speed > 0):
        raise InputError(f"speed must be positive, got {speed}")
    if not (np.isfinite(lead) and lead >= 0):
        raise InputError(f"lead must be a number of seconds >= 0, got {lead}")
    if lead > 0 and not publisher.cloud:
        publisher.publish_info(time.time_ns(), source.intrinsics)
        time.sleep(lead)
    start = time.time_ns() if start_ns is None else int(start_ns)
    wall0 = time.monotonic()
    t_first: float | None = None
    n = 0
    for frame in source.frames:
        if stop is not None and stop.is_set():
            break
        if t_first is None:
            t_first = frame.time
        offset = frame.time - t_first
        delay = wall0 + offset / speed - time.monotonic()
        if delay > 0:
            if stop is not None:
                if stop.wait(delay):
                    break
            else:
                time.sleep(delay)
        stamp = start + round(offset * 1e9)
        publisher.publish(stamp, frame.color, frame.depth, source.intrinsics)
        n += 1
        if on_frame is not None:
            on_frame(stamp, frame)
    return n


class StringWriter:
    """A ``std_msgs/msg/String`` publisher (requests, objects) with ROS 2's default QoS."""

    def __init__(self, domain: int, topic: str) -> None:
        from deixis.ros.messages import String, dds_topic

        m = dds()
        self._participant = participant(domain)
        qos = ros_qos(TOPIC_DEPTH)
        self._string = String
        self._writer = m.pub.DataWriter(
            self._participant, m.topic.Topic(self._participant, dds_topic(topic), String, qos=qos), qos=qos
        )

    def wait_for_subscribers(self, timeout: float = 1.0) -> bool:
        """Block until a reader matched (or ``timeout`` s); True if so (volatile topics drop earlier data)."""
        w = self._writer
        return wait_matched(
            w, lambda: int(w.get_publication_matched_status().current_count), self._participant, timeout
        )

    def publish(self, text: str | Mapping[str, Any]) -> None:
        """Publish ``text`` (a mapping is sent as JSON)."""
        data = text if isinstance(text, str) else json.dumps(dict(text), allow_nan=False)
        self._writer.write(self._string(data=data))

    def wait_for_acknowledgments(self, timeout: float = 1.0) -> bool:
        """Block until every matched reader acknowledged what was published (or ``timeout`` s).

        True if so. Call before closing, so that a reliable sample is not lost with the writer.
        """
        return bool(self._writer.wait_for_acks(ns_from_seconds(timeout)))

    def close(self) -> None:
        """Leave the domain."""
        self._writer = None
        self._participant = None

    def __enter__(self) -> StringWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class JsonListener:
    """Receives ``std_msgs/msg/String`` messages on one or more topics (e.g. the resolutions).

    :meth:`receive` blocks in a WaitSet until something arrives (or the timeout) and returns
    ``(topic, payload)`` pairs: the JSON object, or ``{"data": text}`` for text that is not one (or
    nests deeper than 64 levels), or ``{"undecodable": reason}`` for a sample that does not decode.
    """

    def __init__(self, domain: int, topics: str | Iterable[str] = "/deixis/resolution") -> None:
        from deixis.ros.messages import String, dds_topic

        m = dds()
        core = m.core
        self.topics = (topics,) if isinstance(topics, str) else tuple(topics)
        if not self.topics:
            raise InputError("listen to at least one topic")
        self._participant = participant(domain)
        qos = ros_qos(TOPIC_DEPTH)
        self._readers = [
            m.sub.DataReader(
                self._participant, m.topic.Topic(self._participant, dds_topic(t), String, qos=qos), qos=qos
            )
            for t in self.topics
        ]
        self._waitset = core.WaitSet(self._participant)
        mask = core.SampleState.Any | core.ViewState.Any | core.InstanceState.Any
        self._conditions = [core.ReadCondition(r, mask) for r in self._readers]
        for c in self._conditions:
            self._waitset.attach(c)

    def wait_for_publishers(self, timeout: float = 1.0) -> bool:
        """Block until every topic has a matched writer (or ``timeout`` s); True if so."""
        deadline = time.monotonic() + timeout
        for r in self._readers:

            def count(r: Any = r) -> int:
                return int(r.get_subscription_matched_status().current_count)

            if not wait_matched(r, count, self._participant, max(0.0, deadline - time.monotonic())):
                return False
        return True

    def receive(self, timeout: float = 1.0) -> list[tuple[str, Any]]:
        """Wait up to ``timeout`` s for messages; returns every ``(topic, payload)`` received."""
        out = self._take()
        if out or timeout <= 0:
            return out
        self._waitset.wait(ns_from_seconds(timeout))
        return self._take()

    def matched(self) -> dict[str, int]:
        """Topic -> the number of writers matched to it now."""
        return {
            t: int(r.get_subscription_matched_status().current_count)
            for t, r in zip(self.topics, self._readers, strict=True)
        }

    def _take(self) -> list[tuple[str, Any]]:
        out: list[tuple[str, Any]] = []
        for topic, r in zip(self.topics, self._readers, strict=True):
            for sample in take_samples(r, TOPIC_DEPTH):
                if isinstance(sample, Undecodable):
                    out.append((topic, {"undecodable": sample.detail}))
                    continue
                text = str(sample.data)
                try:
                    payload = loads_json(text, source=topic, max_depth=_LISTEN_DEPTH)
                except DataFormatError:
                    payload = None
                out.append((topic, payload if isinstance(payload, dict) else {"data": text}))
        return out

    def close(self) -> None:
        """Leave the domain."""
        for c in self._conditions:
            self._waitset.detach(c)
        self._conditions = []
        self._readers = []
        self._waitset = None
        self._participant = None

    def __enter__(self) -> JsonListener:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
