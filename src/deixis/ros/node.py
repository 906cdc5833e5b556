"""A deixis node on a ROS 2 graph over Cyclone DDS: skeleton TF in, resolved pointing targets out.

:class:`PointingNode` is a thin transport around a :class:`~deixis.ros.session.PointingSession`
(which holds all the logic: the TF tree, grouping, windows, triggers, answers, the checks of
malformed input). It joins a DDS domain as ROS 2 nodes do (no ROS 2 installation needed; see
:mod:`deixis.ros.messages` for the wire mapping), turns what its readers take into session input
events and writes the session's outputs:

``/tf`` (``tf2_msgs/msg/TFMessage``)
    Skeleton frames as ``openni_tracker`` broadcasts them: child frames ``<joint>_<user>``
    (``head_1``, ``left_hand_1``...) relative to one sensor frame (``openni_depth_frame``), one
    transform per message or many; and every other transform of the robot, for the TF tree.
``/tf_static`` (``tf2_msgs/msg/TFMessage``, transient local)
    The robot's fixed transforms (``base_link`` -> ``camera_link``...), for the TF tree.
``/deixis/request`` (``std_msgs/msg/String``, optional)
    The paper's request (Sec. 3.2): opens a window of ``T`` seconds in which the first gesture is
    answered.
``/deixis/objects`` (``std_msgs/msg/String``, optional)
    A perception node's candidates as JSON (:func:`~deixis.ros.session.parse_objects`), in any frame
    of the tree, replacing the current ones.
``/deixis/answer`` (``std_msgs/msg/String``, optional)
    The person's answer to the last question: a candidate id or ``{"target": id}``.
Camera topics (optional: a :class:`~deixis.ros.camera.CameraConfig`)
    ``sensor_msgs/msg/Image`` colour and aligned depth, ``sensor_msgs/msg/CameraInfo``, read with
    best-effort QoS (which matches reliable and best-effort drivers alike), paired by stamp and run
    through the RGB-D pipeline of ``deixis run`` in a worker thread (:mod:`deixis.ros.camera`): the
    person (MediaPipe) and the objects, or the objects only when the skeletons come from TF.
``/deixis/resolution`` (``std_msgs/msg/String``)
    One JSON object per gesture: :meth:`deixis.gesture.GestureResolution.to_dict`, the same dict
    as ``deixis resolve --skeleton REC --json`` prints.
``/deixis/result`` (``deixis_msgs/msg/PointingResult``), ``/deixis/target``
(``geometry_msgs/msg/PointStamped``, unique targets only), ``/deixis/markers``
(``visualization_msgs/msg/MarkerArray``, for RViz)
    The same resolution, typed (:mod:`deixis.ros.results`).
``/deixis/question`` (``std_msgs/msg/String``, optional)
    The clarification question when a gesture is ambiguous (paper Sec. 5).

QoS as ROS 2's defaults: reliable, volatile, keep-last 10 on every topic, keep-last 100 on ``/tf``
(tf2's listener and broadcaster), transient local keep-last 100 on ``/tf_static`` (tf2's static
listener), XCDR1 (plain CDR) data representation, and each endpoint's type hash in its USER_DATA
(:mod:`deixis.ros.typehash`). The node announces itself on ``ros_discovery_info``
(``rmw_dds_common/msg/ParticipantEntitiesInfo``, reliable, transient local, keep-last 1) with the
GIDs of its readers and writers, and its participant carries ``enclave=/;``: what ROS 2's Cyclone DDS
layer does, so that ``ros2 node list`` and ``ros2 node info`` show it.

:class:`PointingNode` never busy-waits: :meth:`PointingNode.spin_once` blocks in a DDS WaitSet on
read conditions of its readers and a guard condition that :meth:`PointingNode.stop` triggers from any
thread. Samples are taken one at a time (:func:`~deixis.ros.dds.take_samples`), so one that does not
deserialise is rejected on its own. No message stops the node: see :mod:`deixis.ros.session` for
what is rejected and how it is counted and reported.

TF goes through a backlog. A DDS reader keeps its last 100 samples and overwrites older ones
without a word when its owner falls behind (a recording replayed fast, many people, a CPU shared
with other work). So the node takes TF undecoded (:func:`~deixis.ros.dds.take_raw`, microseconds a
message) into a queue of its own, decodes and handles it one message at a time, and empties the
readers again between messages: a burst is processed late but whole. The queue holds at most
``max_backlog_bytes`` of dynamic TF; beyond, the oldest messages are dropped, counted in
``stats["overload_dropped"]`` and ``rejected["tf"]["overload"]``, and warned about (static TF is
never dropped). :attr:`PointingNode.backlog_peak` is the longest the queue has been.
"""

from __future__ import annotations

import contextlib
import json
import re
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from deixis.errors import InputError
from deixis.gesture.recognizer import GestureConfig
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.ros.cdr import CdrError, decode_tf_message
from deixis.ros.dds import (
    TF_DEPTH,
    TF_STATIC_DEPTH,
    TOPIC_DEPTH,
    Undecodable,
    check_domain,
    dds,
    ns_from_seconds,
    participant,
    ros_qos,
    take_raw,
    take_samples,
    wait_matched,
)
from deixis.ros.results import marker_array, result_message, target_message
from deixis.ros.session import (
    AnswerReceived,
    Asked,
    CandidatesReceived,
    Input,
    InvalidReceived,
    ObjectsReceived,
    Output,
    Overloaded,
    PointingSession,
    RequestReceived,
    Resolved,
    SessionConfig,
    SkeletonReceived,
    TFReceived,
    Topic,
    UndecodableReceived,
    Warned,
)

if TYPE_CHECKING:
    from deixis.model.base import PointingModel
    from deixis.perception.intrinsics import Intrinsics
    from deixis.ros.camera import ApproximateSync, CameraConfig, CameraResult, CameraWorker, ImageMessage

__all__ = ["DISCOVERY_TOPIC", "MAX_BACKLOG_BYTES", "NodeConfig", "PointingNode", "check_node_name"]

#: The DDS topic ROS 2 nodes announce themselves on (not a ROS topic: no ``rt/`` prefix).
DISCOVERY_TOPIC = "ros_discovery_info"
#: Bytes of ``/tf`` messages taken but not processed yet that the node keeps at most (64 MiB: some
#: 2000 frames of 16 people); beyond, the oldest are dropped and counted.
MAX_BACKLOG_BYTES = 1 << 26
#: History depth of the camera readers (ROS 2's sensor data QoS keeps 5).
CAMERA_DEPTH = 5
_CAMERA_STATS = (
    "camera_images",
    "camera_infos",
    "camera_pairs",
    "camera_frames",
    "camera_dropped",
    "camera_unpaired",
    "camera_no_info",
    "camera_errors",
    "camera_ms",
)
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def check_node_name(name: str, namespace: str = "/") -> tuple[str, str]:
    """``(name, namespace)`` if they are valid ROS 2 node names, else an :class:`~deixis.errors.InputError`.

    Valid: a name such as ``deixis``, a namespace such as ``/robot1``.
    """
    if not isinstance(name, str) or not _NAME.fullmatch(name) or len(name) > 255:
        raise InputError(
            f"not a ROS 2 node name: {name!r} (letters, digits and _, not starting with a digit)"
        )
    ns = namespace if isinstance(namespace, str) else ""
    parts = ns.strip("/").split("/") if ns.strip("/") else []
    trailing = ns.endswith("/") and ns != "/"
    if not ns.startswith("/") or trailing or not all(_NAME.fullmatch(p) for p in parts):
        raise InputError(f"not a ROS 2 namespace: {namespace!r} (expected / or /name or /a/b)")
    if len(ns) > 255:
        raise InputError(f"namespace longer than 255 characters: {len(ns)}")
    return name, ns


@dataclass(frozen=True)
class NodeConfig(SessionConfig):
    """A :class:`~deixis.ros.session.SessionConfig` plus a :class:`PointingNode`'s DDS domain and topics.

    Topic names are ROS 2 names (``/tf``); ``None`` leaves an optional topic out.
    ``max_backlog_bytes``: how many bytes of TF the node holds taken but not yet processed (the
    module docstring says why); beyond, it drops the oldest and counts them.
    """

    domain: int = 0
    tf_topic: str = "/tf"
    tf_static_topic: str | None = "/tf_static"
    resolution_topic: str = "/deixis/resolution"
    result_topic: str | None = "/deixis/result"
    target_topic: str | None = "/deixis/target"
    markers_topic: str | None = "/deixis/markers"
    question_topic: str | None = "/deixis/question"
    request_topic: str | None = "/deixis/request"
    objects_topic: str | None = "/deixis/objects"
    answer_topic: str | None = "/deixis/answer"
    node_name: str = "deixis"
    namespace: str = "/"
    announce: bool = True
    max_backlog_bytes: int = MAX_BACKLOG_BYTES

    def __post_init__(self) -> None:
        check_domain(self.domain)
        super().__post_init__()
        check_node_name(self.node_name, self.namespace)
        value = self.max_backlog_bytes
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(f"max_backlog_bytes must be a positive whole number, got {value!r}")
        if self.listen == "request" and self.request_topic is None:
            raise InputError("listen='request' needs a request topic")

    def topics(self) -> dict[str, str]:
        """Role -> ROS 2 topic name, for the topics in use."""
        roles = {
            "tf": self.tf_topic,
            "tf_static": self.tf_static_topic,
            "resolution": self.resolution_topic,
            "result": self.result_topic,
            "target": self.target_topic,
            "markers": self.markers_topic,
            "question": self.question_topic,
            "request": self.request_topic,
            "objects": self.objects_topic,
            "answer": self.answer_topic,
        }
        return {k: v for k, v in roles.items() if v is not None}


_TEXT_EVENTS: dict[Topic, Callable[[str], Input]] = {
    "request": RequestReceived,
    "objects": ObjectsReceived,
    "answer": AnswerReceived,
}


class PointingNode:
    """Live pointing resolution on a ROS 2 graph (module docstring).

    A session behind DDS readers and writers.

    Parameters
    ----------
    model : PointingModel
        The error model (``load_model("NI-Elbow-Hand")``...).
    candidates : Candidates, optional
        Targets or objects in the skeleton's sensor frame; the objects topic can replace them.
    config : NodeConfig, optional
        Topics, domain, listening mode, trigger, tracker, input limits.
    gesture : GestureConfig, optional
        The recogniser (``window`` is the request window T).
    resolver : ResolverConfig, optional
        The decision rule.
    on_publish : callable, optional
        Called as ``on_publish(role, payload)`` after each publication (``role`` is
        ``"resolution"``, or ``"question"`` with the question text); rejected input is reported as
        ``on_publish("error", message)``, rate-limited (:mod:`deixis.ros.session`); a camera's
        readiness as ``on_publish("camera", message)``.
    clock : callable, optional
        Wall clock in seconds (default :func:`time.time`, the clock of live ROS stamps).
    camera : CameraConfig, optional
        Read a camera too (:mod:`deixis.ros.camera`): its topics, the pairing, where the skeletons
        come from, the pose model.

    Use as a context manager, or call :meth:`close`. Not thread-safe except :meth:`stop`.
    """

    def __init__(
        self,
        model: PointingModel,
        candidates: Candidates | None = None,
        *,
        config: NodeConfig | None = None,
        gesture: GestureConfig | None = None,
        resolver: ResolverConfig | None = None,
        on_publish: Callable[[str, Any], None] | None = None,
        clock: Callable[[], float] = time.time,
        camera: CameraConfig | None = None,
    ) -> None:
        from deixis.model import kernel
        from deixis.ros import messages as msgs
        from deixis.ros.typehash import user_data

        # A long-running program: load the numba resolver now (cached, about 0.5 s), so that the clouds
        # of /deixis/objects are scored by it from the first gesture on, not by the one-shot numpy path.
        kernel.load()
        self.config = config if config is not None else NodeConfig()
        #: The state machine; everything but the transport.
        self.session = PointingSession(
            model, candidates, clock=clock, config=self.config, gesture=gesture, resolver=resolver
        )
        self._on_publish = on_publish
        self._stop = threading.Event()
        self._closed = False
        self._backlog: deque[bytes] = deque()
        self._static_backlog: deque[bytes] = deque()
        self._backlog_bytes = 0
        #: The most ``/tf`` messages that waited in the backlog at once.
        self.backlog_peak = 0

        m = dds()
        core = m.core
        names = {role: msgs.dds_topic(name) for role, name in self.config.topics().items()}
        self._participant = participant(self.config.domain, enclave="/")
        p = self._participant
        topics: dict[tuple[str, type], Any] = {}

        def endpoint(kind: Any, role: str, idl: type, depth: int = TOPIC_DEPTH, **qos_kw: Any) -> Any:
            """A reader or writer of ``idl`` on ``role``'s topic, the type hash in its USER_DATA."""
            if role not in names:
                return None
            qos = ros_qos(depth, user_data=user_data(idl), **qos_kw)
            key = (names[role], idl)
            if key not in topics:
                topics[key] = m.topic.Topic(p, names[role], idl, qos=ros_qos(depth, **qos_kw))
            return kind(p, topics[key], qos=qos)

        reader, writer = m.sub.DataReader, m.pub.DataWriter
        self._tf_reader = endpoint(reader, "tf", msgs.TFMessage, TF_DEPTH)
        self._tf_static_reader = endpoint(
            reader, "tf_static", msgs.TFMessage, TF_STATIC_DEPTH, transient_local=True
        )
        #: (role, reader) of the String inputs, taken in this order before TF.
        self._text_readers: list[tuple[Topic, Any]] = [
            (role, endpoint(reader, role, msgs.String)) for role in _TEXT_EVENTS if role in names
        ]
        #: (kind, reader) of the camera topics, and what pairs and processes their frames.
        self.camera = camera
        self._camera_readers: list[tuple[str, Any]] = []
        self._sync: ApproximateSync | None = None
        self._worker: CameraWorker | None = None
        self._intrinsics: Intrinsics | None = None
        self._t0_ns: int | None = None
        self._announced = False
        #: Camera counters (also in :attr:`stats`): ``camera_images``, ``camera_infos``, ``camera_pairs``
        #: (paired and handed to the pipeline), ``camera_frames`` (processed), ``camera_dropped``
        #: (replaced while the pipeline was busy), ``camera_unpaired``, ``camera_no_info`` (pairs before
        #: any camera info), ``camera_errors`` (frames the pipeline failed on), ``camera_ms`` (the
        #: pipeline's milliseconds on the last frame).
        self.camera_stats: dict[str, int] = {}
        if camera is not None:
            from deixis.ros.camera import ApproximateSync, CameraWorker

            inputs: tuple[tuple[str, str, Any], ...] = (
                ("info", camera.info_topic, msgs.CameraInfo),
                ("color", camera.color_topic, msgs.Image),
                ("depth", camera.depth_topic, msgs.Image),
            )
            if camera.cloud_topic is not None:
                inputs = (("cloud", camera.cloud_topic, msgs.PointCloud2),)
            for kind, topic, idl in inputs:
                name = msgs.dds_topic(topic)
                effort = not camera.reliable
                qos = ros_qos(CAMERA_DEPTH, best_effort=effort, user_data=user_data(idl))
                t = m.topic.Topic(p, name, idl, qos=ros_qos(CAMERA_DEPTH, best_effort=effort))
                self._camera_readers.append((kind, m.sub.DataReader(p, t, qos=qos)))
            self._sync = ApproximateSync(camera.slop)
            self.camera_stats = dict.fromkeys(_CAMERA_STATS, 0)
        self._resolution_writer = endpoint(writer, "resolution", msgs.String)
        self._result_writer = endpoint(writer, "result", msgs.PointingResult)
        self._target_writer = endpoint(writer, "target", msgs.PointStamped)
        self._markers_writer = endpoint(writer, "markers", msgs.MarkerArray)
        self._question_writer = endpoint(writer, "question", msgs.String)
        self._string = msgs.String

        readers = [r for r in (self._tf_reader, self._tf_static_reader) if r is not None]
        readers += [r for _, r in self._text_readers]
        readers += [r for _, r in self._camera_readers]
        writers = [
            w
            for w in (
                self._resolution_writer,
                self._result_writer,
                self._target_writer,
                self._markers_writer,
                self._question_writer,
            )
            if w is not None
        ]
        #: What the node announces on ``ros_discovery_info`` (``rmw_dds_common/ParticipantEntitiesInfo``).
        self.graph_info = msgs.ParticipantEntitiesInfo(
            gid=_gid(p),
            node_entities_info_seq=[
                msgs.NodeEntitiesInfo(
                    node_namespace=self.config.namespace,
                    node_name=self.config.node_name,
                    reader_gid_seq=[_gid(r) for r in readers],
                    writer_gid_seq=[_gid(w) for w in writers],
                )
            ],
        )
        self._discovery_writer = None
        if self.config.announce:
            qos = ros_qos(1, transient_local=True, user_data=user_data(msgs.ParticipantEntitiesInfo))
            topic = m.topic.Topic(p, DISCOVERY_TOPIC, msgs.ParticipantEntitiesInfo, qos=qos)
            self._discovery_writer = m.pub.DataWriter(p, topic, qos=qos)
            self._discovery_writer.write(self.graph_info)

        self._waitset = core.WaitSet(p)
        self._guard = core.GuardCondition(p)
        self._waitset.attach(self._guard)
        any_state = core.SampleState.Any | core.ViewState.Any | core.InstanceState.Any
        self._conditions = []
        for r in readers:
            cond = core.ReadCondition(r, any_state)
            self._waitset.attach(cond)
            self._conditions.append(cond)
        if camera is not None:  # last: its thread wakes the WaitSet's guard
            self._worker = CameraWorker(
                camera,
                model,
                wake=self._wake,
                gesture=self.session.gesture_config,
                resolver=self.session.resolver,
            )

    # -- the session's state ------------------------------------------------------------------------
    @property
    def model(self) -> PointingModel:
        """The error model."""
        return self.session.model

    @property
    def resolver(self) -> ResolverConfig:
        """The decision rule."""
        return self.session.resolver

    @property
    def gesture_config(self) -> GestureConfig:
        """The recogniser's configuration."""
        return self.session.gesture_config

    @property
    def stats(self) -> dict[str, int]:
        """The session's counters (:class:`~deixis.ros.session.PointingSession`), and the camera's."""
        if self.camera is None:
            return self.session.stats
        if self._worker is not None:
            self.camera_stats["camera_dropped"] = self._worker.dropped
        if self._sync is not None:
            self.camera_stats["camera_unpaired"] = self._sync.unpaired
        return {**self.session.stats, **self.camera_stats}

    @property
    def rejected(self) -> dict[str, dict[str, int]]:
        """Rejected inputs per topic role and reason (:mod:`deixis.ros.session`)."""
        return self.session.rejected

    @property
    def errors(self) -> deque[str]:
        """The last problems with received messages (newest last)."""
        return self.session.errors

    @property
    def candidates(self) -> Candidates | None:
        """The current candidates (None until some are given)."""
        return self.session.candidates

    def set_candidates(self, candidates: Candidates | None) -> None:
        """Replace the candidates (as an objects message does)."""
        self.session.set_candidates(candidates)

    @property
    def frame(self) -> str | None:
        """The skeleton's sensor frame (the parent of the first skeleton transform), once known."""
        return self.session.frame

    @property
    def window_open(self) -> bool:
        """Whether a request window is open."""
        return self.session.window_open

    def stream_now(self) -> float:
        """The sensor clock now (s): the newest stamp plus the wall time since it arrived."""
        return self.session.stream_now()

    # -- matching -----------------------------------------------------------------------------------
    def wait_for_subscribers(self, timeout: float = 1.0) -> bool:
        """Block until something subscribes to the resolution topic (or ``timeout`` s); True if so."""
        w = self._resolution_writer
        return wait_matched(
            w, lambda: int(w.get_publication_matched_status().current_count), self._participant, timeout
        )

    def wait_for_publishers(self, timeout: float = 1.0) -> bool:
        """Block until something publishes TF on the domain (or ``timeout`` s); True if so."""
        r = self._tf_reader
        return wait_matched(
            r, lambda: int(r.get_subscription_matched_status().current_count), self._participant, timeout
        )

    # -- the loop -----------------------------------------------------------------------------------
    def request(self, payload: str = "") -> None:
        """Open a request window, as a message on the request topic does."""
        self._check_open()
        self._emit(self.session.handle(RequestReceived(payload)))

    def answer(self, text: str) -> list[dict[str, Any]]:
        """The person answered the last question, as a message on the answer topic does.

        ``text`` is the chosen candidate's id (or JSON ``{"target": id}``). Returns what was published.
        """
        self._check_open()
        return self._emit(self.session.handle(AnswerReceived(text)))

    def spin_once(self, timeout: float = 0.1) -> list[dict[str, Any]]:
        """Wait up to ``timeout`` s, handle every message received; returns the resolutions published.

        Blocks in a WaitSet (no busy loop); returns early when data arrives or :meth:`stop` is called.
        TF is taken from DDS as it arrives and handled one message at a time (so that a slow frame
        never makes DDS overwrite the next ones); a :meth:`stop` ends the call after the message in
        hand, and the next call goes on with the rest.
        """
        self._check_open()
        published: list[dict[str, Any]] = []
        wait = max(0.0, float(timeout))
        limit = self.session.tick_within()
        if limit is not None:
            wait = min(wait, limit)
        if wait > 0 and not self._backlog:
            self._waitset.wait(ns_from_seconds(wait))
        self._guard.take()
        while True:
            n = 0
            for role, reader in self._text_readers:
                for sample in take_samples(reader, TOPIC_DEPTH):
                    n += 1
                    if isinstance(sample, Undecodable):
                        event: Input = UndecodableReceived(role, sample.detail)
                    else:
                        event = _TEXT_EVENTS[role](str(sample.data))
                    published += self._emit(self.session.handle(event))
            n += self._take_camera()
            published += self._camera_results()
            published += self._fill_backlog()
            while self._static_backlog:
                published += self._handle_tf(self._static_backlog.popleft(), static=True)
                n += 1
            if self._backlog:
                # One at a time, emptying the readers in between: DDS never overwrites what waits there.
                cdr = self._backlog.popleft()
                self._backlog_bytes -= len(cdr)
                published += self._handle_tf(cdr, static=False)
                n += 1
            if n == 0 or self._stop.is_set():
                break
        published += self._camera_results()
        published += self._emit(self.session.tick(skeleton_due=self._skeleton_due()))
        return published

    # -- the camera ---------------------------------------------------------------------------------
    def _wake(self) -> None:
        """Wake :meth:`spin_once` (the camera worker has a result); from any thread."""
        guard = self._guard
        if guard is not None and not self._closed:
            guard.set(True)

    def _skeleton_due(self) -> bool:
        """Whether a camera frame with the person is being processed (time passes by its stamp)."""
        w = self._worker
        return w is not None and self.camera is not None and self.camera.skeleton == "camera" and w.busy

    def _camera_reject(self, reason: Any, detail: str) -> list[dict[str, Any]]:
        return self._emit(self.session.handle(InvalidReceived("camera", reason, detail)))

    def _take_camera(self) -> int:
        """Take every camera sample waiting: intrinsics kept, images paired, pairs to the worker."""
        from deixis.ros.camera import CameraError, decode_camera_info, decode_image, intrinsics_from_info

        if self.camera is not None and self.camera.cloud_topic is not None:
            return self._take_clouds()

        n = 0
        for kind, reader in self._camera_readers:
            for cdr, _ in take_raw(reader, CAMERA_DEPTH):
                n += 1
                try:
                    if kind == "info":
                        self.camera_stats["camera_infos"] += 1
                        k = intrinsics_from_info(decode_camera_info(cdr))
                        if k != self._intrinsics and self._worker is not None:
                            self._worker.prepare(k)
                        self._intrinsics = k
                        continue
                    self.camera_stats["camera_images"] += 1
                    image = decode_image(cdr)
                except CdrError as err:
                    self._emit(self.session.handle(UndecodableReceived("camera", f"{kind}: {err}")))
                    continue
                except CameraError as err:
                    self._camera_reject("invalid", str(err))
                    continue
                assert self._sync is not None
                pair = self._sync.add(kind, image.stamp_ns, image)  # type: ignore[arg-type]
                if pair is None:
                    continue
                _, color, depth = pair
                self._submit(color, depth)
        return n

    def _take_clouds(self) -> int:
        """Take every point cloud waiting, decoded (not checked yet: the worker turns it into a frame)."""
        from deixis.ros.camera import decode_point_cloud

        n = 0
        for _, reader in self._camera_readers:
            for cdr, _ in take_raw(reader, CAMERA_DEPTH):
                n += 1
                self.camera_stats["camera_images"] += 1
                try:
                    cloud = decode_point_cloud(cdr)
                except CdrError as err:
                    self._emit(self.session.handle(UndecodableReceived("camera", f"cloud: {err}")))
                    continue
                assert self._worker is not None
                self.camera_stats["camera_pairs"] += 1
                self._worker.submit(cloud, None, cloud.frame_id.strip("/"))
        return n

    def _submit(self, color: ImageMessage, depth: ImageMessage) -> None:
        """Check a pair (:func:`~deixis.ros.camera.frame_from_pair`) and hand it to the worker."""
        from deixis.ros.camera import CameraError, frame_from_pair

        if self._intrinsics is None:
            self.camera_stats["camera_no_info"] += 1
            return
        if self._t0_ns is None:
            self._t0_ns = color.stamp_ns
        try:
            frame = frame_from_pair(color, depth, self._intrinsics, t0_ns=self._t0_ns)
        except CameraError as err:
            self._camera_reject("invalid", str(err))
            return
        assert self._worker is not None
        self.camera_stats["camera_pairs"] += 1
        self._worker.submit(frame, self._intrinsics, color.frame_id.strip("/"))

    @property
    def camera_ready(self) -> bool:
        """Whether the camera pipeline has warmed up (True without a camera)."""
        return self._worker is None or self._worker.ready.is_set()

    def _camera_results(self) -> list[dict[str, Any]]:
        """Hand what the worker perceived to the session: the objects first, then the person."""
        if self._worker is None:
            return []
        if not self._announced and self._worker.ready.is_set():
            self._announced = True
            if self._on_publish is not None:
                self._on_publish("camera", f"camera ready (warm-up {self._worker.warmup_seconds:.1f} s)")
        published: list[dict[str, Any]] = []
        for result in self._worker.results():
            published += self._camera_result(result)
        return published

    def _camera_result(self, result: CameraResult) -> list[dict[str, Any]]:
        published: list[dict[str, Any]] = []
        for note in result.notes:
            if self._on_publish is not None:
                self._on_publish("error", note)
        seen = result.perception
        if seen is None and result.rejected:  # a cloud that does not fit, found out in the worker
            return self._camera_reject("invalid", str(result.error))
        self.camera_stats["camera_frames"] += 1
        self.camera_stats["camera_ms"] = round(1000 * result.seconds)
        if seen is None:
            self.camera_stats["camera_errors"] += 1
            return self._camera_reject("invalid", f"frame at {result.stamp_ns} ns: {result.error}")
        frame = result.frame_id
        if seen.scene is not None and seen.scene.objects:
            published += self._emit(self.session.handle(CandidatesReceived(seen.candidates, frame)))
        assert self.camera is not None
        if self.camera.skeleton == "camera" and seen.up is not None:
            up = (float(seen.up[0]), float(seen.up[1]), float(seen.up[2]))
            people = {"0": seen.pose} if seen.pose is not None else {}
            event = SkeletonReceived(result.stamp_ns, frame, people, complete=True, up=up)
            published += self._emit(self.session.handle(event))
        return published

    def wait_for_camera(self, timeout: float | None = None) -> list[dict[str, Any]]:
        """Block until the camera worker is idle (or ``timeout`` s), then hand on its results."""
        if self._worker is None:
            return []
        self._worker.wait_idle(timeout)
        return self._camera_results()

    def _fill_backlog(self) -> list[dict[str, Any]]:
        """Take every TF sample waiting in the DDS readers into the node's backlogs, undecoded.

        When the dynamic backlog holds more than ``max_backlog_bytes``, its oldest messages are
        dropped, counted and reported (:class:`~deixis.ros.session.Overloaded`); static TF is never
        dropped.
        """
        for static, reader, depth in (
            (True, self._tf_static_reader, TF_STATIC_DEPTH),
            (False, self._tf_reader, TF_DEPTH),
        ):
            if reader is None:
                continue
            while True:
                got = take_raw(reader, depth)
                for cdr, _ in got:
                    if static:
                        self._static_backlog.append(cdr)
                    else:
                        self._backlog.append(cdr)
                        self._backlog_bytes += len(cdr)
                if len(got) < depth:
                    break
        self.backlog_peak = max(self.backlog_peak, len(self._backlog))
        dropped = 0
        while self._backlog_bytes > self.config.max_backlog_bytes and len(self._backlog) > 1:
            self._backlog_bytes -= len(self._backlog.popleft())
            dropped += 1
        if not dropped:
            return []
        detail = f"{len(self._backlog)} messages ({self._backlog_bytes} bytes) still waiting"
        return self._emit(self.session.handle(Overloaded("tf", dropped, detail)))

    def _handle_tf(self, cdr: bytes, *, static: bool) -> list[dict[str, Any]]:
        """Decode one TF message (:mod:`deixis.ros.cdr`), hand it to the session; returns what went out."""
        try:
            event: Input = TFReceived(decode_tf_message(cdr), static=static)
        except CdrError as err:
            event = UndecodableReceived("tf", f"{type(err).__name__}: {err}")
        return self._emit(self.session.handle(event))

    @property
    def backlog(self) -> int:
        """``/tf`` messages taken from DDS and not processed yet."""
        return len(self._backlog)

    def spin(self, duration: float | None = None) -> int:
        """Run :meth:`spin_once` for ``duration`` seconds (None: until :meth:`stop`).

        Returns the number of resolutions published. A :meth:`stop` that comes before the call makes it return
        at once.
        """
        deadline = None if duration is None else time.monotonic() + max(0.0, duration)
        count = 0
        try:
            while not self._stop.is_set():
                left = 0.1 if deadline is None else min(0.1, deadline - time.monotonic())
                if left <= 0:
                    break
                count += len(self.spin_once(left))
        finally:
            self._stop.clear()  # a stop ends one spin, the next one runs again
        return count

    def stop(self) -> None:
        """Make a running :meth:`spin` return (callable from another thread or a signal handler)."""
        self._stop.set()
        if not self._closed:
            self._guard.set(True)

    def flush(self) -> list[dict[str, Any]]:
        """End every hold now (the input is over) and publish the gestures not yet published.

        TF still waiting in the backlog is handled first.
        """
        self._check_open()
        self._take_camera()
        published = self.wait_for_camera(30.0)
        published += self._fill_backlog()
        while self._static_backlog:
            published += self._handle_tf(self._static_backlog.popleft(), static=True)
        while self._backlog:
            cdr = self._backlog.popleft()
            self._backlog_bytes -= len(cdr)
            published += self._handle_tf(cdr, static=False)
        return published + self._emit(self.session.flush())

    def close(self) -> None:
        """Leave the DDS domain (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._worker is not None:
            self._worker.close()
            self.camera_stats["camera_dropped"] = self._worker.dropped
            self._worker = None
        for cond in self._conditions:
            self._waitset.detach(cond)
        self._waitset.detach(self._guard)
        self._conditions = []
        # Dropping the participant deletes every entity it owns.
        self._participant = None
        self._tf_reader = self._tf_static_reader = None
        self._text_readers = []
        self._camera_readers = []
        self._resolution_writer = self._question_writer = None
        self._result_writer = self._target_writer = self._markers_writer = None
        self._discovery_writer = None
        self._waitset = self._guard = None

    def __enter__(self) -> PointingNode:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()

    @property
    def target_frame(self) -> str | None:
        """The node frame (:attr:`PointingSession.target_frame`)."""
        return self.session.target_frame

    @property
    def participant_guid(self) -> bytes:
        """The 16-byte GUID of the node's DDS participant (its ROS 2 GID)."""
        return bytes(self.graph_info.gid.data)

    # -- internals ----------------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise InputError("the node is closed")

    def _emit(self, outputs: list[Output]) -> list[dict[str, Any]]:
        """Write the session's outputs; returns the resolutions' payloads.

        Per resolution the typed result goes first, then the target point, the JSON and the
        question; the RViz markers, the costliest to build, go last, after every other output.
        """
        published: list[dict[str, Any]] = []
        markers: list[Resolved] = []
        for item in outputs:
            if isinstance(item, Resolved):
                if self._result_writer is not None:
                    self._result_writer.write(result_message(item))
                target = target_message(item) if self._target_writer is not None else None
                if target is not None:
                    self._target_writer.write(target)
                self._resolution_writer.write(self._string(data=json.dumps(item.payload, allow_nan=False)))
                published.append(item.payload)
                markers.append(item)
                if self._on_publish is not None:
                    self._on_publish("resolution", item.payload)
            elif isinstance(item, Asked):
                if self._question_writer is not None:
                    self._question_writer.write(self._string(data=item.question))
                    if self._on_publish is not None:
                        self._on_publish("question", item.question)
            elif isinstance(item, Warned) and self._on_publish is not None:
                self._on_publish("error", item.message)
        if self._markers_writer is not None:
            s = self.session
            for item in markers:
                self._markers_writer.write(marker_array(item, model=s.model, up=s.up, resolver=s.resolver))
        return published


def _gid(entity: Any) -> Any:
    """The ``rmw_dds_common/Gid`` of a DDS entity: its 16-byte GUID, as ROS 2's Cyclone DDS layer makes it."""
    from deixis.ros.messages import Gid

    return Gid(data=bytes(entity.guid.bytes))
