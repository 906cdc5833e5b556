"""The pointing session: the node's whole logic as a pure state machine, without DDS (beyond the paper).

:class:`PointingSession` takes typed input events, returns typed output events, and reads time only
from the clock it is given; :class:`~deixis.ros.node.PointingNode` is the thin transport around it
(DDS readers, writers and a WaitSet), and the tests drive the session directly.

Inputs (:meth:`PointingSession.handle`)
    :class:`TFReceived` (one ``tf2_msgs/TFMessage`` from ``/tf``, or from ``/tf_static`` with
    ``static=True``; its transforms as :class:`TFSample`), :class:`RequestReceived`,
    :class:`ObjectsReceived`, :class:`AnswerReceived` (the text of a ``std_msgs/String``),
    :class:`UndecodableReceived` (a sample the transport could not decode), :class:`Overloaded`
    (messages the transport received but dropped unread, its backlog full). For sources other than
    TF (a camera pipeline that tracks people and segments objects itself): :class:`SkeletonReceived`
    (one tracked frame of people, in a named frame; with ``complete``, everyone in view, so that the
    people missing from it are gaps, as :meth:`~deixis.gesture.OnlineRecognizer.update_frame_events`
    has them; with ``up``, the direction up measured in that frame, a supporting plane's normal) and
    :class:`CandidatesReceived` (candidates in a named frame); they take the same path as the
    skeletons grouped from TF and the candidates parsed from objects messages.
    :class:`InvalidReceived`: a message the transport found malformed itself (a camera image whose
    sizes do not fit), rejected and counted as the others are.
    :meth:`PointingSession.tick` lets time pass (housekeeping);
    :meth:`PointingSession.flush` ends the input.
Outputs
    :class:`Resolved` (a JSON-able resolution for ``/deixis/resolution``, with its frame, stamp and
    whether it is final, from which the node also builds the typed messages), :class:`Asked` (the
    clarification question for ``/deixis/question``), :class:`Warned` (a rejected input or a missing
    transform, rate-limited).

Frames
    Skeleton transforms (child frames ``<joint>_<user>`` read through the tracker map, after an
    optional ``frame_prefix``) are relative to one *skeleton frame*, the parent of the first valid one
    (``openni_depth_frame``); transforms relative to another parent are skipped
    (``stats["other_parent"]``). Every other transform, on ``/tf`` or ``/tf_static``, goes into a TF
    tree (:class:`~deixis.ros.tftree.TFBuffer`: static transforms forever, dynamic ones for
    ``tf_cache_time`` seconds, lookups with interpolation and never extrapolation, as tf2).

    The session works and answers in one *node frame*: ``target_frame`` (``base_link``, ``map``), or
    the skeleton frame when none is given. With a target frame each skeleton frame is transformed into
    it at its own stamp. A frame whose transform has not arrived yet waits for it (the transforms of
    a moving robot come after the skeleton they are needed for), in arrival order, up to
    ``transform_timeout`` seconds of the clock; then it is dropped with a warning (``tf``, ``no
    transform``; ``stats["dropped_frames"]``), as is one the buffer can never answer (older than its
    cache). Candidates may be in any frame the tree knows: ``frame_id`` of an objects message,
    ``candidates_frame`` for those given at the start (default: the node frame). They are
    transformed into the node frame for each gesture, at the stamp it fired at (at the latest common
    time when that needs a transform still to come); when there is no transform at all the gesture is
    answered ``none`` with a note and a warning (``objects``, ``no transform``).

    Up: ``up`` when given; else the ``up`` of the first :class:`SkeletonReceived` that carries one
    (a camera's supporting plane, rotated into the node frame); else ``(0, -1, 0)`` when the node frame
    is a camera optical frame (its name
    ends in ``_optical_frame`` or ``_optical``: REP 103, x right, y down, z forward); else
    ``(0, 0, 1)`` with a ``target_frame`` (REP 103 body and world frames are z up); else the
    tracker's.

What happens, in order of arrival
    Skeleton transforms are grouped into per-user frames with the bag reader's rule
    (:class:`~deixis.skeleton.readers.rosbag.TFFrameGrouper`). A frame is handed on as soon as it
    holds every joint the user had before, or after ``flush_after`` seconds without skeleton TF (the
    robot's own transforms do not count, here nor for ending holds nobody continues); frames older
    than the user's last are skipped (``stats["late_frames"]``). Each frame goes to the paper's
    online recogniser (Sec. 3.2), which reports each gesture when it fires and again when it is final
    (:meth:`~deixis.gesture.recognizer.OnlineRecognizer.update_events`). With ``trigger="fired"`` a
    gesture is resolved (Sec. 5) when it fires, its hold established, fused over the hold so far (the
    resolution is not ``final``); with ``"final"`` when it is final (``max(max_gap, hold_time)``
    after the hold ends when the arm drops, at most ``merge_gap + hold_time``: 0.5-1.0 s with the
    defaults), fused over the whole hold, exactly as ``deixis resolve --skeleton`` computes it
    (``final``).

    A request opens a window of ``T`` seconds (``GestureConfig.window``; ``{"window": 10}`` sets
    another) in which the first gesture is answered and tagged ``"request"``; with
    ``listen="request"`` only such gestures are answered. A window that closes without one gives a
    ``decision: "none"`` resolution. An ambiguous gesture waits for an answer naming one of the
    candidates asked about; the answer republishes it as ``unique`` (and ``final``) and teaches a
    model that can learn (``update(pose, target, arm=)``).

Time
    Gestures are timed by the TF stamps (the sensor's clock), never by arrival. A request's window
    starts at the newest stamp, extrapolated by the session clock since it arrived (before any TF: at
    the first stamp received after the request). Zero stamps on ``/tf`` are replaced by the clock.

Malformed input never raises: it is counted in ``stats["bad_messages"]`` and in
``rejected[topic][reason]``, kept (clipped) in ``errors``, and reported as a :class:`Warned` at most
once per ``warn_interval`` seconds for each topic and reason (the next one says how many were
suppressed). Its text is quoted clipped (``repr`` of the first 60 characters), so a warning is one
short line whatever arrived. The checks, per topic:

``tf`` (each transform: skeleton ones, and the others that go into the tree)
    ``non-finite`` (NaN or infinity in translation or rotation), ``out of range`` (a translation
    component beyond ``max_distance`` metres for a skeleton joint, ``max_tree_distance`` for the
    tree), ``bad rotation`` (``| |q|^2 - 1 | > 0.01``: zero and unnormalised quaternions, tf2's own
    rule), ``bad stamp`` (negative, or nanoseconds beyond 1e9), ``future stamp`` (more than
    ``max_future`` seconds ahead of the clock; not checked on ``/tf_static``), ``bad frame`` (an empty
    parent or child frame, or a frame its own parent). Transforms the tree ignores as tf2 does (older
    than its cache, a repeated stamp) or cannot hold (beyond ``max_tree_frames`` frames) are counted
    in ``stats["tree_ignored"]``, not warned about. Not a malformed input but reported the same way
    (and not counted in ``bad_messages``): ``no transform``, a skeleton frame dropped for want of its
    transform.
``request``, ``objects``, ``answer``
    ``too large`` (over ``max_bytes``; ``max_objects_bytes`` for objects; or text that is not
    valid Unicode), ``bad JSON`` (invalid, nested deeper than ``max_depth``, or a number beyond the
    float range), ``invalid`` (wrong JSON types or values: the message names the entry). Requests:
    a payload starting with ``{`` must be a JSON object; other text is a plain request (a bad
    ``window`` is reported and the default used). Objects: ``no transform`` (reported at a gesture
    when the candidates' frame cannot be transformed into the node frame; not counted in
    ``bad_messages``). Answers: ``no question`` (none is waiting), ``not asked`` (not one of the ids
    asked about).
any topic
    ``undecodable``: the transport could not deserialise the sample (e.g. a string that is not UTF-8).
    ``invalid`` and other reasons given by the transport (:class:`InvalidReceived`; topic ``camera``
    for the camera's images, depth and intrinsics).
    ``overload`` (not malformed, not in ``bad_messages``; ``stats["overload_dropped"]``): messages
    the transport received but dropped unread because more came than the node could process
    (:class:`Overloaded`, one per drop with its count).
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Any, Literal, TypeAlias

import numpy as np

from deixis.errors import DataFormatError, DeixisError, InputError
from deixis.gesture.recognizer import GestureConfig, OnlineRecognizer, PointingGesture
from deixis.parsing import loads_json
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.ros.tftree import CACHE_TIME, TFBuffer, TransformError
from deixis.skeleton.joints import Joint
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
    "MAX_TREE_DISTANCE",
    "AnswerReceived",
    "Asked",
    "CandidatesReceived",
    "Input",
    "InvalidReceived",
    "ObjectsMessage",
    "ObjectsReceived",
    "Output",
    "Overloaded",
    "PointingSession",
    "Reason",
    "RequestReceived",
    "Resolved",
    "SessionConfig",
    "SkeletonReceived",
    "TFReceived",
    "TFSample",
    "Topic",
    "UndecodableReceived",
    "Warned",
    "candidates_from_json",
    "objects_json",
    "parse_objects",
]

Listen = Literal["always", "request"]
Trigger = Literal["fired", "final"]
#: The input topics, by role (their ROS 2 names are the node's business).
Topic = Literal["tf", "request", "objects", "answer", "camera"]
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
    "no transform",
    "no question",
    "not asked",
    "undecodable",
    "overload",
]

#: Nesting limit of JSON payloads (an objects message needs 5: ``{"objects": [{"points": [[x, y, z]]}]}``).
MAX_DEPTH = 8
#: Byte limit of request and answer payloads.
MAX_BYTES = 1 << 16
#: Byte limit of objects payloads (16 MiB: some 400k points as JSON).
MAX_OBJECTS_BYTES = 1 << 24
#: Coordinates (skeleton TF translations, candidates) farther than this from the frame's origin are
#: refused (m).
MAX_DISTANCE = 1000.0
#: Translations of the other transforms (the TF tree) farther than this are refused (m): beyond the
#: Earth's radius, so that UTM or ECEF-anchored map frames pass.
MAX_TREE_DISTANCE = 1e7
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
    """One TF message (``tf2_msgs/TFMessage``); ``static`` when it came on ``/tf_static``."""

    transforms: tuple[TFSample, ...]
    static: bool = False


@dataclass(frozen=True, slots=True, eq=False)
class SkeletonReceived:
    """One tracked frame of people from a source other than TF (a camera pipeline).

    Each person's joints in ``frame`` (m), at ``stamp_ns`` (integer nanoseconds of the sensor clock, ``> 0``).
    ``complete``: ``people`` is everyone in view (a camera frame), so those tracked before and missing now
    are gaps; else only the people listed are updated. ``up``: the direction up in ``frame`` as the
    source measured it (a supporting plane's normal), or None.
    """

    stamp_ns: int
    frame: str
    people: Mapping[str, Pose | Mapping[Joint, tuple[float, float, float]]]
    complete: bool = False
    up: tuple[float, float, float] | None = None


@dataclass(frozen=True, slots=True, eq=False)
class CandidatesReceived:
    """Candidates from a source other than objects messages (a segmentation).

    Their positions are in ``frame`` (None: the node frame); ``None`` candidates clear them.
    """

    candidates: Candidates | None
    frame: str | None = None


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


@dataclass(frozen=True, slots=True)
class InvalidReceived:
    """A sample on ``topic`` the transport decoded but found malformed (``reason``; ``detail``: why)."""

    topic: Topic
    reason: Reason
    detail: str


@dataclass(frozen=True, slots=True)
class Overloaded:
    """The transport dropped ``count`` messages of ``topic`` unread: more arrived than it could process.

    ``detail`` says how far behind it was (one clipped line).
    """

    topic: Topic
    count: int
    detail: str


Input: TypeAlias = (
    TFReceived
    | RequestReceived
    | ObjectsReceived
    | AnswerReceived
    | UndecodableReceived
    | InvalidReceived
    | Overloaded
    | SkeletonReceived
    | CandidatesReceived
)


@dataclass(frozen=True, slots=True, eq=False)
class Resolved:
    """A resolution to publish.

    :meth:`deixis.gesture.GestureResolution.to_dict` (plus ``request``, or ``answered`` and ``adapted`` after
    an answer), or a ``decision: "none"`` for an expired window.

    ``frame`` is the node frame its ray and positions are in (None when no frame is known yet),
    ``stamp`` (s, the sensor clock) when the gesture fired or the window closed, ``final`` whether
    nothing more will be published for this gesture's pose (module docstring).
    """

    payload: dict[str, Any]
    frame: str | None = None
    stamp: float = 0.0
    final: bool = True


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
    """Listening mode, trigger, frames, TF conventions and input limits of a :class:`PointingSession`.

    ``target_frame``: the node frame (None: the skeleton's); ``candidates_frame``: the frame of the
    candidates given at the start (None: the node frame). ``up`` defaults as the module docstring
    says. ``flush_after`` (s): an open frame is handed on when no TF came for this long.
    ``tf_cache_time`` (s): how long dynamic transforms are kept (tf2: 10). ``transform_timeout`` (s
    of the clock): how long a skeleton frame waits for its transform into the target frame;
    ``max_pending`` frames wait at most (the oldest is dropped). The limits are explained in the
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
    target_frame: str | None = None
    candidates_frame: str | None = None
    tf_cache_time: float = CACHE_TIME
    transform_timeout: float = 0.5
    max_pending: int = 300
    max_tree_distance: float = MAX_TREE_DISTANCE
    max_tree_frames: int = 10_000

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
            # A direction: its size does not matter, but beyond 1e6 its norm could overflow later.
            if up.shape != (3,) or not np.all(np.isfinite(up)) or not 0 < np.abs(up).max() <= 1e6:
                raise InputError(
                    f"up must be three finite numbers, not all zero, each within +-1e6, got {self.up!r}"
                )
            object.__setattr__(self, "up", tuple(float(v) for v in up))
        for name in ("target_frame", "candidates_frame"):
            value = getattr(self, name)
            if value is None:
                continue
            frame = value.lstrip("/") if isinstance(value, str) else ""
            if not frame or any(c.isspace() for c in frame) or not frame.isprintable():
                raise InputError(f"{name} must be a TF frame name such as base_link, got {value!r}")
            object.__setattr__(self, name, frame)
        for name in ("tf_cache_time", "transform_timeout"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise InputError(f"{name} must be a number of seconds, got {value!r}")
            if value < 0 or (value == 0 and name == "tf_cache_time"):
                raise InputError(f"{name} must be a positive number of seconds, got {value!r}")
        for name in ("max_bytes", "max_objects_bytes", "max_depth", "max_pending", "max_tree_frames"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"{name} must be a positive whole number, got {value!r}")
        for name in ("max_distance", "max_tree_distance"):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not (math.isfinite(value) and value > 0)
            ):
                raise InputError(f"{name} must be a positive number of metres, got {value!r}")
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
    """``value`` as a string a resolution can carry: a JSON string of valid Unicode.

    ``ids`` also takes whole numbers and refuses the empty string.
    """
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
    """A parsed objects message: its ``frame_id`` and its candidates.

    ``frame_id`` is None if it names none; the candidates are None when it lists none, which clears them.
    """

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


def objects_json(candidates: Candidates | None, frame_id: str | None = None) -> str:
    """The ``/deixis/objects`` payload of ``candidates`` (None: the empty message, which clears them).

    One-point candidates as ``targets``, the others as ``objects``; :func:`parse_objects` reads it back to the
    same candidates.
    """
    targets: list[dict[str, Any]] = []
    objects: list[dict[str, Any]] = []
    if candidates is not None:
        for i, (cid, label) in enumerate(zip(candidates.ids, candidates.labels, strict=True)):
            pts = candidates.object_points(i)
            entry: dict[str, Any] = {"id": cid}
            if len(pts) == 1:
                entry["position"] = [float(v) for v in pts[0]]
                targets.append(entry)
            else:
                entry["points"] = [[float(v) for v in row] for row in pts]
                objects.append(entry)
            if label is not None:
                entry["label"] = label
    data: dict[str, Any] = {}
    if frame_id is not None:
        data["frame_id"] = frame_id
    data["targets"] = targets
    if objects:
        data["objects"] = objects
    return json.dumps(data, allow_nan=False)


# -- payloads -------------------------------------------------------------------------------------------


def _no_candidates_payload(
    gesture: PointingGesture, resolver: ResolverConfig, note: str | None = None
) -> dict[str, Any]:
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
        note=note or "no candidates: give targets or objects, or publish them on the objects topic",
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


@dataclass
class _Pending:
    """A skeleton frame waiting for its transform into the node frame."""

    t: float  # s, the sensor clock
    user: str | None  # None: the gaps of a complete frame (everyone but ``present`` is missing)
    joints: dict[Joint, tuple[float, float, float]]
    frame: str
    arrived: float  # the session clock
    up: tuple[float, float, float] | None = None  # measured up, in ``frame``
    present: tuple[str, ...] = ()


_STATS = (
    "tf_messages",
    "tf_static_messages",
    "transforms",
    "tree_transforms",
    "tree_ignored",
    "frames",
    "late_frames",
    "other_parent",
    "dropped_frames",
    "gestures",
    "ignored_gestures",
    "resolutions",
    "questions",
    "requests",
    "timeouts",
    "objects_updates",
    "answers",
    "adaptations",
    "overload_dropped",
    "bad_messages",
)

_OPTICAL_SUFFIXES = ("_optical_frame", "_optical")
_MAX_NAMES = 4096  # child frame names whose reading as a skeleton joint is remembered
_STAMP_TOLERANCE_NS = 1000  # stamps travel as float seconds inside the recogniser: 1 us of slack


def _is_optical(frame: str) -> bool:
    return frame.endswith(_OPTICAL_SUFFIXES)


class PointingSession:
    """Live pointing resolution as a pure state machine (module docstring): events in, events out.

    Parameters
    ----------
    model : PointingModel
        The error model (``load_model("NI-Elbow-Hand")``...).
    candidates : Candidates, optional
        Targets or objects in ``config.candidates_frame`` (default: the node frame); objects
        messages replace them.
    clock : callable
        The wall clock in seconds (:func:`time.time` live, the clock of ROS stamps; a fake in tests).
        The session reads time from nowhere else.
    config : SessionConfig, optional
        Listening mode, trigger, frames, tracker, input limits.
    gesture : GestureConfig, optional
        The recogniser (``window`` is the request window T).
    resolver : ResolverConfig, optional
        The decision rule.

    Attributes
    ----------
    stats : dict of str to int
        Counters: ``tf_messages``, ``tf_static_messages``, ``transforms`` (skeleton transforms used),
        ``tree_transforms`` (stored in the TF tree), ``tree_ignored``, ``frames``, ``late_frames``,
        ``other_parent``, ``dropped_frames`` (no transform into the node frame), ``gestures``,
        ``ignored_gestures``, ``resolutions``, ``questions``, ``requests``, ``timeouts``,
        ``objects_updates``, ``answers``, ``adaptations``, ``overload_dropped`` (messages the
        transport dropped unread, :class:`Overloaded`), ``bad_messages`` (every rejected input:
        messages, or transforms on ``tf``).
    rejected : dict of str to dict of str to int
        ``rejected[topic][reason]``: rejected inputs (and missing transforms) per topic and reason.
    errors : deque of str
        The last 20 rejections' messages, newest last (every one, also those not warned about).
    tf : TFBuffer
        The TF tree (every transform but the skeleton's).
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
        self._candidates_frame = self.config.candidates_frame
        self._clock = clock
        cfg = self.config
        self._tracker: TrackerMap = get_tracker(cfg.tracker)
        self.tf = TFBuffer(cfg.tf_cache_time, max_frames=cfg.max_tree_frames)
        self._recognizer: OnlineRecognizer | None = None
        self._up: np.ndarray | None = None
        self._grouper = TFFrameGrouper(cfg.frame_tolerance)
        self._pending: deque[_Pending] = deque()
        self._joint_names: dict[str, tuple[str, Joint] | None] = {}
        self._last_frame: dict[str, float] = {}
        self._frame: str | None = None
        self._window: _Window | None = None
        self._last_stamp: float | None = None
        self._last_stamp_wall = 0.0
        self._last_skeleton_wall = -math.inf
        self._last_active = -math.inf
        self._asked: tuple[PointingGesture, dict[str, Any], bool] | None = None
        self._warned: dict[tuple[Topic, Reason], _WarnState] = {}
        self.stats: dict[str, int] = dict.fromkeys(_STATS, 0)
        self.rejected: dict[str, dict[str, int]] = {}
        self.errors: deque[str] = deque(maxlen=20)

    # -- state --------------------------------------------------------------------------------------
    @property
    def candidates(self) -> Candidates | None:
        """The current candidates (None until some are given), in :attr:`candidates_frame`."""
        return self._candidates

    @property
    def candidates_frame(self) -> str | None:
        """The frame of the current candidates (None: the node frame)."""
        return self._candidates_frame

    def set_candidates(self, candidates: Candidates | None, frame: str | None = None) -> None:
        """Replace the candidates (as an objects message does); ``frame`` None: the node frame."""
        self._candidates = candidates
        self._candidates_frame = None if frame is None else frame.lstrip("/") or None

    @property
    def frame(self) -> str | None:
        """The skeleton's sensor frame (the parent of the first valid skeleton transform), once known."""
        return self._frame

    @property
    def target_frame(self) -> str | None:
        """The node frame: ``config.target_frame``, or the skeleton frame once known."""
        return self.config.target_frame or self._frame

    @property
    def up(self) -> np.ndarray:
        """The unit up vector of the node frame (module docstring: how it is chosen)."""
        if self._up is not None:
            return self._up
        return self._choose_up()

    def _choose_up(self) -> np.ndarray:
        cfg = self.config
        frame = self.target_frame
        if cfg.up is not None:
            up: Any = cfg.up
        elif frame is not None and _is_optical(frame):
            up = (0.0, -1.0, 0.0)
        elif cfg.target_frame is not None:
            up = (0.0, 0.0, 1.0)
        else:
            up = self._tracker.up
        vec = np.asarray(up, dtype=np.float64)
        out: np.ndarray = vec / np.linalg.norm(vec)
        return out

    def _recognizer_for_frames(self, measured: tuple[float, float, float] | None = None) -> OnlineRecognizer:
        """The recogniser, made when the first frame reaches it (the node frame, and so up, is known).

        ``measured``: that frame's up as its source measured it, in the node frame (used unless ``up``
        is configured).
        """
        if self._recognizer is None:
            if measured is not None and self.config.up is None:
                vec = np.asarray(measured, dtype=np.float64)
                self._up = vec / np.linalg.norm(vec)
            else:
                self._up = self._choose_up()
            self._recognizer = OnlineRecognizer(self.gesture_config, up=self._up)
        return self._recognizer

    @property
    def window_open(self) -> bool:
        """Whether a request window is open."""
        return self._window is not None

    @property
    def pending_question(self) -> dict[str, Any] | None:
        """The ambiguous resolution waiting for an answer, if any."""
        return None if self._asked is None else self._asked[1]

    @property
    def pending_frames(self) -> int:
        """Skeleton frames waiting for their transform into the node frame."""
        return len(self._pending)

    def stream_now(self) -> float:
        """The sensor clock now (s): the newest stamp plus the clock's time since it arrived."""
        now = self._clock()
        if self._last_stamp is None:
            return now
        return self._last_stamp + (now - self._last_stamp_wall)

    def tick_within(self) -> float | None:
        """The longest a transport may wait before the next :meth:`tick` (None: no hurry)."""
        waits = []
        if self._grouper.open_users():
            waits.append(self.config.flush_after)
        if self._pending:
            left = self._pending[0].arrived + self.config.transform_timeout - self._clock()
            waits.append(max(0.0, left))
        return min(waits) if waits else None

    # -- events -------------------------------------------------------------------------------------
    def handle(self, event: Input) -> list[Output]:
        """Process one input event; returns the outputs, in the order to publish them.

        Never raises for bad input: a :class:`~deixis.errors.DeixisError` from deeper down (a check this
        module does not make itself) rejects the event as ``invalid`` too.
        """
        topic: Topic
        try:
            if isinstance(event, TFReceived):
                topic = "tf"
                return self._tf(event.transforms, static=event.static)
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
            if isinstance(event, InvalidReceived):
                topic = event.topic
                return self._reject(topic, event.reason, f"{topic}: {_clip(event.detail)}")
            if isinstance(event, Overloaded):
                topic = event.topic
                return self._overloaded(event)
            if isinstance(event, SkeletonReceived):
                topic = "tf"
                return self._skeleton(event)
            if isinstance(event, CandidatesReceived):
                topic = "objects"
                self.set_candidates(event.candidates, event.frame)
                self.stats["objects_updates"] += 1
                return []
        except DeixisError as err:
            return self._reject(topic, "invalid", f"{topic}: {err}")
        raise InputError(f"not a session input event: {type(event).__name__}")

    def tick(self, *, skeleton_due: bool = False) -> list[Output]:
        """Let time pass, and act on every wait that is over.

        Hand on frames idle for ``flush_after``, drop frames that waited too long for their transform, end
        holds nobody continues, close request windows that expired. ``skeleton_due``: a skeleton frame
        is on its way (a camera frame being processed), so holds are not ended for want of skeleton
        input: its stamp, not this clock, says how much time passed.
        """
        out: list[Output] = []
        wall = self._clock()
        idle = -math.inf if skeleton_due else wall - self._last_skeleton_wall
        if self._grouper.open_users() and idle >= self.config.flush_after:
            for frame in self._grouper.flush():
                out += self._skeleton_in(*frame, frame=self._frame or "")
        out += self._drain()
        cfg = self.gesture_config
        if self._last_stamp is not None and idle > cfg.max_gap and not self._pending:
            # Nobody is being tracked: let time pass so that ended holds become final.
            for g in self._recognizer_for_frames().update_frame(self.stream_now(), {}):
                out += self._final_gesture(g)
        w = self._window
        if w is not None:
            if w.start is None:
                expired = wall - w.opened_wall >= w.length
            else:
                now = self.stream_now()
                expired = now >= w.start + w.length
                if expired and self.config.trigger == "final":
                    # A hold that fired inside the window is only final later (at most merge_gap +
                    # hold_time after its end, max_gap more when the tracker stops): wait for it.
                    finality = cfg.merge_gap + cfg.hold_time + cfg.max_gap
                    active = self._recognizer is not None and self._recognizer.active()
                    expired = not active and now - self._last_active > finality
            if expired:
                self._window = None
                self.stats["timeouts"] += 1
                stamp = w.start + w.length if w.start is not None else self.stream_now()
                out += self._publish(
                    _timeout_payload(w.request, w.length, self.resolver), stamp=stamp, final=True
                )
        return out

    def flush(self) -> list[Output]:
        """End every hold now (the input is over); returns the gestures not yet resolved.

        Frames still waiting for a transform get one more try and are dropped if it is not there.
        """
        out: list[Output] = []
        for frame in self._grouper.flush():
            out += self._skeleton_in(*frame, frame=self._frame or "")
        out += self._drain(final=True)
        if self._recognizer is not None:
            for g in self._recognizer.flush():
                out += self._final_gesture(g)
        return out

    # -- rejections ---------------------------------------------------------------------------------
    def _reject(self, topic: Topic, reason: Reason, message: str, *, bad: bool = True) -> list[Output]:
        """Count a rejected input (``bad``: also in ``bad_messages``).

        Returns a :class:`Warned` unless one for ``(topic, reason)`` went out less than ``warn_interval`` ago.
        """
        message = _clip(message)
        if bad:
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

    def _overloaded(self, event: Overloaded) -> list[Output]:
        """Messages the transport dropped unread: counted (not as bad messages), warned about."""
        count = max(0, int(event.count))
        if count == 0:
            return []
        self.stats["overload_dropped"] += count
        out = self._reject(
            event.topic,
            "overload",
            f"{event.topic}: {count} message(s) dropped unread, the node is behind: {event.detail}",
            bad=False,
        )
        self.rejected[event.topic]["overload"] += count - 1  # _reject counted one
        return out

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
    def _check_transform(
        self, tf: TFSample, now: float, *, skeleton: bool, static: bool
    ) -> tuple[Reason, str] | None:
        """None for a valid transform, else the reason and the warning (the module docstring's checks)."""
        cfg = self.config
        limit = cfg.max_distance if skeleton else cfg.max_tree_distance
        x, y, z = tf.translation
        qx, qy, qz, qw = tf.rotation
        # The common case first, in a few comparisons (NaN and infinities fail every one of them).
        if (
            abs(x) <= limit
            and abs(y) <= limit
            and abs(z) <= limit
            and abs(qx * qx + qy * qy + qz * qz + qw * qw - 1.0) <= 0.01
            and tf.sec >= 0
            and 0 <= tf.nanosec < 1_000_000_000
            and (static or cfg.max_future is None or tf.sec + tf.nanosec * 1e-9 <= now + cfg.max_future)
        ):
            parent, child = tf.parent.strip("/"), tf.child.strip("/")
            if parent and child and child != parent:
                return None
        return self._transform_problem(tf, now, skeleton=skeleton, static=static)

    def _transform_problem(
        self, tf: TFSample, now: float, *, skeleton: bool, static: bool
    ) -> tuple[Reason, str] | None:
        """What is wrong with a transform, checked one rule after the other, with its warning."""
        cfg = self.config
        name = _excerpt(tf.child)
        limit = cfg.max_distance if skeleton else cfg.max_tree_distance
        x, y, z = (float(v) for v in tf.translation)
        q = tuple(float(v) for v in tf.rotation)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            return "non-finite", f"tf: {name}: translation ({x:g}, {y:g}, {z:g}) is not finite; dropped"
        if not all(math.isfinite(v) for v in q):
            return (
                "non-finite",
                f"tf: {name}: rotation ({', '.join(f'{v:g}' for v in q)}) is not finite; dropped",
            )
        if max(abs(x), abs(y), abs(z)) > limit:
            return "out of range", (
                f"tf: {name}: translation ({x:.6g}, {y:.6g}, {z:.6g}) is more than {limit:g} m "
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
        if not static and cfg.max_future is not None and stamp > now + cfg.max_future:
            return "future stamp", (
                f"tf: {name}: stamp {stamp:.3f} s is {stamp - now:.0f} s ahead of this machine's clock "
                f"(more than {cfg.max_future:g} s; are the clocks synchronised?); dropped"
            )
        parent, child = tf.parent.strip("/"), tf.child.strip("/")
        if not parent:
            return "bad frame", f"tf: {name}: no parent frame_id; dropped"
        if not child or child == parent:
            return "bad frame", f"tf: {name}: child frame {name} of parent {_excerpt(parent)}; dropped"
        return None

    def _tf(self, transforms: Sequence[TFSample], *, static: bool = False) -> list[Output]:
        self.stats["tf_static_messages" if static else "tf_messages"] += 1
        now = self._clock()
        out: list[Output] = []
        touched: dict[str, None] = {}
        frames: list[GroupedFrame] = []
        tree_changed = False
        for tf in transforms:
            hit = None if static else self._skeleton_joint(tf.child)
            problem = self._check_transform(tf, now, skeleton=hit is not None, static=static)
            if problem is not None:
                out += self._reject("tf", *problem)
                continue
            t_ns = int(tf.sec) * 1_000_000_000 + int(tf.nanosec)
            if hit is None:
                if t_ns == 0 and not static:
                    t_ns = round(now * 1e9)
                stored = self.tf.set_transform(
                    tf.parent, tf.child, t_ns, tf.translation, tf.rotation, static=static
                )
                self.stats["tree_transforms" if stored else "tree_ignored"] += 1
                tree_changed |= stored
                continue
            user, joint = hit
            parent = tf.parent.lstrip("/")
            if self._frame is None:
                self._frame = parent
            elif parent != self._frame:
                self.stats["other_parent"] += 1
                continue
            self.stats["transforms"] += 1
            t = t_ns * 1e-9 if t_ns > 0 else now
            x, y, z = tf.translation
            closed = self._grouper.add(t, user, joint, (float(x), float(y), float(z)))
            if closed is not None:
                frames.append(closed)
            touched[user] = None
        if touched:
            # Time without skeleton input is what ends holds: the robot's own TF does not count.
            self._last_skeleton_wall = now
        for user in touched:
            if self._grouper.complete(user):
                frames += self._grouper.flush(user)
        for frame in frames:
            out += self._skeleton_in(*frame, frame=self._frame or "")
        if tree_changed:
            out += self._drain()
        return out

    def _skeleton_joint(self, child: str) -> tuple[str, Joint] | None:
        """``(user, joint)`` of a skeleton child frame (``head_1``), None for another frame; remembered."""
        try:
            return self._joint_names[child]
        except KeyError:
            pass
        cfg = self.config
        hit = tf_skeleton_joint(child, self._tracker, mirrored=cfg.mirrored, prefix=cfg.frame_prefix)
        if len(self._joint_names) >= _MAX_NAMES:  # a flood of new names must not grow it for ever
            self._joint_names.clear()
        self._joint_names[child] = hit
        return hit

    def _skeleton(self, event: SkeletonReceived) -> list[Output]:
        """A tracked frame from another source: checked like TF, then the same path."""
        frame = str(event.frame).strip("/")
        stamp = int(event.stamp_ns)
        if not frame:
            return self._reject("tf", "bad frame", "skeleton: no frame; dropped")
        if stamp <= 0:
            return self._reject("tf", "bad stamp", f"skeleton: stamp {stamp} ns is not a ROS time; dropped")
        up = None
        if event.up is not None:
            u = np.asarray(event.up, dtype=np.float64)
            if u.shape != (3,) or not np.all(np.isfinite(u)) or not np.linalg.norm(u) > 0:
                return self._reject(
                    "tf", "invalid", f"skeleton: up {event.up!r:.80} is not a direction; dropped"
                )
            u = u / np.linalg.norm(u)
            up = (float(u[0]), float(u[1]), float(u[2]))
        if self._frame is None:
            self._frame = frame
        self._last_skeleton_wall = self._clock()
        out: list[Output] = []
        present: list[str] = []
        for user, pose in event.people.items():
            joints = pose.joints if isinstance(pose, Pose) else pose
            clean: dict[Joint, tuple[float, float, float]] = {}
            for joint, xyz in joints.items():
                p = np.asarray(xyz, dtype=np.float64)
                if (
                    p.shape != (3,)
                    or not np.all(np.isfinite(p))
                    or np.max(np.abs(p)) > self.config.max_distance
                ):
                    out += self._reject("tf", "non-finite", f"skeleton: {user} {joint}: {p!r}; dropped")
                    continue
                clean[Joint(joint)] = (float(p[0]), float(p[1]), float(p[2]))
            if clean:
                present.append(str(user))
                out += self._skeleton_in(stamp * 1e-9, str(user), clean, frame=frame, up=up)
        if event.complete:
            out += self._skeleton_in(stamp * 1e-9, None, {}, frame=frame, up=up, present=tuple(present))
        return out

    def _skeleton_in(
        self,
        t: float,
        user: str | None,
        joints: Mapping[Joint, Any],
        *,
        frame: str,
        up: tuple[float, float, float] | None = None,
        present: tuple[str, ...] = (),
    ) -> list[Output]:
        """A frame of one user in ``frame`` (``user`` None: the gaps of everyone not ``present``).

        To the recogniser now when it is in the node frame, otherwise once its transform is there (in arrival
        order).
        """
        item = _Pending(
            t,
            user,
            {j: (float(v[0]), float(v[1]), float(v[2])) for j, v in joints.items()},
            frame,
            self._clock(),
            up,
            present,
        )
        if not self._pending and (self.config.target_frame is None or frame == self.config.target_frame):
            return self._frame_in(item)
        self._pending.append(item)
        out: list[Output] = []
        if len(self._pending) > self.config.max_pending:
            dropped = self._pending.popleft()
            out += self._no_transform(dropped, f"more than {self.config.max_pending} frames waiting")
        return out + self._drain()

    def _drain(self, *, final: bool = False) -> list[Output]:
        """Hand on the waiting frames whose transform is there, in order.

        Drop those that can never get one or waited ``transform_timeout`` (every one still waiting when
        ``final``).
        """
        out: list[Output] = []
        target = self.config.target_frame
        while self._pending:
            head = self._pending[0]
            if target is None or head.frame == target or head.user is None:
                self._pending.popleft()
                out += self._frame_in(head)
                continue
            try:
                m = self.tf.lookup(target, head.frame, round(head.t * 1e9), tolerance_ns=_STAMP_TOLERANCE_NS)
            except TransformError as err:
                waited = self._clock() - head.arrived
                if final or err.kind in ("past", "loop") or waited >= self.config.transform_timeout:
                    self._pending.popleft()
                    out += self._no_transform(head, str(err))
                    continue
                break
            self._pending.popleft()
            rot, shift = m[:3, :3], m[:3, 3]
            moved = {j: rot @ np.asarray(xyz) + shift for j, xyz in head.joints.items()}
            head.joints = {j: (float(p[0]), float(p[1]), float(p[2])) for j, p in moved.items()}
            if head.up is not None:
                u = rot @ np.asarray(head.up)
                head.up = (float(u[0]), float(u[1]), float(u[2]))
            head.frame = target
            out += self._frame_in(head)
        return out

    def _no_transform(self, item: _Pending, why: str) -> list[Output]:
        if item.user is None:  # the gaps of a frame: nothing to drop
            return []
        self.stats["dropped_frames"] += 1
        return self._reject(
            "tf",
            "no transform",
            f"tf: skeleton frame of person {_excerpt(item.user)} at {item.t:.3f} s dropped: {why}",
            bad=False,
        )

    def _frame_in(self, item: _Pending) -> list[Output]:
        t, user = item.t, item.user
        if user is None:
            return self._gaps_in(item)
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
        rec = self._recognizer_for_frames(item.up)
        pose = Pose({j: np.asarray(xyz, dtype=np.float64) for j, xyz in item.joints.items()}, up=self.up)
        out: list[Output] = []
        # The recogniser reports each gesture twice: when it fires (final False) and when it is final.
        for g in rec.update_events(t, user, pose):
            out += self._final_gesture(g) if g.final else self._fired_gesture(g)
        if any(person == user for person, _, _ in rec.active()):
            self._last_active = t
        return out

    def _gaps_in(self, item: _Pending) -> list[Output]:
        """A complete frame's end: everyone tracked but not in it is missing at its time."""
        t = item.t
        if self._last_stamp is None or t >= self._last_stamp:
            self._last_stamp = t
            self._last_stamp_wall = self._clock()
        if self._recognizer is None:
            return []
        out: list[Output] = []
        for g in self._recognizer.absent_events(t, item.present):
            out += self._final_gesture(g) if g.final else self._fired_gesture(g)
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
        self.set_candidates(msg.candidates, msg.frame_id)
        self.stats["objects_updates"] += 1
        return []

    def _candidates_at(self, stamp: float) -> tuple[Candidates | None, str | None, list[Output]]:
        """The candidates in the node frame at ``stamp`` (s): (candidates, note, warnings)."""
        cands, frame, target = self._candidates, self._candidates_frame, self.target_frame
        if cands is None or frame is None or frame == target or target is None:
            return cands, None, []
        try:
            try:
                m = self.tf.lookup(target, frame, round(stamp * 1e9), tolerance_ns=_STAMP_TOLERANCE_NS)
            except TransformError as err:
                if err.kind not in ("future", "past"):
                    raise
                m = self.tf.lookup(target, frame)  # the latest transform there is
        except TransformError as err:
            note = f"no candidates in {target!r}: {err}"
            return None, note, self._reject("objects", "no transform", f"objects: {note}", bad=False)
        points = cands.points @ m[:3, :3].T + m[:3, 3]
        return replace(cands, points=points), None, []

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
        gesture, payload, _ = pending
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
        return [Resolved(answered, frame=self.target_frame, stamp=float(gesture.fired), final=True)]

    # -- gestures -----------------------------------------------------------------------------------
    def _fired_gesture(self, g: PointingGesture) -> list[Output]:
        """A gesture whose hold was just established: answered now with ``trigger="fired"``."""
        return self._gesture(g, final=False) if self.config.trigger == "fired" else []

    def _final_gesture(self, g: PointingGesture) -> list[Output]:
        """A gesture that is final: answered now with ``trigger="final"`` (else when it fired)."""
        return self._gesture(g, final=True) if self.config.trigger == "final" else []

    def _gesture(self, g: PointingGesture, *, final: bool) -> list[Output]:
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
        cands, note, out = self._candidates_at(float(g.fired))
        if cands is None:
            payload = _no_candidates_payload(g, self.resolver, note)
        else:
            payload = resolve_gesture(g, self.model, cands, config=self.resolver).to_dict()
        if request is not None:
            payload["request"] = request
        if payload.get("decision") == "ambiguous":
            self._asked = (g, payload, final)
        return out + self._publish(payload, stamp=float(g.fired), final=final)

    def _publish(self, payload: dict[str, Any], *, stamp: float, final: bool) -> list[Output]:
        self.stats["resolutions"] += 1
        out: list[Output] = [Resolved(payload, frame=self.target_frame, stamp=stamp, final=final)]
        question = payload.get("question")
        if question:
            self.stats["questions"] += 1
            out.append(Asked(str(question), payload))
        return out
