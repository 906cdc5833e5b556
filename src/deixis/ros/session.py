"""The pointing session: the node's whole logic as a pure state machine, without DDS (beyond the paper).

:class:`PointingSession` takes typed input events, returns typed output events, and reads time only
from the clock it is given; :class:`~deixis.ros.node.PointingNode` is the thin transport around it
(DDS readers, writers and a WaitSet), and the tests drive the session directly.

Inputs (:meth:`PointingSession.handle`)
    :class:`TFReceived` (one ``tf2_msgs/TFMessage``, its transforms as :class:`TFSample`),
    :class:`RequestReceived`, :class:`ObjectsReceived`, :class:`AnswerReceived` (the text of a
    ``std_msgs/String``), :class:`UndecodableReceived` (a sample the transport could not decode).
    :meth:`PointingSession.tick` lets time pass (housekeeping); :meth:`PointingSession.flush` ends
    the input.
Outputs
    :class:`Resolved` (a JSON-able resolution for ``/deixis/resolution``), :class:`Asked` (the
    clarification question for ``/deixis/question``), :class:`Warned` (a rejected input, rate-limited).

What happens, in order of arrival
    Skeleton transforms (child frames ``<joint>_<user>`` read through the tracker map, after an
    optional ``frame_prefix``) are grouped into per-user frames with the bag reader's rule
    (:class:`~deixis.skeleton.readers.rosbag.TFFrameGrouper`). A frame is handed on as soon as it
    holds every joint the user had before, or after ``flush_after`` seconds without TF. Transforms
    relative to another parent than the first seen are skipped (``stats["other_parent"]``), as are
    frames older than the user's last (``stats["late_frames"]``). Each frame goes to the paper's
    online recogniser (Sec. 3.2). With ``trigger="fired"`` a gesture is resolved (Sec. 5) when its
    hold is established, fused over the hold so far; with ``"final"`` when the recogniser returns it
    (``merge_gap`` after the hold ends), fused over the whole hold, exactly as ``deixis resolve
    --skeleton`` computes it.

    A request opens a window of ``T`` seconds (``GestureConfig.window``; ``{"window": 10}`` sets
    another) in which the first gesture is answered and tagged ``"request"``; with
    ``listen="request"`` only such gestures are answered. A window that closes without one gives a
    ``decision: "none"`` resolution. An ambiguous gesture waits for an answer naming one of the
    candidates asked about; the answer republishes it as ``unique`` and teaches a model that can learn
    (``update(pose, target, arm=)``).

Time
    Gestures are timed by the TF stamps (the sensor's clock), never by arrival. A request's window
    starts at the newest stamp, extrapolated by the session clock since it arrived (before any TF: at
    the first stamp received after the request). Zero stamps are replaced by the clock.

Malformed input never raises: it is counted in ``stats["bad_messages"]`` and in
``rejected[topic][reason]``, kept (clipped) in ``errors``, and reported as a :class:`Warned` at most
once per ``warn_interval`` seconds for each topic and reason (the next one says how many were
suppressed). Its text is quoted clipped (``repr`` of the first 60 characters), so a warning is one
short line whatever arrived. The checks, per topic:

``tf`` (each skeleton transform; other child frames are not looked at)
    ``non-finite`` (NaN or infinity in translation or rotation), ``out of range`` (a translation
    component beyond ``max_distance`` metres), ``bad rotation`` (``| |q|^2 - 1 | > 0.01``: zero and
    unnormalised quaternions, tf2's own rule), ``bad stamp`` (negative, or nanoseconds beyond 1e9),
    ``future stamp`` (more than ``max_future`` seconds ahead of the clock), ``bad frame`` (an empty
    parent frame).
``request``, ``objects``, ``answer``
    ``too large`` (over ``max_bytes``; ``max_objects_bytes`` for objects; or text that is not
    valid Unicode), ``bad JSON`` (invalid, nested deeper than ``max_depth``, or a number beyond the
    float range), ``invalid`` (wrong JSON types or values: the message names the entry). Requests:
    a payload starting with ``{`` must be a JSON object; other text is a plain request (a bad
    ``window`` is reported and the default used). Objects: ``other frame`` (``frame_id`` differs from
    the skeletons'; objects that arrive before the first TF are held until the frame is known, then
    used if it matches and dropped otherwise). Answers: ``no question`` (none is waiting), ``not
    asked`` (not one of the ids asked about).
any topic
    ``undecodable``: the transport could not deserialise the sample (e.g. a string that is not UTF-8).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, Literal, TypeAlias

import numpy as np

from deixis.errors import DataFormatError, DeixisError, InputError
from deixis.gesture.recognizer import GestureConfig, OnlineRecognizer, PointingGesture
from deixis.parsing import loads_json
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.skeleton.pose import Pose
from deixis.skeleton.readers.rosbag import GroupedFrame, TFFrameGrouper, tf_skeleton_joint
from deixis.skeleton.trackers import TrackerMap, get_tracker

if TYPE_CHECKING:
    from deixis.model.base import PointingModel

__all__ = [
    "MAX_BYTES",
    "MAX_DEPTH",
    "MAX_DISTANCE",
    "MAX_OBJECTS_BYTES",
    "AnswerReceived",
    "Asked",
    "Input",
    "ObjectsMessage",
    "ObjectsReceived",
    "Output",
    "PointingSession",
    "Reason",
    "RequestReceived",
    "Resolved",
    "SessionConfig",
    "TFReceived",
    "TFSample",
    "Topic",
    "UndecodableReceived",
    "Warned",
    "candidates_from_json",
    "parse_objects",
]

Listen = Literal["always", "request"]
Trigger = Literal["fired", "final"]
#: The input topics, by role (their ROS 2 names are the node's business).
Topic = Literal["tf", "request", "objects", "answer"]
#: Why an input was rejected (the module docstring lists them per topic).
Reason = Literal[
    "non-finite",
    "out of range",
    "bad rotation",
    "bad stamp",
    "future stamp",
    "bad frame",
    "too large",
    "bad JSON",
    "invalid",
    "other frame",
    "no question",
    "not asked",
    "undecodable",
]

#: Nesting limit of JSON payloads (an objects message needs 5: ``{"objects": [{"points": [[x, y, z]]}]}``).
MAX_DEPTH = 8
#: Byte limit of request and answer payloads.
MAX_BYTES = 1 << 16
#: Byte limit of objects payloads (16 MiB: some 400k points as JSON).
MAX_OBJECTS_BYTES = 1 << 24
#: Coordinates (TF translations, candidates) farther than this from the frame's origin are refused (m).
MAX_DISTANCE = 1000.0
_MAX_ID = 256  # characters of a candidate id
_MAX_LABEL = 1024  # characters of a label
_EXCERPT = 60  # characters of a payload quoted in a warning
_MAX_MESSAGE = 400  # characters of one warning


# -- events -------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class TFSample:
    """One ``geometry_msgs/TransformStamped`` as it arrived: not validated (the session checks it).

    ``translation`` (m) and ``rotation`` (quaternion ``x, y, z, w``) place ``child`` in ``parent``;
    the stamp is ``builtin_interfaces/Time``'s ``sec`` and ``nanosec``.
    """

    parent: str
    child: str
    sec: int
    nanosec: int
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True, slots=True)
class TFReceived:
    """One TF message (``tf2_msgs/TFMessage``)."""

    transforms: tuple[TFSample, ...]


@dataclass(frozen=True, slots=True)
class RequestReceived:
    """The text of a request (``std_msgs/String`` on the request topic)."""

    text: str


@dataclass(frozen=True, slots=True)
class ObjectsReceived:
    """The text of an objects message (JSON; :func:`parse_objects`)."""

    text: str


@dataclass(frozen=True, slots=True)
class AnswerReceived:
    """The text of an answer: a candidate id or ``{"target": id}``."""

    text: str


@dataclass(frozen=True, slots=True)
class UndecodableReceived:
    """A sample on ``topic`` that the transport could not deserialise; ``detail`` says why."""

    topic: Topic
    detail: str


Input: TypeAlias = TFReceived | RequestReceived | ObjectsReceived | AnswerReceived | UndecodableReceived


@dataclass(frozen=True, slots=True, eq=False)
class Resolved:
    """A resolution to publish: :meth:`deixis.gesture.GestureResolution.to_dict` (plus ``request``,
    or ``answered`` and ``adapted`` after an answer), or a ``decision: "none"`` for an expired window."""

    payload: dict[str, Any]


@dataclass(frozen=True, slots=True, eq=False)
class Asked:
    """The clarification question of an ambiguous resolution (published after it)."""

    question: str
    payload: dict[str, Any]


@dataclass(frozen=True, slots=True)
class Warned:
    """An input was rejected: one short line (clipped), at most one per ``warn_interval`` per key."""

    topic: Topic
    reason: Reason
    message: str


Output: TypeAlias = Resolved | Asked | Warned


# -- configuration ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SessionConfig:
    """Listening mode, trigger, TF conventions and input limits of a :class:`PointingSession`.

    ``up`` defaults to the tracker's (``(0, 0, 1)`` for openni_tracker's frame). ``flush_after``
    (s): an open frame is handed on when no TF came for this long. The limits are explained in the
    module docstring; ``max_future=None`` accepts any stamp.
    """

    listen: Listen = "always"
    trigger: Trigger = "fired"
    tracker: str = "openni"
    mirrored: bool | None = None
    frame_prefix: str = ""
    frame_tolerance: float = 0.010
    flush_after: float = 0.05
    up: tuple[float, float, float] | None = None
    max_bytes: int = MAX_BYTES
    max_objects_bytes: int = MAX_OBJECTS_BYTES
    max_depth: int = MAX_DEPTH
    max_distance: float = MAX_DISTANCE
    max_future: float | None = 60.0
    warn_interval: float = 10.0

    def __post_init__(self) -> None:
        if self.listen not in ("always", "request"):
            raise InputError(f"listen must be 'always' or 'request', got {self.listen!r}")
        if self.trigger not in ("fired", "final"):
            raise InputError(f"trigger must be 'fired' or 'final', got {self.trigger!r}")
        get_tracker(self.tracker)
        if not (np.isfinite(self.flush_after) and self.flush_after > 0):
            raise InputError(f"flush_after must be a positive number of seconds, got {self.flush_after!r}")
        if self.up is not None:
            up = np.asarray(self.up, dtype=np.float64)
            if up.shape != (3,) or not np.all(np.isfinite(up)) or np.linalg.norm(up) == 0:
                raise InputError(f"up must be three finite numbers, not all zero, got {self.up!r}")
            object.__setattr__(self, "up", tuple(float(v) for v in up))
        for name in ("max_bytes", "max_objects_bytes", "max_depth"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"{name} must be a positive whole number, got {value!r}")
        if not (math.isfinite(self.max_distance) and self.max_distance > 0):
            raise InputError(f"max_distance must be a positive number of metres, got {self.max_distance!r}")
        if self.max_future is not None and not (math.isfinite(self.max_future) and self.max_future >= 0):
            raise InputError(f"max_future must be a number of seconds >= 0 or None, got {self.max_future!r}")
        if not (math.isfinite(self.warn_interval) and self.warn_interval >= 0):
            raise InputError(f"warn_interval must be a number of seconds >= 0, got {self.warn_interval!r}")


# -- objects messages -----------------------------------------------------------------------------------


def _excerpt(text: str, limit: int = _EXCERPT) -> str:
    """``text`` quoted as Python does (newlines and control characters escaped), clipped to ``limit``."""
    if len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}... ({len(text)} characters)"


def _clip(message: str) -> str:
    return message if len(message) <= _MAX_MESSAGE else message[: _MAX_MESSAGE - 3] + "..."


def _json_excerpt(value: Any) -> str:
    """A parsed JSON value, clipped (depth is bounded by the parser, so ``repr`` is safe)."""
    return _excerpt(value if isinstance(value, str) else repr(value))


def _text(value: Any, where: str, limit: int, *, ids: bool = False) -> str:
    """``value`` as a string a resolution can carry: a JSON string of valid Unicode; ``ids`` also
    takes whole numbers and refuses the empty string."""
    if ids and isinstance(value, int) and not isinstance(value, bool):
        value = str(value)
    if not isinstance(value, str):
        raise InputError(f"{where}: expected a string, got {_json_excerpt(value)}")
    if len(value) > limit or (ids and not value):
        raise InputError(f"{where}: expected 1 to {limit} characters, got {len(value)}")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        raise InputError(f"{where}: {_excerpt(value)} is not valid Unicode (a lone surrogate)") from None
    return value


def _points(value: Any, where: str, max_distance: float) -> np.ndarray:
    """``[x, y, z]`` or ``[[x, y, z], ...]`` of JSON numbers (not booleans, not strings)."""
    rows = value if isinstance(value, list) and value and isinstance(value[0], list) else [value]
    for row in rows:
        if not (
            isinstance(row, list)
            and len(row) == 3
            and all(isinstance(c, int | float) and not isinstance(c, bool) for c in row)
        ):
            raise InputError(
                f"{where}: expected numbers [x, y, z] or [[x, y, z], ...] (3 per point), "
                f"got {_json_excerpt(value)}"
            )
    arr = np.array([[float(c) for c in row] for row in rows], dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{where}: coordinates must be finite numbers")
    if np.max(np.abs(arr)) > max_distance:
        raise InputError(f"{where}: a coordinate is more than {max_distance:g} m from the frame's origin")
    return arr


@dataclass(frozen=True)
class ObjectsMessage:
    """A parsed objects message: its ``frame_id`` (None if it names none) and its candidates (None
    when it lists none, which clears them)."""

    frame_id: str | None
    candidates: Candidates | None = field(repr=False)


def parse_objects(
    text: str, *, max_depth: int = MAX_DEPTH, max_distance: float = MAX_DISTANCE
) -> ObjectsMessage:
    """Parse a ``/deixis/objects`` payload (see :func:`candidates_from_json` for the format).

    Raises :class:`~deixis.errors.DataFormatError` when it is not JSON within the limits (depth,
    number range), :class:`~deixis.errors.InputError` naming the entry for wrong types or values.
    """
    data = loads_json(text, source="objects message", max_depth=max_depth)
    if not isinstance(data, dict):
        raise InputError('objects message: expected a JSON object {"targets": [...], "objects": [...]}')
    unknown = sorted(set(data) - {"frame_id", "targets", "objects"})
    if unknown:
        keys = ", ".join(_excerpt(k, 30) for k in unknown[:5])
        raise InputError(f"objects message: unknown key(s) {keys}; expected frame_id, targets, objects")
    given = data.get("frame_id")
    frame_id = None if given is None else _text(given, "objects message: frame_id", _MAX_ID).lstrip("/")
    entries: list[tuple[str, np.ndarray, str | None]] = []
    for key, field_name in (("targets", "position"), ("objects", "points")):
        items = data.get(key, [])
        if not isinstance(items, list):
            raise InputError(f"objects message: {key!r} must be a list, got {_json_excerpt(items)}")
        for i, item in enumerate(items):
            where = f"objects message: {key}[{i}]"
            if not isinstance(item, dict) or "id" not in item or field_name not in item:
                raise InputError(
                    f'{where}: expected {{"id": ..., "{field_name}": ...}}, got {_json_excerpt(item)}'
                )
            label = item.get("label")
            entries.append(
                (
                    _text(item["id"], f"{where}: id", _MAX_ID, ids=True),
                    _points(item[field_name], where, max_distance),
                    None if label is None else _text(label, f"{where}: label", _MAX_LABEL),
                )
            )
    if not entries:
        return ObjectsMessage(frame_id, None)
    cands = Candidates.from_objects([(i, p) for i, p, _ in entries], labels=[lab for _, _, lab in entries])
    return ObjectsMessage(frame_id, cands)


def candidates_from_json(text: str, frame: str | None = None) -> Candidates | None:
    """Candidates from a ``/deixis/objects`` payload; None when it lists none (clears them).

    The payload is a JSON object with ``targets`` (point targets) and/or ``objects`` (point
    clouds), metres, in the skeleton's sensor frame::

        {"frame_id": "openni_depth_frame",
         "targets": [{"id": "cup", "position": [1.9, 0.3, 0.8], "label": "red cup"}],
         "objects": [{"id": "can", "points": [[2.0, -0.2, 0.8], ...], "label": "coke can"}]}

    ``label`` and ``frame_id`` are optional; when both ``frame_id`` and ``frame`` (the skeleton's
    frame) are known they must agree. Ids are strings or integers. Raises
    :class:`~deixis.errors.InputError` naming the bad entry (a
    :class:`~deixis.errors.DataFormatError` when it is not JSON).
    """
    msg = parse_objects(text)
    if msg.frame_id is not None and frame is not None and msg.frame_id != frame:
        raise InputError(
            f"objects message is in frame {_excerpt(msg.frame_id)} but the skeletons are in {frame!r}; "
            f"publish candidates in the skeleton's sensor frame"
        )
    return msg.candidates


# -- payloads -------------------------------------------------------------------------------------------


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


# -- the session ----------------------------------------------------------------------------------------


@dataclass
class _Window:
    request: str
    length: float
    opened_wall: float
    start: float | None  # stream time; None until the first TF after the request


@dataclass
class _WarnState:
    last: float
    suppressed: int = 0


_STATS = (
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
    "objects_held",
    "answers",
    "adaptations",
    "bad_messages",
)


class PointingSession:
    """Live pointing resolution as a pure state machine (module docstring): events in, events out.

    Parameters
    ----------
    model : PointingModel
        The error model (``load_model("NI-Elbow-Hand")``...).
    candidates : Candidates, optional
        Targets or objects in the skeleton's sensor frame; objects messages replace them.
    clock : callable
        The wall clock in seconds (:func:`time.time` live, the clock of ROS stamps; a fake in tests).
        The session reads time from nowhere else.
    config : SessionConfig, optional
        Listening mode, trigger, tracker, input limits.
    gesture : GestureConfig, optional
        The recogniser (``window`` is the request window T).
    resolver : ResolverConfig, optional
        The decision rule.

    Attributes
    ----------
    stats : dict of str to int
        Counters: ``tf_messages``, ``transforms``, ``frames``, ``late_frames``, ``other_parent``,
        ``gestures``, ``ignored_gestures``, ``resolutions``, ``questions``, ``requests``,
        ``timeouts``, ``objects_updates``, ``objects_held``, ``answers``, ``adaptations``,
        ``bad_messages`` (every rejected input: messages, or transforms on ``tf``).
    rejected : dict of str to dict of str to int
        ``rejected[topic][reason]``: rejected inputs per topic and reason.
    errors : deque of str
        The last 20 rejections' messages, newest last (every one, also those not warned about).
    """

    def __init__(
        self,
        model: PointingModel,
        candidates: Candidates | None = None,
        *,
        clock: Callable[[], float],
        config: SessionConfig | None = None,
        gesture: GestureConfig | None = None,
        resolver: ResolverConfig | None = None,
    ) -> None:
        self.config = config if config is not None else SessionConfig()
        self.model = model
        self.resolver = resolver if resolver is not None else ResolverConfig()
        self.gesture_config = gesture if gesture is not None else GestureConfig()
        self._candidates = candidates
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
        self._asked: tuple[PointingGesture, dict[str, Any]] | None = None
        self._held_objects: ObjectsMessage | None = None
        self._warned: dict[tuple[Topic, Reason], _WarnState] = {}
        self.stats: dict[str, int] = dict.fromkeys(_STATS, 0)
        self.rejected: dict[str, dict[str, int]] = {}
        self.errors: deque[str] = deque(maxlen=20)

    # -- state --------------------------------------------------------------------------------------
    @property
    def candidates(self) -> Candidates | None:
        """The current candidates (None until some are given)."""
        return self._candidates

    def set_candidates(self, candidates: Candidates | None) -> None:
        """Replace the candidates (as an objects message does; a held one is dropped)."""
        self._candidates = candidates
        self._held_objects = None

    @property
    def frame(self) -> str | None:
        """The skeleton's sensor frame (the parent of the first valid skeleton transform), once known."""
        return self._frame

    @property
    def window_open(self) -> bool:
        """Whether a request window is open."""
        return self._window is not None

    @property
    def pending_question(self) -> dict[str, Any] | None:
        """The ambiguous resolution waiting for an answer, if any."""
        return None if self._asked is None else self._asked[1]

    def stream_now(self) -> float:
        """The sensor clock now (s): the newest stamp plus the clock's time since it arrived."""
        now = self._clock()
        if self._last_stamp is None:
            return now
        return self._last_stamp + (now - self._last_stamp_wall)

    def tick_within(self) -> float | None:
        """The longest a transport may wait before the next :meth:`tick` (None: no hurry)."""
        return self.config.flush_after if self._grouper.open_users() else None

    # -- events -------------------------------------------------------------------------------------
    def handle(self, event: Input) -> list[Output]:
        """Process one input event; returns the outputs, in the order to publish them. Never raises
        for bad input: a :class:`~deixis.errors.DeixisError` from deeper down (a check this module
        does not make itself) rejects the event as ``invalid`` too."""
        topic: Topic
        try:
            if isinstance(event, TFReceived):
                topic = "tf"
                return self._tf(event.transforms)
            if isinstance(event, RequestReceived):
                topic = "request"
                return self._request(event.text)
            if isinstance(event, ObjectsReceived):
                topic = "objects"
                return self._objects(event.text)
            if isinstance(event, AnswerReceived):
                topic = "answer"
                return self._answer(event.text)
            if isinstance(event, UndecodableReceived):
                topic = event.topic
                return self._reject(
                    topic,
                    "undecodable",
                    f"{topic}: a sample that does not decode ({_excerpt(event.detail, 200)})",
                )
        except DeixisError as err:
            return self._reject(topic, "invalid", f"{topic}: {err}")
        raise InputError(f"not a session input event: {type(event).__name__}")

    def tick(self) -> list[Output]:
        """Let time pass: hand on frames idle for ``flush_after``, end holds nobody continues, close
        request windows that expired."""
        out: list[Output] = []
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

    def flush(self) -> list[Output]:
        """End every hold now (the input is over); returns the gestures not yet resolved."""
        out: list[Output] = []
        for frame in self._grouper.flush():
            out += self._frame_in(frame)
        for g in self._recognizer.flush():
            out += self._final_gesture(g)
        return out

    # -- rejections ---------------------------------------------------------------------------------
    def _reject(self, topic: Topic, reason: Reason, message: str) -> list[Output]:
        """Count a rejected input; a :class:`Warned` unless one for ``(topic, reason)`` went out less
        than ``warn_interval`` ago."""
        message = _clip(message)
        self.stats["bad_messages"] += 1
        per_topic = self.rejected.setdefault(topic, {})
        per_topic[reason] = per_topic.get(reason, 0) + 1
        self.errors.append(message)
        now = self._clock()
        state = self._warned.get((topic, reason))
        if state is not None and now - state.last < self.config.warn_interval:
            state.suppressed += 1
            return []
        if state is not None and state.suppressed:
            message += f" [{state.suppressed} more like this in the last {now - state.last:.0f} s, not shown]"
        self._warned[(topic, reason)] = _WarnState(now)
        return [Warned(topic, reason, message)]

    def _oversized(self, topic: Topic, text: str, limit: int) -> list[Output] | None:
        """A rejection when ``text`` is over ``limit`` bytes as UTF-8 or not valid Unicode, else None."""
        if len(text) > limit:  # at least one byte per character: no need to encode it
            return self._reject(
                topic,
                "too large",
                f"{topic}: {len(text)} characters, more than {limit} bytes; ignored: {_excerpt(text)}",
            )
        try:
            size = len(text.encode("utf-8"))
        except UnicodeEncodeError:
            return self._reject(
                topic,
                "too large",
                f"{topic}: not valid Unicode (a lone surrogate); ignored: {_excerpt(text)}",
            )
        if size > limit:
            return self._reject(
                topic, "too large", f"{topic}: {size} bytes, more than {limit}; ignored: {_excerpt(text)}"
            )
        return None

    # -- TF -----------------------------------------------------------------------------------------
    def _check_transform(self, tf: TFSample, now: float) -> tuple[Reason, str] | None:
        cfg = self.config
        name = _excerpt(tf.child)
        x, y, z = (float(v) for v in tf.translation)
        q = tuple(float(v) for v in tf.rotation)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            return "non-finite", f"tf: {name}: translation ({x:g}, {y:g}, {z:g}) is not finite; dropped"
        if not all(math.isfinite(v) for v in q):
            return (
                "non-finite",
                f"tf: {name}: rotation ({', '.join(f'{v:g}' for v in q)}) is not finite; dropped",
            )
        if max(abs(x), abs(y), abs(z)) > cfg.max_distance:
            return "out of range", (
                f"tf: {name}: translation ({x:.6g}, {y:.6g}, {z:.6g}) is more than {cfg.max_distance:g} m "
                f"from the frame's origin; dropped"
            )
        norm2 = sum(v * v for v in q)
        if abs(norm2 - 1.0) > 0.01:  # tf2's QUATERNION_NORMALIZATION_TOLERANCE
            return "bad rotation", (
                f"tf: {name}: rotation ({', '.join(f'{v:.6g}' for v in q)}) is not a unit quaternion "
                f"(|q|^2 = {norm2:.6g}; tf2 drops it too); dropped"
            )
        if tf.sec < 0 or not 0 <= tf.nanosec < 1_000_000_000:
            return "bad stamp", f"tf: {name}: stamp {tf.sec} s {tf.nanosec} ns is not a ROS time; dropped"
        stamp = tf.sec + tf.nanosec * 1e-9
        if cfg.max_future is not None and stamp > now + cfg.max_future:
            return "future stamp", (
                f"tf: {name}: stamp {stamp:.3f} s is {stamp - now:.0f} s ahead of this machine's clock "
                f"(more than {cfg.max_future:g} s; are the clocks synchronised?); dropped"
            )
        if not tf.parent.strip("/"):
            return "bad frame", f"tf: {name}: no parent frame_id; dropped"
        return None

    def _tf(self, transforms: Sequence[TFSample]) -> list[Output]:
        cfg = self.config
        self.stats["tf_messages"] += 1
        now = self._clock()
        self._last_tf_wall = now
        out: list[Output] = []
        touched: dict[str, None] = {}
        frames: list[GroupedFrame] = []
        for tf in transforms:
            hit = tf_skeleton_joint(tf.child, self._tracker, mirrored=cfg.mirrored, prefix=cfg.frame_prefix)
            if hit is None:
                continue
            problem = self._check_transform(tf, now)
            if problem is not None:
                out += self._reject("tf", *problem)
                continue
            user, joint = hit
            parent = tf.parent.lstrip("/")
            if self._frame is None:
                self._frame = parent
                out += self._frame_known()
            elif parent != self._frame:
                self.stats["other_parent"] += 1
                continue
            self.stats["transforms"] += 1
            t_ns = int(tf.sec) * 1_000_000_000 + int(tf.nanosec)
            t = t_ns * 1e-9 if t_ns > 0 else now
            x, y, z = tf.translation
            closed = self._grouper.add(t, user, joint, (float(x), float(y), float(z)))
            if closed is not None:
                frames.append(closed)
            touched[user] = None
        for user in touched:
            if self._grouper.complete(user):
                frames += self._grouper.flush(user)
        for frame in frames:
            out += self._frame_in(frame)
        return out

    def _frame_in(self, frame: GroupedFrame) -> list[Output]:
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
        out: list[Output] = []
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

    # -- requests, objects, answers -----------------------------------------------------------------
    def _request(self, text: str) -> list[Output]:
        bad = self._oversized("request", text, self.config.max_bytes)
        if bad is not None:
            return bad
        out: list[Output] = []
        length = self.gesture_config.window
        if text.strip().startswith("{"):
            try:
                data = loads_json(text, source="request", max_depth=self.config.max_depth)
            except DataFormatError as err:
                return self._reject("request", "bad JSON", f"{err}; request ignored: {_excerpt(text)}")
            if isinstance(data, dict) and "window" in data:
                w = data["window"]
                if isinstance(w, int | float) and not isinstance(w, bool) and math.isfinite(w) and w > 0:
                    length = float(w)
                else:
                    out += self._reject(
                        "request",
                        "invalid",
                        f"request: window must be a positive number of seconds, got {_json_excerpt(w)}; "
                        f"using {length:g}",
                    )
        start = self.stream_now() if self._last_stamp is not None else None
        self._window = _Window(text, length, self._clock(), start)
        self.stats["requests"] += 1
        return out

    def _objects(self, text: str) -> list[Output]:
        cfg = self.config
        bad = self._oversized("objects", text, cfg.max_objects_bytes)
        if bad is not None:
            return bad
        try:
            msg = parse_objects(text, max_depth=cfg.max_depth, max_distance=cfg.max_distance)
        except DataFormatError as err:
            return self._reject("objects", "bad JSON", f"{err}; candidates kept: {_excerpt(text)}")
        except InputError as err:
            return self._reject("objects", "invalid", f"{err}; candidates kept")
        if msg.frame_id is None or msg.frame_id == self._frame:
            return self._use_objects(msg)
        if self._frame is not None:
            return self._reject(
                "objects",
                "other frame",
                f"objects message is in frame {_excerpt(msg.frame_id)} but the skeletons are in "
                f"{self._frame!r}; publish candidates in the skeleton's sensor frame (candidates kept)",
            )
        self._held_objects = msg  # checked against the frame of the first TF
        self.stats["objects_held"] += 1
        return []

    def _use_objects(self, msg: ObjectsMessage) -> list[Output]:
        self._candidates = msg.candidates
        self._held_objects = None
        self.stats["objects_updates"] += 1
        return []

    def _frame_known(self) -> list[Output]:
        held = self._held_objects
        if held is None:
            return []
        self._held_objects = None
        if held.frame_id == self._frame:
            return self._use_objects(held)
        return self._reject(
            "objects",
            "other frame",
            f"objects message (held until the first TF) is in frame {_excerpt(held.frame_id or '')} but "
            f"the skeletons are in {self._frame!r}; dropped, candidates kept",
        )

    def _answer(self, text: str) -> list[Output]:
        bad = self._oversized("answer", text, self.config.max_bytes)
        if bad is not None:
            return bad
        choice = text.strip()
        if choice.startswith("{"):
            try:
                data = loads_json(choice, source="answer", max_depth=self.config.max_depth)
            except DataFormatError as err:
                return self._reject("answer", "bad JSON", f"{err}; ignored: {_excerpt(text)}")
            target = data.get("target") if isinstance(data, dict) else None
            if isinstance(target, bool) or not isinstance(target, str | int):
                return self._reject(
                    "answer",
                    "invalid",
                    f'answer: expected a candidate id or {{"target": id}}, got {_excerpt(text)}',
                )
            choice = str(target).strip()
        pending = self._asked
        if pending is None:
            return self._reject(
                "answer", "no question", f"answer {_excerpt(choice)}: no question is waiting for an answer"
            )
        gesture, payload = pending
        asked = [str(i) for i in payload.get("ambiguous", [])]
        if choice not in asked:
            return self._reject(
                "answer",
                "not asked",
                f"answer {_excerpt(choice)}: not one of the candidates asked about "
                f"({', '.join(map(_excerpt, asked))}); ignored",
            )
        self._asked = None
        positions = {str(c["id"]): c.get("position") for c in payload.get("candidates", [])}
        adapted = False
        position = positions.get(choice)
        if position is not None:
            target = np.asarray(position, dtype=np.float64)
            adapted = bool(self.model.update(gesture.pose, target, arm=gesture.arm))
            self.stats["adaptations"] += int(adapted)
        self.stats["answers"] += 1
        answered = {**payload, "decision": "unique", "target": choice, "answered": True, "adapted": adapted}
        return [Resolved(answered)]

    # -- gestures -----------------------------------------------------------------------------------
    def _final_gesture(self, g: PointingGesture) -> list[Output]:
        key = (g.person, g.arm, float(g.onset))
        if self.config.trigger == "fired" and key in self._announced:
            self._announced.discard(key)
            return []
        return self._gesture(g)

    def _gesture(self, g: PointingGesture) -> list[Output]:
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

    def _publish(self, payload: dict[str, Any]) -> list[Output]:
        self.stats["resolutions"] += 1
        out: list[Output] = [Resolved(payload)]
        question = payload.get("question")
        if question:
            self.stats["questions"] += 1
            out.append(Asked(str(question), payload))
        return out
