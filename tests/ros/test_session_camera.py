"""PointingSession fed as the node feeds it from a camera: complete frames (everyone in view, so a missing
person is a gap), "up" measured by the source, and time that passes by the frames' stamps while a frame is
on its way.

The reference is what :meth:`deixis.rgbd.pipeline.RGBDPipeline.decide` does with the same poses: the
online recogniser's ``update_frame_events`` with the plane's up, each event resolved with
``resolve_gesture`` against the candidates of the moment. The session must give the same payloads.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from deixis.gesture.pipeline import resolve_gesture
from deixis.gesture.recognizer import GestureConfig, OnlineRecognizer
from deixis.gesture.synthetic import Segment, pointing_script, scripted_stream
from deixis.model import load_model
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.ros.session import (
    CandidatesReceived,
    InvalidReceived,
    PointingSession,
    Resolved,
    SessionConfig,
    SkeletonReceived,
)
from deixis.skeleton.pose import Pose

A = (2.0, 0.8, 0.8)
B = (2.0, -0.8, 0.8)
MODEL = load_model("NI-Head-Hand")
RESOLVER = ResolverConfig(correction=False)
CANDS = Candidates.from_points(["a", "b"], np.array([A, B]))
START = 1_700_000_000.0
UP = (0.02, -0.03, 0.999)  # a plane's normal: not quite the frame's z


class Clock:
    def __init__(self, t: float = START) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def _frames(missing: range = range(0)) -> list[tuple[float, Pose | None]]:
    """Two pointings (A, then B with a short break in tracking during the second hold)."""
    short = {"before": 0.5, "move": 0.4, "hold": 1.0, "after": 0.3}
    script = (
        pointing_script(A, **short) + [Segment("move", 0.4)] + pointing_script(B, arm="left", **short)[2:]
    )
    stream, _ = scripted_stream(script, rate=30, start=START, noise=0.002, rng=3)
    out = []
    for i, f in enumerate(stream.frames()):
        pose = next(iter(f.people.values()), None)
        out.append((f.time, None if i in missing else pose))
    return out


def _reference(frames: list[tuple[float, Pose | None]], trigger: str) -> list[dict[str, Any]]:
    rec = OnlineRecognizer(GestureConfig(), up=np.asarray(UP) / np.linalg.norm(UP))
    out = []
    for t, pose in frames:
        people = {} if pose is None else {"0": Pose(pose.joints, up=UP)}
        for g in rec.update_frame_events(t, people):
            if g.final == (trigger == "final"):
                out.append(resolve_gesture(g, MODEL, CANDS, config=RESOLVER).to_dict())
    if trigger == "final":  # the end of the stream (RGBDPipeline.finish)
        out += [resolve_gesture(g, MODEL, CANDS, config=RESOLVER).to_dict() for g in rec.flush()]
    return out


def _session(trigger: str, clock: Clock, **config: Any) -> PointingSession:
    return PointingSession(
        MODEL,
        clock=clock,
        config=SessionConfig(trigger=trigger, **config),
        resolver=RESOLVER,  # type: ignore[arg-type]
    )


@pytest.mark.parametrize("trigger", ["fired", "final"])
@pytest.mark.parametrize("missing", [range(0), range(75, 80), range(70, 90)])
def test_complete_frames_answer_as_the_rgbd_pipeline_decides(trigger: str, missing: range) -> None:
    frames = _frames(missing)
    expected = _reference(frames, trigger)
    clock = Clock()
    session = _session(trigger, clock)
    got: list[dict[str, Any]] = []
    for t, pose in frames:
        clock.t = t + 0.05  # a frame reaches the session 50 ms after its stamp
        got += [
            o.payload for o in session.handle(CandidatesReceived(CANDS, "camera")) if isinstance(o, Resolved)
        ]
        people = {} if pose is None else {"0": pose}
        event = SkeletonReceived(round(t * 1e9), "camera", people, complete=True, up=UP)
        got += [o.payload for o in session.handle(event) if isinstance(o, Resolved)]
        got += [o.payload for o in session.tick(skeleton_due=True) if isinstance(o, Resolved)]
    clock.t += 5.0
    got += [o.payload for o in session.tick() if isinstance(o, Resolved)]  # the camera stopped: holds end
    # The last gesture ends with the stream: deixis run's finish() makes it final there, the node's clock
    # here (the camera stopped); the same hold either way.
    assert got == expected
    assert len(got) == 2
    np.testing.assert_allclose(session.up, np.asarray(UP) / np.linalg.norm(UP))
    assert session.stats["bad_messages"] == 0


def test_a_configured_up_wins_over_the_measured_one() -> None:
    clock = Clock()
    session = _session("fired", clock, up=(0.0, 0.0, 1.0))
    t, pose = _frames()[0]
    session.handle(SkeletonReceived(round(t * 1e9), "camera", {"0": pose}, complete=True, up=UP))
    np.testing.assert_allclose(session.up, (0.0, 0.0, 1.0))
    bad = session.handle(
        SkeletonReceived(round(t * 1e9) + 1, "camera", {}, complete=True, up=(0.0, 0.0, 0.0))
    )
    assert session.rejected["tf"] == {"invalid": 1} and bad


def test_holds_end_by_the_clock_only_when_no_frame_is_on_its_way() -> None:
    frames = _frames()
    clock = Clock()
    session = _session("final", clock)
    fired = 0
    for t, pose in frames[:50]:  # into the first hold (it fires at frame 41)
        clock.t = t
        out = session.handle(SkeletonReceived(round(t * 1e9), "camera", {"0": pose}, complete=True, up=UP))
        fired += len(out)
    assert session._recognizer is not None and session._recognizer.active()
    clock.t += 3.0  # a slow frame: the pipeline is still at it
    assert session.tick(skeleton_due=True) == []
    assert session._recognizer.active()
    finals = [o for o in session.tick() if isinstance(o, Resolved)]  # nothing on its way: it ends
    assert len(finals) == 1 and finals[0].final


def test_a_transport_rejection_is_counted_and_warned() -> None:
    session = _session("fired", Clock())
    out = session.handle(
        InvalidReceived("camera", "invalid", "colour image: encoding 'yuv422' is not one of rgb8")
    )
    assert session.rejected == {"camera": {"invalid": 1}} and session.stats["bad_messages"] == 1
    assert len(out) == 1 and "yuv422" in out[0].message  # type: ignore[union-attr]
