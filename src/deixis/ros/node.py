"""A deixis node on a ROS 2 graph over Cyclone DDS: skeleton TF in, resolved pointing targets out.

:class:`PointingNode` is a thin transport around a :class:`~deixis.ros.session.PointingSession`
(which holds all the logic: grouping, windows, triggers, answers, the checks of malformed input).
It joins a DDS domain as ROS 2 nodes do (no ROS 2 installation needed; see
:mod:`deixis.ros.messages` for the wire mapping), turns what its readers take into session input
events and writes the session's outputs:

``/tf`` (``tf2_msgs/msg/TFMessage``)
    Skeleton frames as ``openni_tracker`` broadcasts them: child frames ``<joint>_<user>``
    (``head_1``, ``left_hand_1``...) relative to one sensor frame (``openni_depth_frame``), one
    transform per message or many.
``/deixis/request`` (``std_msgs/msg/String``, optional)
    The paper's request (Sec. 3.2): opens a window of ``T`` seconds in which the first gesture is
    answered.
``/deixis/objects`` (``std_msgs/msg/String``, optional)
    A perception node's candidates as JSON (:func:`~deixis.ros.session.candidates_from_json`),
    replacing the current ones.
``/deixis/answer`` (``std_msgs/msg/String``, optional)
    The person's answer to the last question: a candidate id or ``{"target": id}``.
``/deixis/resolution`` (``std_msgs/msg/String``)
    One JSON object per gesture: :meth:`deixis.gesture.GestureResolution.to_dict`, the same dict
    as ``deixis resolve --skeleton REC --json`` prints.
``/deixis/question`` (``std_msgs/msg/String``, optional)
    The clarification question when a gesture is ambiguous (paper Sec. 5).

QoS as ROS 2's defaults: reliable, volatile, keep-last 10 on every topic, keep-last 100 on ``/tf``
(tf2's listener and broadcaster), XCDR1 (plain CDR) data representation. :class:`PointingNode` never
busy-waits: :meth:`PointingNode.spin_once` blocks in a DDS WaitSet on read conditions of its readers
and a guard condition that :meth:`PointingNode.stop` triggers from any thread. Samples are taken one
at a time (:func:`~deixis.ros.dds.take_samples`), so one that does not deserialise is rejected on
its own. No message stops the node: see :mod:`deixis.ros.session` for what is rejected and how it is
counted and reported.
"""

from __future__ import annotations

import contextlib
import json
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
from deixis.ros.dds import (
    TF_DEPTH,
    TOPIC_DEPTH,
    Undecodable,
    check_domain,
    dds,
    ns_from_seconds,
    participant,
    ros_qos,
    take_samples,
    wait_matched,
)
from deixis.ros.session import (
    AnswerReceived,
    Asked,
    Input,
    ObjectsReceived,
    Output,
    PointingSession,
    RequestReceived,
    Resolved,
    SessionConfig,
    TFReceived,
    TFSample,
    Topic,
    UndecodableReceived,
    Warned,
)

if TYPE_CHECKING:
    from deixis.model.base import PointingModel

__all__ = ["NodeConfig", "PointingNode"]


@dataclass(frozen=True)
class NodeConfig(SessionConfig):
    """A :class:`~deixis.ros.session.SessionConfig` plus the DDS domain and the topics of a
    :class:`PointingNode`. Topic names are ROS 2 names (``/tf``); ``None`` leaves an optional topic out.
    """

    domain: int = 0
    tf_topic: str = "/tf"
    resolution_topic: str = "/deixis/resolution"
    question_topic: str | None = "/deixis/question"
    request_topic: str | None = "/deixis/request"
    objects_topic: str | None = "/deixis/objects"
    answer_topic: str | None = "/deixis/answer"

    def __post_init__(self) -> None:
        check_domain(self.domain)
        super().__post_init__()
        if self.listen == "request" and self.request_topic is None:
            raise InputError("listen='request' needs a request topic")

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


_TEXT_EVENTS: dict[Topic, Callable[[str], Input]] = {
    "request": RequestReceived,
    "objects": ObjectsReceived,
    "answer": AnswerReceived,
}


def _tf_event(msg: Any) -> TFReceived:
    """A :class:`~deixis.ros.messages.TFMessage` as a session event (plain values, not yet checked)."""
    out = []
    for tfs in msg.transforms:
        tr, rot, stamp = tfs.transform.translation, tfs.transform.rotation, tfs.header.stamp
        out.append(
            TFSample(
                parent=str(tfs.header.frame_id),
                child=str(tfs.child_frame_id),
                sec=int(stamp.sec),
                nanosec=int(stamp.nanosec),
                translation=(float(tr.x), float(tr.y), float(tr.z)),
                rotation=(float(rot.x), float(rot.y), float(rot.z), float(rot.w)),
            )
        )
    return TFReceived(tuple(out))


class PointingNode:
    """Live pointing resolution on a ROS 2 graph (module docstring): a session behind DDS readers and
    writers.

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
        ``on_publish("error", message)``, rate-limited (:mod:`deixis.ros.session`).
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
        #: The state machine; everything but the transport.
        self.session = PointingSession(
            model, candidates, clock=clock, config=self.config, gesture=gesture, resolver=resolver
        )
        self._on_publish = on_publish
        self._stop = threading.Event()
        self._closed = False

        m = dds()
        core = m.core
        names = {role: dds_topic(name) for role, name in self.config.topics().items()}
        self._participant = participant(self.config.domain)
        p = self._participant
        tf_qos = ros_qos(TF_DEPTH)
        tf_topic = m.topic.Topic(p, names["tf"], TFMessage, qos=tf_qos)
        self._tf_reader = m.sub.DataReader(p, tf_topic, qos=tf_qos)
        qos = ros_qos(TOPIC_DEPTH)

        def reader(role: str) -> Any:
            return m.sub.DataReader(p, m.topic.Topic(p, names[role], String, qos=qos), qos=qos)

        def writer(role: str) -> Any:
            if role not in names:
                return None
            return m.pub.DataWriter(p, m.topic.Topic(p, names[role], String, qos=qos), qos=qos)

        #: (role, reader) of the String inputs, taken in this order before TF.
        self._text_readers: list[tuple[Topic, Any]] = [
            (role, reader(role)) for role in _TEXT_EVENTS if role in names
        ]
        self._resolution_writer = writer("resolution")
        self._question_writer = writer("question")
        self._string = String
        self._waitset = core.WaitSet(p)
        self._guard = core.GuardCondition(p)
        self._waitset.attach(self._guard)
        any_state = core.SampleState.Any | core.ViewState.Any | core.InstanceState.Any
        self._conditions = []
        for r in (self._tf_reader, *(r for _, r in self._text_readers)):
            cond = core.ReadCondition(r, any_state)
            self._waitset.attach(cond)
            self._conditions.append(cond)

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
        """The session's counters (:class:`~deixis.ros.session.PointingSession`)."""
        return self.session.stats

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
        """The person answered the last question, as a message on the answer topic does: ``text`` is
        the chosen candidate's id (or JSON ``{"target": id}``). Returns what was published."""
        self._check_open()
        return self._emit(self.session.handle(AnswerReceived(text)))

    def spin_once(self, timeout: float = 0.1) -> list[dict[str, Any]]:
        """Wait up to ``timeout`` s for messages, handle everything received; returns the resolutions
        published.

        Blocks in a WaitSet (no busy loop); returns early when data arrives or :meth:`stop` is called.
        """
        self._check_open()
        published: list[dict[str, Any]] = []
        wait = max(0.0, float(timeout))
        limit = self.session.tick_within()
        if limit is not None:
            wait = min(wait, limit)
        if wait > 0:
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
            for sample in take_samples(self._tf_reader, TF_DEPTH):
                n += 1
                if isinstance(sample, Undecodable):
                    event = UndecodableReceived("tf", sample.detail)
                else:
                    event = _tf_event(sample)
                published += self._emit(self.session.handle(event))
            if n == 0:
                break
        published += self._emit(self.session.tick())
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
        return self._emit(self.session.flush())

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
        self._tf_reader = None
        self._text_readers = []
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

    def _emit(self, outputs: list[Output]) -> list[dict[str, Any]]:
        """Write the session's outputs; returns the resolutions' payloads."""
        published: list[dict[str, Any]] = []
        for item in outputs:
            if isinstance(item, Resolved):
                self._resolution_writer.write(self._string(data=json.dumps(item.payload, allow_nan=False)))
                published.append(item.payload)
                if self._on_publish is not None:
                    self._on_publish("resolution", item.payload)
            elif isinstance(item, Asked):
                if self._question_writer is not None:
                    self._question_writer.write(self._string(data=item.question))
                    if self._on_publish is not None:
                        self._on_publish("question", item.question)
            elif isinstance(item, Warned) and self._on_publish is not None:
                self._on_publish("error", item.message)
        return published
