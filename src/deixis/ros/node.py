"""A deixis node on a ROS 2 graph over Cyclone DDS: skeleton TF in, resolved pointing targets out.

The node joins a DDS domain as ROS 2 nodes do (no ROS 2 installation needed; see
:mod:`deixis.ros.messages` for the wire mapping) and runs the paper's whole loop live:

``/tf`` (``tf2_msgs/msg/TFMessage``)
    Skeleton frames as ``openni_tracker`` broadcasts them: child frames ``<joint>_<user>``
    (``head_1``, ``left_hand_1``...) relative to one sensor frame (``openni_depth_frame``), one
    transform per message or many. Names are read through a tracker map (``tracker``, default
    ``openni`` with NITE's mirrored sides) after an optional child-frame ``frame_prefix``.
    Transforms are grouped into per-user frames with the bag reader's rule
    (:class:`~deixis.skeleton.readers.rosbag.TFFrameGrouper`); a frame is handed on as soon as it
    holds every joint the user had before (no waiting for the next frame), or after
    ``flush_after`` seconds without TF. Transforms relative to another parent than the first seen
    are skipped (the node reads skeletons in one sensor frame, as the bag reader does).
``/deixis/request`` (``std_msgs/msg/String``, optional)
    The paper's request (Sec. 3.2): opens a window of ``T`` seconds (``GestureConfig.window``,
    30 s; a JSON ``{"window": 10}`` payload sets another) in which the first gesture is answered.
    With ``listen="request"`` only such gestures are answered; with ``listen="always"`` (default)
    every gesture is, and the one answering a request carries ``"request": <payload>``. A window
    that closes without a gesture publishes ``decision: "none"`` with a note.
``/deixis/objects`` (``std_msgs/msg/String``, optional)
    A perception node's candidates as JSON (:func:`candidates_from_json`), replacing the current
    ones. They must be in the skeleton's sensor frame.
``/deixis/resolution`` (``std_msgs/msg/String``)
    One JSON object per gesture: :meth:`deixis.gesture.GestureResolution.to_dict`, the same dict
    as ``deixis resolve --skeleton REC --json`` prints.
``/deixis/question`` (``std_msgs/msg/String``, optional)
    The clarification question when a gesture is ambiguous (paper Sec. 5).

When to answer (``trigger``)
    ``"fired"`` (default): when the recogniser's hold is established, i.e. ``Delta t_g`` after the
    onset, resolving the pose fused over the hold so far; the robot can answer while the arm is
    still up, which is the paper's "trigger". ``"final"``: when the online recogniser returns the
    gesture (``merge_gap`` after its hold ends), fused over the whole hold: then the node publishes
    exactly what ``deixis resolve --skeleton`` computes for the same recording.

Time
    Gestures are timed by the TF stamps (the sensor's clock), never by arrival. A request's window
    starts at the newest stamp received, extrapolated by the wall clock since it arrived (before any
    TF: at the first stamp received after the request). Zero stamps are replaced by the wall clock.

QoS as ROS 2's defaults: reliable, volatile, keep-last 10 on every topic, keep-last 100 on ``/tf``
(tf2's listener and broadcaster), XCDR1 (plain CDR) data representation. :class:`PointingNode` never
busy-waits: :meth:`PointingNode.spin_once` blocks in a DDS WaitSet on read conditions of its readers
and a guard condition that :meth:`PointingNode.stop` triggers from any thread.

Also here: :class:`TFPublisher` and :func:`play_stream` (a recording as live TF, for testing without
a robot), :class:`StringWriter` and :class:`JsonListener` (send requests and objects, receive the
resolutions). Everything DDS needs ``cyclonedds`` (the ``ros`` extra), imported when used.
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from deixis.errors import DeixisError, InputError, MissingDependencyError
from deixis.gesture.recognizer import GestureConfig, OnlineRecognizer, PointingGesture
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.skeleton.joints import Joint, parse_joint
from deixis.skeleton.pose import Pose
from deixis.skeleton.readers.rosbag import GroupedFrame, TFFrameGrouper, tf_joint_name, tf_skeleton_joint
from deixis.skeleton.stream import SkeletonStream
from deixis.skeleton.trackers import TrackerMap, get_tracker

if TYPE_CHECKING:
    from deixis.model.base import PointingModel

__all__ = [
    "TF_DEPTH",
    "TOPIC_DEPTH",
    "JsonListener",
    "NodeConfig",
    "PointingNode",
    "StringWriter",
    "TFPublisher",
    "candidates_from_json",
    "play_stream",
    "ros_qos",
]

#: History depth of ``/tf`` (tf2's dynamic listener and broadcaster QoS).
TF_DEPTH = 100
#: History depth of every other topic (ROS 2's default QoS profile).
TOPIC_DEPTH = 10

Listen = Literal["always", "request"]
Trigger = Literal["fired", "final"]


# -- DDS plumbing ------------------------------------------------------------------------------------


def _dds() -> Any:
    """The cyclonedds modules the node uses, or a :class:`MissingDependencyError`."""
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


def ros_qos(depth: int = TOPIC_DEPTH) -> Any:
    """ROS 2's default QoS with history ``depth``: reliable, volatile, keep-last, plain CDR."""
    dds = _dds()
    policy = dds.core.Policy
    return dds.core.Qos(
        policy.Reliability.Reliable(dds.util.duration(milliseconds=100)),
        policy.Durability.Volatile,
        policy.History.KeepLast(depth),
        policy.DataRepresentation(use_cdrv0_representation=True),
    )


def _check_domain(domain: int) -> int:
    if isinstance(domain, bool) or not isinstance(domain, int | np.integer) or not 0 <= int(domain) <= 232:
        raise InputError(f"DDS domain id must be a whole number in 0..232 (ROS_DOMAIN_ID), got {domain!r}")
    return int(domain)


def _participant(domain: int) -> Any:
    dds = _dds()
    try:
        return dds.domain.DomainParticipant(_check_domain(domain))
    except dds.core.DDSException as err:
        raise DeixisError(f"cannot join DDS domain {domain}: {err}") from err


def _ns(seconds: float) -> int:
    return max(0, round(seconds * 1e9))


def _wait_matched(entity: Any, count: Callable[[], int], participant: Any, timeout: float) -> bool:
    """Block (in a WaitSet on the entity's matched status) until ``count() > 0`` or ``timeout``."""
    dds = _dds()
    if count() > 0:
        return True
    status = dds.core.DDSStatus
    is_writer = isinstance(entity, dds.pub.DataWriter)
    entity.set_status_mask(status.PublicationMatched if is_writer else status.SubscriptionMatched)
    waitset = dds.core.WaitSet(participant)
    waitset.attach(entity)
    deadline = time.monotonic() + max(0.0, timeout)
    try:
        while count() == 0:
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            waitset.wait(_ns(min(left, 0.1)))
            entity.take_status()
        return True
    finally:
        waitset.detach(entity)


# -- pure parts: candidates from JSON, payloads -------------------------------------------------------


def _points(value: Any, where: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected numbers [x, y, z], got {value!r}") from None
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] == 0:
        raise InputError(f"{where}: expected [x, y, z] or [[x, y, z], ...], got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{where}: coordinates must be finite numbers")
    return arr


def candidates_from_json(text: str, frame: str | None = None) -> Candidates | None:
    """Candidates from a ``/deixis/objects`` payload; None when it lists none (clears them).

    The payload is a JSON object with ``targets`` (point targets) and/or ``objects`` (point
    clouds), metres, in the skeleton's sensor frame::

        {"frame_id": "openni_depth_frame",
         "targets": [{"id": "cup", "position": [1.9, 0.3, 0.8], "label": "red cup"}],
         "objects": [{"id": "can", "points": [[2.0, -0.2, 0.8], ...], "label": "coke can"}]}

    ``label`` and ``frame_id`` are optional; when both ``frame_id`` and ``frame`` (the skeleton's
    frame) are known they must agree. Raises :class:`InputError` naming the bad entry.
    """
    try:
        data = json.loads(text)
    except (TypeError, json.JSONDecodeError) as err:
        raise InputError(f"objects message is not JSON ({err})") from None
    if not isinstance(data, dict):
        raise InputError('objects message: expected a JSON object {"targets": [...], "objects": [...]}')
    unknown = sorted(set(data) - {"frame_id", "targets", "objects"})
    if unknown:
        raise InputError(f"objects message: unknown key(s) {', '.join(unknown)}; expected targets, objects")
    given = data.get("frame_id")
    if given is not None and frame is not None and str(given).lstrip("/") != frame:
        raise InputError(
            f"objects message is in frame {given!r} but the skeletons are in {frame!r}; "
            f"publish candidates in the skeleton's sensor frame"
        )
    entries: list[tuple[str, np.ndarray, str | None]] = []
    for key, field_name in (("targets", "position"), ("objects", "points")):
        items = data.get(key, [])
        if not isinstance(items, list):
            raise InputError(f"objects message: {key!r} must be a list")
        for i, item in enumerate(items):
            where = f"objects message: {key}[{i}]"
            if not isinstance(item, dict) or "id" not in item or field_name not in item:
                raise InputError(f'{where}: expected {{"id": ..., "{field_name}": ...}}, got {item!r}')
            label = item.get("label")
            entries.append(
                (str(item["id"]), _points(item[field_name], where), None if label is None else str(label))
            )
    if not entries:
        return None
    return Candidates.from_objects([(i, p) for i, p, _ in entries], labels=[lab for _, _, lab in entries])


def _no_candidates_payload(gesture: PointingGesture, resolver: ResolverConfig) -> dict[str, Any]:
    g = gesture.to_dict()
    out: dict[str, Any] = {k: g[k] for k in ("person", "arm", "onset", "fired", "end", "duration", "frames")}
    out.update(
        decision="none",
        target=None,
        candidates=[],
        probability_none=1.0,
        question=None,
        ambiguous=[],
        ray=g["ray"],
        config=asdict(resolver),
        note="no candidates: give targets or objects, or publish them on the objects topic",
    )
    return out


def _timeout_payload(request: str, window: float, resolver: ResolverConfig) -> dict[str, Any]:
    return {
        "person": None,
        "arm": None,
        "onset": None,
        "fired": None,
        "end": None,
        "duration": None,
        "frames": 0,
        "decision": "none",
        "target": None,
        "candidates": [],
        "probability_none": 1.0,
        "question": None,
        "ambiguous": [],
        "ray": None,
        "config": asdict(resolver),
        "note": f"no pointing gesture within {window:g} s of the request",
        "request": request,
    }


# -- the node -----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class NodeConfig:
    """Topics, listening mode and TF conventions of a :class:`PointingNode` (module docstring).

    Topic names are ROS 2 names (``/tf``); ``None`` leaves an optional topic out. ``up`` defaults to
    the tracker's (``(0, 0, 1)`` for openni_tracker's frame). ``flush_after`` (s): an open frame is
    handed on when no TF came for this long.
    """

    domain: int = 0
    tf_topic: str = "/tf"
    resolution_topic: str = "/deixis/resolution"
    question_topic: str | None = "/deixis/question"
    request_topic: str | None = "/deixis/request"
    objects_topic: str | None = "/deixis/objects"
    answer_topic: str | None = "/deixis/answer"
    listen: Listen = "always"
    trigger: Trigger = "fired"
    tracker: str = "openni"
    mirrored: bool | None = None
    frame_prefix: str = ""
    frame_tolerance: float = 0.010
    flush_after: float = 0.05
    up: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        _check_domain(self.domain)
        if self.listen not in ("always", "request"):
            raise InputError(f"listen must be 'always' or 'request', got {self.listen!r}")
        if self.trigger not in ("fired", "final"):
            raise InputError(f"trigger must be 'fired' or 'final', got {self.trigger!r}")
        if self.listen == "request" and self.request_topic is None:
            raise InputError("listen='request' needs a request topic")
        get_tracker(self.tracker)
        if not (np.isfinite(self.flush_after) and self.flush_after > 0):
            raise InputError(f"flush_after must be a positive number of seconds, got {self.flush_after!r}")
        if self.up is not None:
            up = np.asarray(self.up, dtype=np.float64)
            if up.shape != (3,) or not np.all(np.isfinite(up)) or np.linalg.norm(up) == 0:
                raise InputError(f"up must be three finite numbers, not all zero, got {self.up!r}")
            object.__setattr__(self, "up", tuple(float(v) for v in up))

    def topics(self) -> dict[str, str]:
        """Role -> ROS 2 topic name, for the topics in use."""
        roles = {
            "tf": self.tf_topic,
            "resolution": self.resolution_topic,
            "question": self.question_topic,
            "request": self.request_topic,
            "objects": self.objects_topic,
            "answer": self.answer_topic,
        }
        return {k: v for k, v in roles.items() if v is not None}


@dataclass
class _Window:
    request: str
    length: float
    opened_wall: float
    start: float | None  # stream time; None until the first TF after the request


class PointingNode:
    """Live pointing resolution on a ROS 2 graph (module docstring).

    Parameters
    ----------
    model : PointingModel
        The error model (``load_model("NI-Elbow-Hand")``...).
    candidates : Candidates, optional
        Targets or objects in the skeleton's sensor frame; the objects topic can replace them.
    config : NodeConfig, optional
        Topics, domain, listening mode, trigger, tracker.
    gesture : GestureConfig, optional
        The recogniser (``window`` is the request window T).
    resolver : ResolverConfig, optional
        The decision rule.
    on_publish : callable, optional
        Called as ``on_publish(role, payload)`` after each publication (``role`` is
        ``"resolution"``, or ``"question"`` with the question text); errors in received messages
        are reported as ``on_publish("error", message)``.
    clock : callable, optional
        Wall clock in seconds (default :func:`time.time`, the clock of live ROS stamps).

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
    ) -> None:
        from deixis.ros.messages import String, TFMessage, dds_topic

        self.config = config if config is not None else NodeConfig()
        self.model = model
        self.resolver = resolver if resolver is not None else ResolverConfig()
        self.gesture_config = gesture if gesture is not None else GestureConfig()
        self._candidates = candidates
        self._on_publish = on_publish
        self._clock = clock
        cfg = self.config
        self._tracker: TrackerMap = get_tracker(cfg.tracker)
        up = cfg.up if cfg.up is not None else self._tracker.up
        self.up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
        self._recognizer = OnlineRecognizer(self.gesture_config, up=self.up)
        self._grouper = TFFrameGrouper(cfg.frame_tolerance)
        self._announced: set[tuple[str, str, float]] = set()
        self._last_frame: dict[str, float] = {}
        self._frame: str | None = None
        self._window: _Window | None = None
        self._last_stamp: float | None = None
        self._last_stamp_wall = 0.0
        self._last_tf_wall = -math.inf
        self._last_active = -math.inf
        self._stop = threading.Event()
        self._closed = False
        self.stats: dict[str, int] = dict.fromkeys(
            (
                "tf_messages",
                "transforms",
                "frames",
                "late_frames",
                "other_parent",
                "gestures",
                "ignored_gestures",
                "resolutions",
                "questions",
                "requests",
                "timeouts",
                "objects_updates",
                "answers",
                "adaptations",
                "bad_messages",
            ),
            0,
        )
        self._asked: tuple[PointingGesture, dict[str, Any]] | None = None
        #: The last problems with received messages (newest last).
        self.errors: deque[str] = deque(maxlen=20)

        dds = _dds()
        core = dds.core
        names = {role: dds_topic(name) for role, name in cfg.topics().items()}
        self._participant = _participant(cfg.domain)
        p = self._participant
        self._tf_reader = dds.sub.DataReader(
            p, dds.topic.Topic(p, names["tf"], TFMessage, qos=ros_qos(TF_DEPTH)), qos=ros_qos(TF_DEPTH)
        )
        qos = ros_qos(TOPIC_DEPTH)

        def reader(role: str) -> Any:
            if role not in names:
                return None
            return dds.sub.DataReader(p, dds.topic.Topic(p, names[role], String, qos=qos), qos=qos)

        def writer(role: str) -> Any:
            if role not in names:
                return None
            return dds.pub.DataWriter(p, dds.topic.Topic(p, names[role], String, qos=qos), qos=qos)

        self._request_reader = reader("request")
        self._objects_reader = reader("objects")
        self._answer_reader = reader("answer")
        self._resolution_writer = writer("resolution")
        self._question_writer = writer("question")
        self._string = String
        self._waitset = core.WaitSet(p)
        self._guard = core.GuardCondition(p)
        self._waitset.attach(self._guard)
        any_state = core.SampleState.Any | core.ViewState.Any | core.InstanceState.Any
        self._conditions = []
        for r in (self._tf_reader, self._request_reader, self._objects_reader, self._answer_reader):
            if r is not None:
                cond = core.ReadCondition(r, any_state)
                self._waitset.attach(cond)
                self._conditions.append(cond)

    # -- state --------------------------------------------------------------------------------------
    @property
    def candidates(self) -> Candidates | None:
        """The current candidates (None until some are given)."""
        return self._candidates

    def set_candidates(self, candidates: Candidates | None) -> None:
        """Replace the candidates (as an objects message does)."""
        self._candidates = candidates

    @property
    def frame(self) -> str | None:
        """The skeleton's sensor frame (the parent of the first skeleton transform), once known."""
        return self._frame

    @property
    def window_open(self) -> bool:
        """Whether a request window is open."""
        return self._window is not None

    def stream_now(self) -> float:
        """The sensor clock now (s): the newest stamp plus the wall time since it arrived."""
        now = self._clock()
        if self._last_stamp is None:
            return now
        return self._last_stamp + (now - self._last_stamp_wall)

    def wait_for_subscribers(self, timeout: float = 1.0) -> bool:
        """Block until something subscribes to the resolution topic (or ``timeout`` s); True if so."""
        w = self._resolution_writer
        return _wait_matched(
            w, lambda: int(w.get_publication_matched_status().current_count), self._participant, timeout
        )

    def wait_for_publishers(self, timeout: float = 1.0) -> bool:
        """Block until something publishes TF on the domain (or ``timeout`` s); True if so."""
        r = self._tf_reader
        return _wait_matched(
            r, lambda: int(r.get_subscription_matched_status().current_count), self._participant, timeout
        )

    # -- the loop -----------------------------------------------------------------------------------
    def request(self, payload: str = "") -> None:
        """Open a request window, as a message on the request topic does (module docstring)."""
        length = self.gesture_config.window
        try:
            data = json.loads(payload) if payload.strip() else None
        except json.JSONDecodeError:
            data = None
        if isinstance(data, dict) and "window" in data:
            w = data["window"]
            if isinstance(w, int | float) and not isinstance(w, bool) and np.isfinite(w) and w > 0:
                length = float(w)
            else:
                self._error(
                    f"request: window must be a positive number of seconds, got {w!r}; using {length:g}"
                )
        start = self.stream_now() if self._last_stamp is not None else None
        self._window = _Window(payload, length, self._clock(), start)
        self.stats["requests"] += 1

    def spin_once(self, timeout: float = 0.1) -> list[dict[str, Any]]:
        """Wait up to ``timeout`` s for messages, handle everything received; returns what was published.

        Blocks in a WaitSet (no busy loop); returns early when data arrives or :meth:`stop` is called.
        """
        self._check_open()
        published: list[dict[str, Any]] = []
        wait = max(0.0, float(timeout))
        if self._grouper.open_users():
            wait = min(wait, self.config.flush_after)
        if wait > 0:
            self._waitset.wait(_ns(wait))
        self._guard.take()
        while True:
            n = 0
            if self._request_reader is not None:
                for sample in self._request_reader.take(N=TOPIC_DEPTH):
                    n += 1
                    if hasattr(sample, "data"):
                        self.request(str(sample.data))
            if self._objects_reader is not None:
                for sample in self._objects_reader.take(N=TOPIC_DEPTH):
                    n += 1
                    if hasattr(sample, "data"):
                        self._objects_in(str(sample.data))
            if self._answer_reader is not None:
                for sample in self._answer_reader.take(N=TOPIC_DEPTH):
                    n += 1
                    if hasattr(sample, "data"):
                        published += self.answer(str(sample.data))
            for sample in self._tf_reader.take(N=TF_DEPTH):
                n += 1
                if hasattr(sample, "transforms"):
                    published += self._tf_in(sample)
            if n == 0:
                break
        published += self._housekeeping()
        return published

    def spin(self, duration: float | None = None) -> int:
        """Run :meth:`spin_once` for ``duration`` seconds (None: until :meth:`stop`); returns the number
        of resolutions published. A :meth:`stop` that comes before the call makes it return at once."""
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
        """End every hold now (the input is over) and publish the gestures not yet published."""
        self._check_open()
        out: list[dict[str, Any]] = []
        for frame in self._grouper.flush():
            out += self._frame_in(frame)
        for g in self._recognizer.flush():
            out += self._final_gesture(g)
        return out

    def close(self) -> None:
        """Leave the DDS domain (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        for cond in self._conditions:
            self._waitset.detach(cond)
        self._waitset.detach(self._guard)
        self._conditions = []
        # Dropping the participant deletes every entity it owns.
        self._participant = None
        self._tf_reader = self._request_reader = self._objects_reader = None
        self._resolution_writer = self._question_writer = None
        self._waitset = self._guard = None

    def __enter__(self) -> PointingNode:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()

    # -- internals ----------------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise InputError("the node is closed")

    def _error(self, message: str) -> None:
        self.stats["bad_messages"] += 1
        self.errors.append(message)
        if self._on_publish is not None:
            self._on_publish("error", message)

    def _objects_in(self, text: str) -> None:
        try:
            cands = candidates_from_json(text, self._frame)
        except InputError as err:
            self._error(str(err))
            return
        self._candidates = cands
        self.stats["objects_updates"] += 1

    def _tf_in(self, msg: Any) -> list[dict[str, Any]]:
        from deixis.ros.messages import ns_from_time

        cfg = self.config
        self.stats["tf_messages"] += 1
        self._last_tf_wall = self._clock()
        touched: dict[str, None] = {}
        frames: list[GroupedFrame] = []
        for tfs in msg.transforms:
            hit = tf_skeleton_joint(
                str(tfs.child_frame_id), self._tracker, mirrored=cfg.mirrored, prefix=cfg.frame_prefix
            )
            if hit is None:
                continue
            user, joint = hit
            parent = str(tfs.header.frame_id).lstrip("/")
            if self._frame is None:
                self._frame = parent
            elif parent != self._frame:
                self.stats["other_parent"] += 1
                continue
            self.stats["transforms"] += 1
            t_ns = ns_from_time(tfs.header.stamp)
            t = t_ns * 1e-9 if t_ns > 0 else self._clock()
            tr = tfs.transform.translation
            closed = self._grouper.add(t, user, joint, (float(tr.x), float(tr.y), float(tr.z)))
            if closed is not None:
                frames.append(closed)
            touched[user] = None
        for user in touched:
            if self._grouper.complete(user):
                frames += self._grouper.flush(user)
        out: list[dict[str, Any]] = []
        for frame in frames:
            out += self._frame_in(frame)
        return out

    def _frame_in(self, frame: GroupedFrame) -> list[dict[str, Any]]:
        t, user, joints = frame
        last = self._last_frame.get(user)
        if last is not None and t <= last:
            self.stats["late_frames"] += 1
            return []
        self._last_frame[user] = t
        if self._last_stamp is None or t >= self._last_stamp:
            self._last_stamp = t
            self._last_stamp_wall = self._clock()
        self.stats["frames"] += 1
        if self._window is not None and self._window.start is None:
            self._window.start = t
        pose = Pose({j: np.asarray(xyz, dtype=np.float64) for j, xyz in joints.items()}, up=self.up)
        out: list[dict[str, Any]] = []
        rec = self._recognizer
        finals = rec.update(t, user, pose)
        holding = rec.holding(user)
        if holding:
            self._last_active = t
        if self.config.trigger == "fired":
            for g in holding:
                key = (g.person, g.arm, float(g.onset))
                if key not in self._announced:
                    self._announced.add(key)
                    out += self._gesture(g)
        for g in finals:
            out += self._final_gesture(g)
        return out

    def _final_gesture(self, g: PointingGesture) -> list[dict[str, Any]]:
        key = (g.person, g.arm, float(g.onset))
        if self.config.trigger == "fired" and key in self._announced:
            self._announced.discard(key)
            return []
        return self._gesture(g)

    def answer(self, text: str) -> list[dict[str, Any]]:
        """The person answered the last question: ``text`` is the chosen candidate's id (or JSON
        ``{"target": id}``). Publishes that gesture's resolution again as ``unique`` with
        ``"answered": true``, and, when the model can learn from a labelled gesture (it has
        ``update(pose, target, arm=)``, as :class:`~deixis.model.adaptive.AdaptiveErrorModel` does),
        teaches it the person's pointing (``"adapted"``). Returns what was published."""
        choice = text.strip()
        if choice.startswith("{"):
            try:
                data = json.loads(choice)
                choice = str(data["target"]).strip()
            except (ValueError, KeyError, TypeError):
                self._error(f'answer: expected a candidate id or {{"target": id}}, got {text[:60]!r}')
                return []
        pending = self._asked
        if pending is None:
            self._error(f"answer {choice!r}: no question is waiting for an answer")
            return []
        gesture, payload = pending
        positions = {c["id"]: c.get("position") for c in payload.get("candidates", [])}
        if choice not in positions:
            self._error(f"answer {choice!r}: not one of the candidates asked about ({', '.join(positions)})")
            return []
        self._asked = None
        adapted = False
        update = getattr(self.model, "update", None)
        if callable(update) and positions[choice] is not None:
            adapted = bool(update(gesture.pose, np.asarray(positions[choice]), arm=gesture.arm))
            self.stats["adaptations"] += int(adapted)
        self.stats["answers"] += 1
        answered = {**payload, "decision": "unique", "target": choice, "answered": True, "adapted": adapted}
        text_out = json.dumps(answered, allow_nan=False)
        self._resolution_writer.write(self._string(data=text_out))
        if self._on_publish is not None:
            self._on_publish("resolution", answered)
        return [answered]

    def _gesture(self, g: PointingGesture) -> list[dict[str, Any]]:
        from deixis.gesture.pipeline import resolve_gesture

        self.stats["gestures"] += 1
        w = self._window
        request: str | None = None
        if w is not None and w.start is not None and w.start <= g.fired < w.start + w.length:
            request = w.request
            self._window = None
        elif self.config.listen == "request":
            self.stats["ignored_gestures"] += 1
            return []
        if self._candidates is None:
            payload = _no_candidates_payload(g, self.resolver)
        else:
            payload = resolve_gesture(g, self.model, self._candidates, config=self.resolver).to_dict()
        if request is not None:
            payload["request"] = request
        if payload.get("decision") == "ambiguous":
            self._asked = (g, payload)
        return self._publish(payload)

    def _publish(self, payload: dict[str, Any]) -> list[dict[str, Any]]:
        text = json.dumps(payload, allow_nan=False)
        self._resolution_writer.write(self._string(data=text))
        self.stats["resolutions"] += 1
        if self._on_publish is not None:
            self._on_publish("resolution", payload)
        question = payload.get("question")
        if question and self._question_writer is not None:
            self._question_writer.write(self._string(data=str(question)))
            self.stats["questions"] += 1
            if self._on_publish is not None:
                self._on_publish("question", str(question))
        return [payload]

    def _housekeeping(self) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        wall = self._clock()
        idle = wall - self._last_tf_wall
        if self._grouper.open_users() and idle >= self.config.flush_after:
            for frame in self._grouper.flush():
                out += self._frame_in(frame)
        cfg = self.gesture_config
        if self._last_stamp is not None and idle > cfg.max_gap:
            # Nobody is being tracked: let time pass so that ended holds become final.
            for g in self._recognizer.update_frame(self.stream_now(), {}):
                out += self._final_gesture(g)
        w = self._window
        if w is not None:
            if w.start is None:
                expired = wall - w.opened_wall >= w.length
            else:
                now = self.stream_now()
                expired = now >= w.start + w.length
                if expired and self.config.trigger == "final":
                    # A hold that fired inside the window is only final later: wait for it.
                    finality = cfg.merge_gap + cfg.hold_time + cfg.max_gap
                    expired = not self._recognizer.active() and now - self._last_active > finality
            if expired:
                self._window = None
                self.stats["timeouts"] += 1
                out += self._publish(_timeout_payload(w.request, w.length, self.resolver))
        return out


# -- test and replay helpers --------------------------------------------------------------------------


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
        dds = _dds()
        self.names: Literal["openni", "deixis"] = names
        self.mirrored = mirrored
        self._participant = _participant(domain)
        qos = ros_qos(TF_DEPTH)
        topic_obj = dds.topic.Topic(self._participant, dds_topic(topic), TFMessage, qos=qos)
        self._writer = dds.pub.DataWriter(self._participant, topic_obj, qos=qos)

    def wait_for_subscribers(self, timeout: float = 1.0) -> bool:
        """Block until a TF reader matched (or ``timeout`` s); True if so."""
        w = self._writer
        return _wait_matched(
            w, lambda: int(w.get_publication_matched_status().current_count), self._participant, timeout
        )

    def messages(
        self,
        time_s: float,
        people: Mapping[str, Pose | Mapping[Joint | str, ArrayLike]],
        frame: str,
        *,
        per_joint: bool = False,
        joint_spacing: float = 1e-4,
    ) -> list[Any]:
        """The TFMessages of one frame: one per joint (``per_joint``, stamps ``joint_spacing`` apart,
        as openni_tracker sends them) or one with every transform."""
        from deixis.ros.messages import Header, TFMessage, Transform, TransformStamped, Vector3, time_from_ns

        out: list[Any] = []
        batch: list[Any] = []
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
                tf = TransformStamped(
                    header=Header(stamp=time_from_ns(round(t * 1e9)), frame_id=frame),
                    child_frame_id=f"{name}_{person}",
                    transform=Transform(translation=Vector3(float(p[0]), float(p[1]), float(p[2]))),
                )
                if per_joint:
                    out.append(TFMessage(transforms=[tf]))
                else:
                    batch.append(tf)
        if batch:
            out.append(TFMessage(transforms=batch))
        return out

    def publish(
        self,
        time_s: float,
        people: Mapping[str, Pose | Mapping[Joint | str, ArrayLike]],
        frame: str,
        *,
        per_joint: bool = False,
        joint_spacing: float = 1e-4,
    ) -> int:
        """Publish one frame (see :meth:`messages`); returns the number of messages written."""
        msgs = self.messages(time_s, people, frame, per_joint=per_joint, joint_spacing=joint_spacing)
        for m in msgs:
            self._writer.write(m)
        return len(msgs)

    def close(self) -> None:
        """Leave the domain."""
        self._writer = None
        self._participant = None

    def __enter__(self) -> TFPublisher:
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


class StringWriter:
    """A ``std_msgs/msg/String`` publisher (requests, objects) with ROS 2's default QoS."""

    def __init__(self, domain: int, topic: str) -> None:
        from deixis.ros.messages import String, dds_topic

        dds = _dds()
        self._participant = _participant(domain)
        qos = ros_qos(TOPIC_DEPTH)
        self._string = String
        self._writer = dds.pub.DataWriter(
            self._participant, dds.topic.Topic(self._participant, dds_topic(topic), String, qos=qos), qos=qos
        )

    def wait_for_subscribers(self, timeout: float = 1.0) -> bool:
        """Block until a reader matched (or ``timeout`` s); True if so (volatile topics drop earlier data)."""
        w = self._writer
        return _wait_matched(
            w, lambda: int(w.get_publication_matched_status().current_count), self._participant, timeout
        )

    def publish(self, text: str | Mapping[str, Any]) -> None:
        """Publish ``text`` (a mapping is sent as JSON)."""
        data = text if isinstance(text, str) else json.dumps(dict(text), allow_nan=False)
        self._writer.write(self._string(data=data))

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
    ``(topic, payload)`` pairs: the JSON object, or ``{"data": text}`` for text that is not one.
    """

    def __init__(self, domain: int, topics: str | Iterable[str] = "/deixis/resolution") -> None:
        from deixis.ros.messages import String, dds_topic

        dds = _dds()
        core = dds.core
        self.topics = (topics,) if isinstance(topics, str) else tuple(topics)
        if not self.topics:
            raise InputError("listen to at least one topic")
        self._participant = _participant(domain)
        qos = ros_qos(TOPIC_DEPTH)
        self._readers = [
            dds.sub.DataReader(
                self._participant, dds.topic.Topic(self._participant, dds_topic(t), String, qos=qos), qos=qos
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

            if not _wait_matched(r, count, self._participant, max(0.0, deadline - time.monotonic())):
                return False
        return True

    def receive(self, timeout: float = 1.0) -> list[tuple[str, Any]]:
        """Wait up to ``timeout`` s for messages; returns every ``(topic, payload)`` received."""
        out = self._take()
        if out or timeout <= 0:
            return out
        self._waitset.wait(_ns(timeout))
        return self._take()

    def _take(self) -> list[tuple[str, Any]]:
        out: list[tuple[str, Any]] = []
        for topic, r in zip(self.topics, self._readers, strict=True):
            for sample in r.take(N=TOPIC_DEPTH):
                if not hasattr(sample, "data"):
                    continue
                text = str(sample.data)
                try:
                    payload = json.loads(text)
                except json.JSONDecodeError:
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
