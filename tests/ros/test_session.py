"""PointingSession driven directly: typed events in, typed events out, a fake clock, no DDS.

The malformed-message tests follow one pattern: feed one bad input, check it was rejected with the
expected topic and reason and reported by one short warning, then feed a good pointing gesture and
check the session still answers it.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from deixis.errors import InputError
from deixis.gesture.synthetic import Segment, pointing_script, scripted_stream
from deixis.model import load_model
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.ros.session import (
    MAX_BYTES,
    MAX_OBJECTS_BYTES,
    AnswerReceived,
    Asked,
    ObjectsReceived,
    Output,
    Overloaded,
    PointingSession,
    RequestReceived,
    Resolved,
    SessionConfig,
    TFReceived,
    TFSample,
    UndecodableReceived,
    Warned,
)
from deixis.skeleton.joints import Joint
from deixis.skeleton.readers.rosbag import tf_joint_name
from deixis.skeleton.stream import SkeletonStream

A = (2.0, 0.8, 0.8)
B = (2.0, -0.8, 0.8)
MODEL = load_model("NI-Head-Hand")
RESOLVER = ResolverConfig(correction=False)  # the simulator's hand is exactly on the head-hand line
CANDS = Candidates.from_points(["a", "b"], np.array([A, B]), labels=["red can", "blue can"])
START = 1_700_000_000.0  # a live sensor's stamps (s)


class Clock:
    """A settable clock: the session reads time only from it."""

    def __init__(self, t: float = START) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _stream(start: float = START, target: tuple[float, float, float] = A) -> SkeletonStream:
    short = {"before": 0.5, "move": 0.4, "hold": 1.0, "after": 0.3}
    stream, _ = scripted_stream(pointing_script(target, **short), rate=30, start=start, noise=0.002, rng=0)
    return stream


def _sample(t: float, person: str, joint: Joint, xyz: Any, parent: str = "world", **kw: Any) -> TFSample:
    ns = round(t * 1e9)
    return TFSample(
        parent, f"{tf_joint_name(joint, 'deixis')}_{person}", ns // 10**9, ns % 10**9, tuple(xyz), **kw
    )


def _messages(stream: SkeletonStream, parent: str = "world") -> Iterator[tuple[float, TFReceived]]:
    for frame in stream.frames():
        samples = [
            _sample(frame.time, person, joint, (float(x), float(y), float(z)), parent)
            for person, pose in frame.people.items()
            for joint, (x, y, z) in pose.joints.items()
        ]
        yield frame.time, TFReceived(tuple(samples))


def _session(clock: Clock, candidates: Candidates | None = CANDS, **config: Any) -> PointingSession:
    config.setdefault("tracker", "deixis")
    return PointingSession(MODEL, candidates, clock=clock, config=SessionConfig(**config), resolver=RESOLVER)


def _play(session: PointingSession, clock: Clock, stream: SkeletonStream) -> list[Output]:
    """Feed the stream as one TF message per frame, 1 ms after its stamp, ticking after each."""
    out: list[Output] = []
    for t, event in _messages(stream):
        clock.t = t + 0.001
        out += session.handle(event)
        out += session.tick()
    return out


def _resolved(outputs: list[Output]) -> list[dict[str, Any]]:
    return [o.payload for o in outputs if isinstance(o, Resolved)]


def _warned(outputs: list[Output]) -> list[Warned]:
    return [o for o in outputs if isinstance(o, Warned)]


def _answers_the_next_gesture(session: PointingSession, clock: Clock, start: float = START) -> None:
    published = _resolved(_play(session, clock, _stream(start)))
    assert [(p["person"], p["arm"], p["decision"], p["target"]) for p in published] == [
        ("1", "right", "unique", "a")
    ]


# -- the good path ----------------------------------------------------------------------------------


def test_a_gesture_is_resolved_while_the_arm_is_up() -> None:
    clock = Clock()
    session = _session(clock)
    stream = _stream()
    out = _play(session, clock, stream)
    (payload,) = _resolved(out)
    assert (payload["decision"], payload["target"]) == ("unique", "a")
    assert payload["fired"] - payload["onset"] == pytest.approx(0.5, abs=0.05)
    assert payload["end"] == payload["fired"] < stream.end - 0.3  # before the arm comes down
    assert session.stats["frames"] == len(stream) and session.stats["bad_messages"] == 0
    assert session.frame == "world" and session.rejected == {}


def test_the_session_runs_without_cyclonedds() -> None:
    code = (
        "import sys; sys.modules['cyclonedds'] = None\n"
        "from deixis.ros.session import PointingSession, RequestReceived\n"
        "from deixis.model import load_model\n"
        "s = PointingSession(load_model('NI-Head-Hand'), clock=lambda: 5.0)\n"
        "assert s.handle(RequestReceived('which one?')) == [] and s.window_open\n"
        "assert 'cyclonedds' not in {m.split('.')[0] for m in sys.modules if sys.modules[m] is not None}\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


# -- malformed input: one rejection, one short warning, and the next gesture is answered ------------

_FRAME = next(iter(_stream(START - 5.0).frames()))


def _tf_with(**bad: Any) -> TFReceived:
    """A whole frame 5 s before the gesture in which the right hand's transform has ``bad`` fields."""
    samples = []
    for joint, xyz in _FRAME.people["1"].joints.items():
        s = _sample(_FRAME.time, "1", joint, (float(xyz[0]), float(xyz[1]), float(xyz[2])))
        if joint is Joint.RIGHT_HAND:
            s = dataclasses.replace(s, **bad)
        samples.append(s)
    return TFReceived(tuple(samples))


def _deep(n: int) -> str:
    return "[" * n + "]" * n


_HUGE = "1" + "0" * 400
_OBJ = '{"targets": [{"id": "a", "position": [2.0, 0.8, 0.8]}, {"id": "b", "position": [2.0, -0.8, 0.8]}]}'

MALFORMED: dict[str, tuple[Any, str, str]] = {
    # TF
    "nan translation": (_tf_with(translation=(np.nan, 0.0, 1.0)), "tf", "non-finite"),
    "inf translation": (_tf_with(translation=(0.0, np.inf, 1.0)), "tf", "non-finite"),
    "nan rotation": (_tf_with(rotation=(0.0, 0.0, 0.0, np.nan)), "tf", "non-finite"),
    "inf rotation": (_tf_with(rotation=(-np.inf, 0.0, 0.0, 1.0)), "tf", "non-finite"),
    "zero quaternion": (_tf_with(rotation=(0.0, 0.0, 0.0, 0.0)), "tf", "bad rotation"),
    "unnormalised quaternion": (_tf_with(rotation=(0.0, 0.0, 0.0, 2.0)), "tf", "bad rotation"),
    "huge translation": (_tf_with(translation=(1e300, 0.0, 1.0)), "tf", "out of range"),
    "huge rotation": (_tf_with(rotation=(1e300, 0.0, 0.0, 1.0)), "tf", "bad rotation"),
    "nanoseconds beyond a second": (_tf_with(nanosec=2_000_000_000), "tf", "bad stamp"),
    "negative stamp": (_tf_with(sec=-5), "tf", "bad stamp"),
    "stamp in the future": (_tf_with(sec=2**31 - 1), "tf", "future stamp"),
    "no parent frame": (_tf_with(parent=""), "tf", "bad frame"),
    "undecodable tf": (
        UndecodableReceived("tf", "struct.error: unpack requires 8 bytes"),
        "tf",
        "undecodable",
    ),
    # objects
    "objects: 400-digit number": (
        ObjectsReceived(f'{{"targets": [{{"id": "a", "position": [{_HUGE}, 0, 0]}}]}}'),
        "objects",
        "bad JSON",
    ),
    "objects: 1e400": (
        ObjectsReceived('{"targets": [{"id": "a", "position": [1e400, 0, 0]}]}'),
        "objects",
        "bad JSON",
    ),
    "objects: 100k-deep nesting": (
        ObjectsReceived(f'{{"targets": {_deep(100_000)}}}'),
        "objects",
        "bad JSON",
    ),
    "objects: not JSON": (ObjectsReceived("{this is not JSON"), "objects", "bad JSON"),
    "objects: oversized": (ObjectsReceived(" " * MAX_OBJECTS_BYTES + _OBJ), "objects", "too large"),
    "objects: id is an object": (
        ObjectsReceived('{"targets": [{"id": {"x": 1}, "position": [1, 2, 3]}]}'),
        "objects",
        "invalid",
    ),
    "objects: coordinates as strings": (
        ObjectsReceived('{"targets": [{"id": "a", "position": ["2", "0.8", "0.8"]}]}'),
        "objects",
        "invalid",
    ),
    "objects: coordinates as booleans": (
        ObjectsReceived('{"targets": [{"id": "a", "position": [true, false, true]}]}'),
        "objects",
        "invalid",
    ),
    "objects: label is a number": (
        ObjectsReceived('{"targets": [{"id": "a", "position": [1, 2, 3], "label": 5}]}'),
        "objects",
        "invalid",
    ),
    "objects: frame_id is a list": (
        ObjectsReceived('{"frame_id": ["world"], "targets": []}'),
        "objects",
        "invalid",
    ),
    "objects: a list": (ObjectsReceived("[1, 2, 3]"), "objects", "invalid"),
    "objects: NaN": (
        ObjectsReceived('{"targets": [{"id": "a", "position": [NaN, 0, 0]}]}'),
        "objects",
        "invalid",
    ),
    "objects: absurd coordinate": (
        ObjectsReceived('{"targets": [{"id": "a", "position": [1e300, 0, 0]}]}'),
        "objects",
        "invalid",
    ),
    "objects: lone surrogate in a label": (
        ObjectsReceived('{"targets": [{"id": "a", "position": [1, 2, 3], "label": "\\ud800"}]}'),
        "objects",
        "invalid",
    ),
    "objects: undecodable": (
        UndecodableReceived("objects", "UnicodeDecodeError: 'utf-8' codec can't decode byte 0xff"),
        "objects",
        "undecodable",
    ),
    # requests
    "request: deep nesting": (RequestReceived(f'{{"window": {_deep(30_000)}}}'), "request", "bad JSON"),
    "request: 400-digit number": (RequestReceived(f'{{"window": {_HUGE}}}'), "request", "bad JSON"),
    "request: oversized": (RequestReceived("x" * (MAX_BYTES + 1)), "request", "too large"),
    "request: multi-byte characters over the byte limit": (
        RequestReceived("é" * (MAX_BYTES // 2 + 1)),
        "request",
        "too large",
    ),
    "request: lone surrogate": (RequestReceived("which \ud800 one?"), "request", "too large"),
    "request: undecodable": (UndecodableReceived("request", "UnicodeDecodeError"), "request", "undecodable"),
    # answers (no question is waiting: the gesture below is unambiguous)
    "answer: deep nesting": (AnswerReceived(f'{{"target": {_deep(30_000)}}}'), "answer", "bad JSON"),
    "answer: 1e400": (AnswerReceived('{"target": 1e400}'), "answer", "bad JSON"),
    "answer: oversized": (AnswerReceived("a" * (MAX_BYTES + 1)), "answer", "too large"),
    "answer: target is a list": (AnswerReceived('{"target": ["a"]}'), "answer", "invalid"),
    "answer: target is a boolean": (AnswerReceived('{"target": true}'), "answer", "invalid"),
    "answer: no question waiting": (AnswerReceived("a"), "answer", "no question"),
    "answer: undecodable": (UndecodableReceived("answer", "UnicodeDecodeError"), "answer", "undecodable"),
}


@pytest.mark.parametrize("case", list(MALFORMED))
def test_a_malformed_input_is_rejected_and_the_next_gesture_answered(case: str) -> None:
    event, topic, reason = MALFORMED[case]
    clock = Clock(START - 5.0)
    session = _session(clock)
    out = session.handle(event) + session.tick()
    (warning,) = _warned(out)
    assert (warning.topic, warning.reason) == (topic, reason)
    assert len(warning.message) <= 400 and "\n" not in warning.message
    assert session.rejected == {topic: {reason: 1}} and session.stats["bad_messages"] == 1
    assert session.errors[-1] == warning.message
    assert session.candidates is CANDS  # a rejected objects message keeps the candidates
    _answers_the_next_gesture(session, clock)
    assert session.stats["bad_messages"] == 1


def test_a_bad_transform_drops_only_itself() -> None:
    clock = Clock(START - 5.0)
    session = _session(clock)
    session.handle(_tf_with(translation=(np.nan, 0.0, 1.0)))
    session.flush()
    n_joints = len(_FRAME.people["1"].joints)
    assert session.stats["transforms"] == n_joints - 1 and session.stats["frames"] == 1


def test_a_bad_first_transform_does_not_set_the_frame() -> None:
    clock = Clock(START - 5.0)
    session = _session(clock)
    session.handle(
        TFReceived(
            (
                _sample(
                    START - 5.0,
                    "1",
                    Joint.HEAD,
                    (1.0, 0.0, 1.0),
                    parent="elsewhere",
                    rotation=(0.0, 0.0, 0.0, 0.0),
                ),
            )
        )
    )
    assert session.frame is None
    _answers_the_next_gesture(session, clock)
    assert session.frame == "world"


def test_a_request_with_a_bad_window_opens_the_default_window() -> None:
    clock = Clock(START - 5.0)
    session = _session(clock, listen="request")
    (warning,) = _warned(session.handle(RequestReceived('{"window": "soon"}')))
    assert warning.reason == "invalid" and "'soon'" in warning.message and "using 30" in warning.message
    assert session.window_open
    published = _resolved(_play(session, clock, _stream(START - 4.0)))
    assert [(p["target"], p["request"]) for p in published] == [("a", '{"window": "soon"}')]


def test_plain_text_requests_are_not_json() -> None:
    clock = Clock()
    session = _session(clock)
    for text in ("which one?", "[1, 2", "", "7"):
        assert session.handle(RequestReceived(text)) == [] and session.window_open
    assert session.stats["requests"] == 4 and session.stats["bad_messages"] == 0


# -- warnings: clipped, rate-limited, counted -------------------------------------------------------


def test_a_huge_payload_gives_one_short_line() -> None:
    clock = Clock()
    session = _session(clock)
    text = '{"targets": [{"id": "[bold red]x[/]\\n", "position": "' + "y" * 200_000 + '"}]}'
    (warning,) = _warned(session.handle(ObjectsReceived(text)))
    assert warning.reason == "invalid" and len(warning.message) <= 400
    assert "\n" not in warning.message and "characters)" in warning.message
    assert "targets[0]" in warning.message


def test_warnings_are_rate_limited_per_topic_and_reason() -> None:
    clock = Clock()
    session = _session(clock, warn_interval=10.0)
    warned: list[Warned] = []
    for _ in range(100):
        warned += _warned(session.handle(ObjectsReceived("not JSON")))
        clock.t += 0.01
    assert len(warned) == 1
    # Another reason on the same topic, or the same reason on another topic, has its own limit.
    warned += _warned(session.handle(ObjectsReceived('{"targets": 5}')))
    warned += _warned(session.handle(AnswerReceived('{"target": {"deep": [[[[[[[[[[1]]]]]]]]]]}}')))
    assert [(w.topic, w.reason) for w in warned] == [
        ("objects", "bad JSON"),
        ("objects", "invalid"),
        ("answer", "bad JSON"),
    ]
    clock.t += 10.0
    (again,) = _warned(session.handle(ObjectsReceived("still not JSON")))
    assert "[99 more like this in the last 11 s, not shown]" in again.message
    assert session.rejected == {"objects": {"bad JSON": 101, "invalid": 1}, "answer": {"bad JSON": 1}}
    assert session.stats["bad_messages"] == 103 and len(session.errors) == 20


# -- objects and frames ------------------------------------------------------------------------------


def test_objects_in_a_frame_the_tree_does_not_know_answer_none_with_a_warning() -> None:
    clock = Clock(START - 5.0)
    session = _session(clock)
    far = '{"frame_id": "map", "targets": [{"id": "z", "position": [9, 9, 9]}]}'
    assert session.handle(ObjectsReceived(far)) == []
    assert session.candidates_frame == "map" and session.stats["objects_updates"] == 1
    out = _play(session, clock, _stream(START - 4.0))
    (warning,) = _warned(out)
    assert (warning.topic, warning.reason) == ("objects", "no transform")
    assert "'map'" in warning.message and "'world'" in warning.message
    (payload,) = _resolved(out)
    assert payload["decision"] == "none" and "no candidates in 'world'" in payload["note"]
    # A missing transform is reported, not counted as a malformed message.
    assert session.stats["bad_messages"] == 0 and session.rejected == {"objects": {"no transform": 1}}
    # Objects without a frame are in the node frame: answered again.
    session.handle(ObjectsReceived('{"targets": [{"id": "c", "position": [2.0, 0.8, 0.8]}]}'))
    assert [p["target"] for p in _resolved(_play(session, clock, _stream(START)))] == ["c"]


def test_objects_in_the_skeleton_frame_before_the_first_tf_are_used() -> None:
    clock = Clock(START - 5.0)
    session = _session(clock, candidates=None)
    text = json.dumps(
        {"frame_id": "/world", "objects": [{"id": "can", "points": [A, list(np.add(A, 0.02))]}]}
    )
    assert session.handle(ObjectsReceived(text)) == [] and session.candidates_frame == "world"
    out = _play(session, clock, _stream(START - 4.0))
    assert _warned(out) == []
    assert [(p["decision"], p["target"]) for p in _resolved(out)] == [("unique", "can")]
    assert session.stats["objects_updates"] == 1


def test_objects_in_another_frame_are_transformed_through_the_tree() -> None:
    # The skeleton frame "world" hangs under "map" at (10, 0, 0): the same cans 10 m further along x.
    clock = Clock(START - 5.0)
    session = _session(clock, candidates=None)
    static = TFReceived((TFSample("map", "world", 0, 0, (10.0, 0.0, 0.0)),), static=True)
    assert session.handle(static) == [] and session.stats["tree_transforms"] == 1
    moved = {"frame_id": "map", "targets": [{"id": "a", "position": list(np.add(A, (10, 0, 0)))}]}
    session.handle(ObjectsReceived(json.dumps(moved)))
    out = _play(session, clock, _stream(START - 4.0))
    (payload,) = _resolved(out)
    assert (payload["decision"], payload["target"]) == ("unique", "a")
    np.testing.assert_allclose(payload["candidates"][0]["position"], A, atol=1e-9)  # in the node frame


# -- questions and answers ---------------------------------------------------------------------------

NEAR = Candidates.from_points(
    ["a", "a2", "b"], np.array([A, np.add(A, (0.0, 0.03, 0.0)), B]), ["red can", "blue can", "far can"]
)
# The cans 3 cm apart are both within the threshold (D < 0.1 for the paper's model, uncorrected),
# the far one is not (D > 5): ambiguous between a and a2 by construction.
AMBIGUOUS = ResolverConfig(correction=False, rule="threshold", d_thresh=3.0)


def _asked(
    clock: Clock,
    model: Any = MODEL,
    candidates: Candidates = NEAR,
    resolver: ResolverConfig = AMBIGUOUS,
) -> tuple[PointingSession, dict[str, Any]]:
    config = SessionConfig(tracker="deixis")
    session = PointingSession(model, candidates, clock=clock, config=config, resolver=resolver)
    out = _play(session, clock, _stream())
    (payload,) = _resolved(out)
    assert payload["decision"] == "ambiguous" and sorted(payload["ambiguous"]) == ["a", "a2"]
    (question,) = [o for o in out if isinstance(o, Asked)]
    assert question.question == payload["question"] and session.pending_question == payload
    return session, payload


def test_an_answer_outside_the_question_is_ignored() -> None:
    clock = Clock()
    session, asked = _asked(clock)
    warned: list[Warned] = []
    for text in ("b", '{"target": "b"}', "nothing"):
        out = session.handle(AnswerReceived(text))
        assert _resolved(out) == []
        warned += _warned(out)
    assert [w.reason for w in warned] == ["not asked"]  # the next two within warn_interval: counted only
    assert "'a'" in warned[0].message and "'a2'" in warned[0].message
    assert session.rejected == {"answer": {"not asked": 3}}
    assert session.pending_question == asked  # still waiting
    (answered,) = _resolved(session.handle(AnswerReceived(' {"target": "a2"} ')))
    assert (answered["decision"], answered["target"], answered["answered"]) == ("unique", "a2", True)
    assert answered["adapted"] is False  # the paper's model does not learn
    assert session.pending_question is None and session.stats["answers"] == 1
    (late,) = _warned(session.handle(AnswerReceived("a")))
    assert late.reason == "no question"


def test_answers_update_an_adaptive_model() -> None:
    from deixis.model.adaptive import AdaptiveErrorModel
    from deixis.sim.people import SyntheticPerson

    rng = np.random.default_rng(3)
    joints: dict[Any, list[np.ndarray]] = {}
    targets, subjects = [], []
    for k in range(6):
        person = SyntheticPerson(height=1.6 + 0.05 * k)
        for _ in range(8):
            t = np.array([rng.uniform(1.8, 3.0), rng.uniform(-1.0, 1.0), rng.uniform(0.5, 1.5)])
            e = rng.normal(0.0, 0.03, 2)
            pose = person.point_at(t, errors={"head-hand": (e[0], e[1])})
            for j, p in pose.joints.items():
                joints.setdefault(j, []).append(p)
            targets.append(t)
            subjects.append(f"p{k}")
    model = AdaptiveErrorModel(["head-hand"], degree=0, max_error_deg=None).fit(
        {j: np.stack(v) for j, v in joints.items()}, np.stack(targets), subjects=np.array(subjects)
    )
    clock = Clock()
    # Two candidates only, and a threshold no corrected distance of them reaches: ambiguous for any fit.
    near = Candidates.from_points(["a", "a2"], np.array([A, np.add(A, (0.0, 0.03, 0.0))]))
    session, _ = _asked(clock, model, near, ResolverConfig(rule="threshold", d_thresh=50.0))
    (answered,) = _resolved(session.handle(AnswerReceived('{"target": "a"}')))
    assert answered["adapted"] is True and model.n_updates_ == 1 and session.stats["adaptations"] == 1


# -- windows and time -------------------------------------------------------------------------------


def test_a_request_window_that_expires_says_none() -> None:
    clock = Clock()
    session = _session(clock, listen="request")
    rest, _ = scripted_stream(pointing_script(A)[:1], rate=30, start=START)
    _play(session, clock, rest)
    session.handle(RequestReceived('{"window": 0.2}'))
    clock.t += 0.1
    assert _resolved(session.tick()) == []
    clock.t += 0.15
    (payload,) = _resolved(session.tick())
    assert payload["decision"] == "none" and payload["person"] is None and "within 0.2 s" in payload["note"]
    assert not session.window_open and session.stats["timeouts"] == 1


def test_tick_within_asks_for_a_tick_while_a_frame_is_open() -> None:
    clock = Clock()
    session = _session(clock, flush_after=0.05)
    assert session.tick_within() is None
    session.handle(TFReceived((_sample(START, "1", Joint.HEAD, (1.0, 0.0, 1.0)),)))
    assert session.tick_within() == 0.05
    clock.t += 0.06
    session.tick()
    assert session.tick_within() is None and session.stats["frames"] == 1


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"max_bytes": 0}, "max_bytes"),
        ({"max_depth": True}, "max_depth"),
        ({"max_distance": float("inf")}, "max_distance"),
        ({"max_future": -1.0}, "max_future"),
        ({"warn_interval": float("nan")}, "warn_interval"),
    ],
)
def test_bad_session_config(changes: dict[str, object], match: str) -> None:
    with pytest.raises(InputError, match=match):
        SessionConfig(**changes)  # type: ignore[arg-type]


def test_unknown_events_are_a_programming_error() -> None:
    session = _session(Clock())
    with pytest.raises(InputError, match="not a session input event"):
        session.handle("tf")  # type: ignore[arg-type]


class _Refuses:
    """The paper's model, with an ``update`` that refuses its input (as a model's own check would)."""

    def __getattr__(self, name: str) -> Any:
        return getattr(MODEL, name)

    def update(self, pose: Any, target: Any, *, arm: str) -> bool:
        raise InputError("this model refuses the pose")


def test_a_deixis_error_from_deeper_down_rejects_the_input_and_the_session_goes_on() -> None:
    clock = Clock()
    session, _ = _asked(clock, _Refuses())
    (warning,) = _warned(session.handle(AnswerReceived("a")))
    assert (warning.topic, warning.reason) == ("answer", "invalid") and "refuses the pose" in warning.message
    (again,) = _resolved(_play(session, clock, _stream(START + 10.0)))
    assert again["decision"] == "ambiguous" and session.pending_question == again


def test_messages_the_transport_dropped_are_counted_and_warned_not_bad() -> None:
    clock = Clock()
    session = _session(clock, warn_interval=10.0)
    (warning,) = _warned(session.handle(Overloaded("tf", 5, "120 messages still waiting")))
    assert (warning.topic, warning.reason) == ("tf", "overload")
    assert "5 message(s) dropped unread" in warning.message and "120 messages" in warning.message
    assert _warned(session.handle(Overloaded("tf", 2, "more"))) == []  # rate-limited, still counted
    assert session.stats["overload_dropped"] == 7 and session.rejected["tf"]["overload"] == 7
    assert session.stats["bad_messages"] == 0  # not malformed: the node was behind
    assert session.handle(Overloaded("tf", 0, "nothing")) == []
    _answers_the_next_gesture(session, clock)


def _when_published(
    session: PointingSession, clock: Clock, stream: SkeletonStream
) -> list[tuple[float, dict[str, Any]]]:
    out = []
    for t, event in _messages(stream):
        clock.t = t + 0.001
        out += [(t, p) for p in _resolved(session.handle(event) + session.tick())]
    return out


def _two_gestures() -> SkeletonStream:
    short = {"before": 0.5, "move": 0.4, "hold": 1.0, "after": 1.5}
    script = (
        pointing_script(A, **short) + [Segment("move", 0.4)] + pointing_script(B, arm="left", **short)[2:]
    )
    stream, _ = scripted_stream(script, rate=30, start=START, noise=0.002, rng=3)
    return stream


def test_the_fired_trigger_answers_each_gesture_once_at_the_frame_it_fires() -> None:
    clock = Clock()
    got = _when_published(_session(clock), clock, _two_gestures())
    assert [(p["arm"], p["target"], p["final"]) for _, p in got] == [
        ("right", "a", False),
        ("left", "b", False),
    ]
    for t, p in got:
        assert p["end"] == p["fired"] == pytest.approx(t, abs=1e-5)  # the frame that established the hold
        assert p["fired"] - p["onset"] == pytest.approx(0.5, abs=0.04)  # hold_time


def test_the_final_trigger_answers_half_a_second_to_a_second_after_the_hold_ends() -> None:
    clock = Clock()
    got = _when_published(_session(clock, trigger="final"), clock, _two_gestures())
    assert [(p["arm"], p["target"], p["final"]) for _, p in got] == [
        ("right", "a", True),
        ("left", "b", True),
    ]
    for t, p in got:
        assert 0.5 <= t - p["end"] <= 1.0, t - p["end"]
