"""PointingSession with a TF tree: a target frame, /tf_static and /tf, skeleton frames that wait for
their transform, candidates in other frames, up from the frame, and the typed events for other sources.

The reference is the same pointing given directly in the target frame (no tree): the session must
answer identically, up to rounding.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from deixis.gesture.synthetic import pointing_script, scripted_stream
from deixis.model import load_model
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.ros.session import (
    AnswerReceived,
    CandidatesReceived,
    ObjectsReceived,
    Output,
    PointingSession,
    Resolved,
    SessionConfig,
    SkeletonReceived,
    TFReceived,
    TFSample,
    Warned,
)
from deixis.skeleton.readers.rosbag import tf_joint_name
from deixis.skeleton.stream import SkeletonStream

A = (2.0, 0.8, 0.8)
B = (2.0, -0.8, 0.8)
MODEL = load_model("NI-Head-Hand")
RESOLVER = ResolverConfig(correction=False)
CANDS = Candidates.from_points(["a", "b"], np.array([A, B]), labels=["red can", "blue can"])
START = 1_700_000_000.0
# A level camera 1.3 m up, 0.2 m behind base_link, yawed 10 degrees: optical z forward, x right, y down.
OPTICAL2BASE = Rotation.from_euler("z", 10, degrees=True) * Rotation.from_matrix(
    [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
)
CAMERA_IN_BASE = np.array([-0.2, 0.05, 1.3])


class Clock:
    def __init__(self, t: float = START) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _stream(start: float = START, target: tuple[float, float, float] = A) -> SkeletonStream:
    short = {"before": 0.5, "move": 0.4, "hold": 1.0, "after": 0.3}
    stream, _ = scripted_stream(pointing_script(target, **short), rate=30, start=start, noise=0.002, rng=0)
    return stream


def _in_optical(stream: SkeletonStream) -> SkeletonStream:
    rot = OPTICAL2BASE.as_matrix().T
    return stream.transformed(rot, -rot @ CAMERA_IN_BASE, frame="camera_color_optical_frame")


def _tf_messages(stream: SkeletonStream) -> Iterator[tuple[float, TFReceived]]:
    for frame in stream.frames():
        ns = round(frame.time * 1e9)
        samples = tuple(
            TFSample(
                stream.frame,
                f"{tf_joint_name(joint, 'deixis')}_{person}",
                ns // 10**9,
                ns % 10**9,
                (float(x), float(y), float(z)),
            )
            for person, pose in frame.people.items()
            for joint, (x, y, z) in pose.joints.items()
        )
        yield frame.time, TFReceived(samples)


def _camera_tree(static: bool = True, stamp: float = 0.0) -> TFReceived:
    """base_link -> camera_link (translation) -> camera_color_optical_frame (rotation)."""
    ns = round(stamp * 1e9)
    q = OPTICAL2BASE.as_quat()
    return TFReceived(
        (
            TFSample("base_link", "camera_link", ns // 10**9, ns % 10**9, tuple(CAMERA_IN_BASE)),
            TFSample(
                "camera_link",
                "camera_color_optical_frame",
                ns // 10**9,
                ns % 10**9,
                (0.0, 0.0, 0.0),
                (float(q[0]), float(q[1]), float(q[2]), float(q[3])),
            ),
        ),
        static=static,
    )


def _session(clock: Clock, candidates: Candidates | None = CANDS, **config: Any) -> PointingSession:
    config.setdefault("tracker", "deixis")
    return PointingSession(MODEL, candidates, clock=clock, config=SessionConfig(**config), resolver=RESOLVER)


def _play(session: PointingSession, clock: Clock, stream: SkeletonStream, lag: float = 0.001) -> list[Output]:
    out: list[Output] = []
    for t, event in _tf_messages(stream):
        clock.t = t + lag
        out += session.handle(event)
        out += session.tick()
    return out


def _resolved(outputs: list[Output]) -> list[Resolved]:
    return [o for o in outputs if isinstance(o, Resolved)]


def _warned(outputs: list[Output]) -> list[Warned]:
    return [o for o in outputs if isinstance(o, Warned)]


def _reference() -> dict[str, Any]:
    """The gesture resolved with the skeleton given in base_link itself."""
    clock = Clock()
    (ref,) = _resolved(_play(_session(clock), clock, _stream().transformed(np.eye(3), frame="base_link")))
    return ref.payload


def _same_answer(ours: dict[str, Any], ref: dict[str, Any]) -> None:
    assert (ours["decision"], ours["target"]) == (ref["decision"], ref["target"])
    np.testing.assert_allclose(ours["ray"]["origin"], ref["ray"]["origin"], atol=1e-9)
    np.testing.assert_allclose(ours["ray"]["direction"], ref["ray"]["direction"], atol=1e-9)
    for c_ours, c_ref in zip(ours["candidates"], ref["candidates"], strict=True):
        assert c_ours["id"] == c_ref["id"]
        assert c_ours["distance"] == pytest.approx(c_ref["distance"], abs=1e-6)
    assert ours["fired"] == pytest.approx(ref["fired"], abs=1e-6)


def test_a_skeleton_in_the_camera_frame_is_answered_in_the_target_frame() -> None:
    clock = Clock()
    session = _session(clock, target_frame="base_link")
    assert session.handle(_camera_tree(static=True)) == []
    out = _play(session, clock, _in_optical(_stream()))
    (res,) = _resolved(out)
    assert _warned(out) == []
    assert res.frame == "base_link" and session.frame == "camera_color_optical_frame"
    assert res.final is False and res.stamp == pytest.approx(res.payload["fired"])
    _same_answer(res.payload, _reference())
    np.testing.assert_allclose(session.up, [0.0, 0.0, 1.0])  # REP 103: base_link is z up
    assert session.stats["tf_static_messages"] == 1 and session.stats["tree_transforms"] == 2


def test_frames_wait_for_a_transform_that_comes_after_them() -> None:
    # The robot's TF (dynamic here) arrives 0.2 s after the skeleton frames it is needed for.
    clock = Clock()
    session = _session(clock, target_frame="base_link", transform_timeout=1.0)
    stream = _in_optical(_stream())
    times = [f.time for f in stream.frames()]
    out: list[Output] = []
    pending_seen = 0
    tf_due = [times[0] - 0.2, *times]  # one before the first frame, then at every frame's stamp
    k = 0
    for t, event in _tf_messages(stream):
        clock.t = t + 0.001
        while k < len(tf_due) and tf_due[k] <= t - 0.2:
            out += session.handle(_camera_tree(static=False, stamp=tf_due[k]))
            k += 1
        out += session.handle(event)
        pending_seen = max(pending_seen, session.pending_frames)
        out += session.tick()
    while k < len(tf_due):
        clock.t += 0.01
        out += session.handle(_camera_tree(static=False, stamp=tf_due[k]))
        k += 1
    out += session.flush()
    assert pending_seen >= 6  # 0.2 s of frames at 30 Hz waited
    assert _warned(out) == [] and session.stats["dropped_frames"] == 0
    (res,) = _resolved(out)
    _same_answer(res.payload, _reference())
    assert session.stats["frames"] == len(stream)


def test_a_transform_that_never_comes_drops_frames_with_one_warning() -> None:
    clock = Clock()
    session = _session(clock, target_frame="base_link", transform_timeout=0.3, warn_interval=10.0)
    out = _play(session, clock, _in_optical(_stream()))
    assert _resolved(out) == []
    warnings = _warned(out)
    assert [(w.topic, w.reason) for w in warnings] == [("tf", "no transform")]
    assert "'camera_color_optical_frame' does not exist" in warnings[0].message
    n = session.stats["dropped_frames"]
    assert n >= len(_stream()) - 10 and session.stats["bad_messages"] == 0
    assert session.rejected == {"tf": {"no transform": n}}
    # The camera's static transform comes at last: the next gesture is answered.
    session.handle(_camera_tree(static=True))
    out = _play(session, clock, _in_optical(_stream(START + 5.0)))
    assert [r.payload["target"] for r in _resolved(out)] == ["a"]


def test_frames_older_than_the_cache_are_dropped_at_once() -> None:
    clock = Clock()
    session = _session(clock, target_frame="base_link", tf_cache_time=1.0, transform_timeout=30.0)
    session.handle(_camera_tree(static=False, stamp=START + 10.0))
    session.handle(_camera_tree(static=False, stamp=START + 10.5))
    out: list[Output] = []
    for _, event in list(_tf_messages(_in_optical(_stream())))[:3]:
        clock.t = START + 10.6
        out += session.handle(event)
    assert session.pending_frames == 0 and session.stats["dropped_frames"] == 3
    assert "tf2 does not extrapolate" in _warned(out)[0].message


def test_an_optical_skeleton_frame_is_y_down() -> None:
    # No target frame: the node frame is the camera's optical frame, so up is -y (REP 103).
    clock = Clock()
    rot = OPTICAL2BASE.as_matrix().T
    in_optical = Candidates.from_points(["a", "b"], (np.array([A, B]) - CAMERA_IN_BASE) @ rot.T)
    session = _session(clock, candidates=in_optical)
    out = _play(session, clock, _in_optical(_stream()))
    np.testing.assert_allclose(session.up, [0.0, -1.0, 0.0])
    (res,) = _resolved(out)
    assert res.frame == "camera_color_optical_frame" and res.payload["target"] == "a"


def test_static_transforms_are_checked_but_may_be_stamped_zero_or_late() -> None:
    clock = Clock()
    session = _session(clock)
    bad = TFReceived(
        (
            TFSample("base_link", "laser", 0, 0, (float("nan"), 0.0, 0.0)),
            TFSample("base_link", "base_link", 0, 0, (0.0, 0.0, 0.0)),
            TFSample("base_link", "imu", 0, 0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)),
            TFSample("base_link", "gps", int(START) + 10_000, 0, (0.0, 0.0, 0.0)),  # far future: fine
            TFSample("map", "utm_anchor", 0, 0, (500_000.0, 5_000_000.0, 0.0)),  # beyond 1000 m: fine
        ),
        static=True,
    )
    out = session.handle(bad)
    assert session.rejected == {"tf": {"non-finite": 1, "bad frame": 1, "bad rotation": 1}}
    assert len(_warned(out)) == 3 and session.stats["tree_transforms"] == 2
    assert session.tf.frames() == ("base_link", "gps", "map", "utm_anchor")


def test_too_many_waiting_frames_drop_the_oldest() -> None:
    clock = Clock()
    session = _session(clock, target_frame="base_link", max_pending=5, transform_timeout=60.0)
    out = _play(session, clock, _in_optical(_stream()))
    assert session.pending_frames == 5
    assert session.stats["dropped_frames"] == len(_stream()) - 5
    assert "more than 5 frames waiting" in _warned(out)[0].message


def test_typed_events_from_another_source_take_the_same_path() -> None:
    # A camera pipeline: skeletons as SkeletonReceived in the optical frame, candidates as
    # CandidatesReceived in base_link; the answer is the one TF and objects messages give.
    clock = Clock()
    session = _session(clock, candidates=None, target_frame="base_link")
    session.handle(_camera_tree(static=True))
    assert session.handle(CandidatesReceived(CANDS, "base_link")) == []
    out: list[Output] = []
    stream = _in_optical(_stream())
    for frame in stream.frames():
        clock.t = frame.time + 0.001
        out += session.handle(SkeletonReceived(round(frame.time * 1e9), stream.frame, frame.people))
        out += session.tick()
    (res,) = _resolved(out)
    _same_answer(res.payload, _reference())
    bad = session.handle(SkeletonReceived(0, "x", {}))
    assert [(w.topic, w.reason) for w in _warned(bad)] == [("tf", "bad stamp")]


def test_final_flags() -> None:
    # trigger final: final; an answer to an ambiguous one: final and answered.
    clock = Clock()
    session = _session(clock, trigger="final")
    out = _play(session, clock, _stream()) + session.flush()
    (res,) = _resolved(out)
    assert res.final is True and res.frame == "world"
    near = Candidates.from_points(["a", "a2"], np.array([A, np.add(A, (0.0, 0.03, 0.0))]))
    clock = Clock()
    session = PointingSession(
        MODEL,
        near,
        clock=clock,
        config=SessionConfig(tracker="deixis"),
        resolver=ResolverConfig(correction=False, rule="threshold"),
    )
    (asked,) = _resolved(_play(session, clock, _stream()))
    assert asked.payload["decision"] == "ambiguous" and asked.final is False
    (answered,) = _resolved(session.handle(AnswerReceived("a2")))
    assert answered.final is True and answered.stamp == asked.stamp and answered.frame == "world"


def test_objects_in_a_moving_frame_use_the_transform_at_the_gesture() -> None:
    # Candidates in "map"; base_link moves in map (odometry). At the gesture base_link is at x = 1,
    # so the can at map x = 3 is at base_link x = 2: target a.
    clock = Clock()
    session = _session(clock, candidates=None, target_frame="base_link")
    for k in range(60):  # 2 s of odometry from START - 0.5 s: base_link at x = 1 all along
        t = START - 0.5 + k / 30
        ns = round(t * 1e9)
        session.handle(TFReceived((TFSample("map", "base_link", ns // 10**9, ns % 10**9, (1.0, 0.0, 0.0)),)))
    moved = {"frame_id": "map", "targets": [{"id": "a", "position": [A[0] + 1.0, A[1], A[2]]}]}
    session.handle(ObjectsReceived(str(moved).replace("'", '"')))
    out = _play(session, clock, _stream().transformed(np.eye(3), frame="base_link"))
    (res,) = _resolved(out)
    assert res.payload["target"] == "a"
    np.testing.assert_allclose(res.payload["candidates"][0]["position"], A, atol=1e-9)


def test_the_robots_own_tf_does_not_keep_a_hold_open() -> None:
    # trigger final: the answer comes when nobody has been tracked for a while. A robot's TF keeps
    # flowing at 50 Hz after the person left; it must not count as skeleton input.
    clock = Clock()
    session = _session(clock, trigger="final")
    short = {"before": 0.5, "move": 0.4, "hold": 1.0, "after": 0.2}
    stream, _ = scripted_stream(pointing_script(A, **short), rate=30, start=START, noise=0.002, rng=0)
    out = _play(session, clock, stream)
    assert _resolved(out) == []
    t = clock.t
    for k in range(150):
        clock.t = t + k / 50
        ns = round(clock.t * 1e9)
        out += session.handle(
            TFReceived((TFSample("odom", "base_link", ns // 10**9, ns % 10**9, (k * 0.01, 0, 0)),))
        )
        out += session.tick()
    assert [r.payload["target"] for r in _resolved(out)] == ["a"]
    assert session.stats["tree_transforms"] == 150


def test_a_typed_source_names_the_frame() -> None:
    clock = Clock()
    session = _session(clock)
    out: list[Output] = []
    stream = _stream()
    for frame in stream.frames():
        clock.t = frame.time + 0.001
        out += session.handle(SkeletonReceived(round(frame.time * 1e9), "camera_link", frame.people))
        out += session.tick()
    (res,) = _resolved(out)
    assert res.frame == "camera_link" == session.frame and res.payload["target"] == "a"
