"""resolve_recording: a synthetic recording with two gestures at known targets, resolved end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from deixis.gesture.pipeline import resolve_recording
from deixis.gesture.recognizer import GestureConfig
from deixis.gesture.synthetic import Segment, pointing_script, scripted_stream
from deixis.model import load_model
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig

A = (2.0, 0.8, 0.8)
B = (2.0, -0.8, 0.8)


def _recording() -> tuple:  # type: ignore[type-arg]
    script = pointing_script(A) + [Segment("move", 0.6)] + pointing_script(B, arm="left")[2:]
    return scripted_stream(script, rate=30, noise=0.002, rng=0)


def test_two_gestures_two_targets() -> None:
    stream, holds = _recording()
    cands = Candidates.from_points(["a", "b"], np.array([A, B]), labels=["red can", "blue can"])
    # Simulated poses put the hand exactly on the head-hand line: score that ray, uncorrected.
    results = resolve_recording(
        stream, load_model("NI-Head-Hand"), cands, config=ResolverConfig(correction=False)
    )
    assert [(r.arm, r.decision, r.target) for r in results] == [
        ("right", "unique", "a"),
        ("left", "unique", "b"),
    ]
    for r, h in zip(results, holds, strict=True):
        assert abs(r.onset - h.onset) < 0.3 and abs(r.end - h.end) < 0.3
        assert r.ray is not None
    d = results[0].to_dict()
    for key in ("person", "arm", "onset", "end", "ray", "decision", "target", "candidates", "question"):
        assert key in d
    assert d["person"] == "1" and d["candidates"][0]["id"] == "a"
    json.dumps([r.to_dict() for r in results], allow_nan=False)


def test_ambiguous_gesture_gets_a_question() -> None:
    stream, _ = scripted_stream(pointing_script(A), rate=30)
    near = np.array([A, np.add(A, (0.0, 0.03, 0.0))])
    cands = Candidates.from_points(["a", "a2"], near, labels=["red can", "blue can"])
    config = ResolverConfig(correction=False, rule="threshold")
    (r,) = resolve_recording(stream, load_model("NI-Head-Hand"), cands, config=config)
    assert r.decision == "ambiguous" and r.to_dict()["question"]


def test_pointing_away_from_every_candidate_is_none_not_an_error() -> None:
    stream, _ = scripted_stream(pointing_script(A), rate=30)
    behind = Candidates.from_points(["x"], np.array([[-3.0, 0.0, 1.0]]))
    (r,) = resolve_recording(stream, load_model("NI-Elbow-Hand"), behind)
    assert r.decision == "none" and r.target is None and "behind" in (r.note or "")
    assert r.to_dict()["candidates"][0]["distance"] is None


def test_recogniser_config_is_passed_through() -> None:
    stream, _ = scripted_stream(pointing_script(A, hold=0.35, move=0.25), rate=30)
    cands = Candidates.from_points(["a"], np.array([A]))
    model = load_model("NI-Elbow-Hand")
    assert resolve_recording(stream, model, cands) == []
    assert len(resolve_recording(stream, model, cands, recognizer=GestureConfig(hold_time=0.3))) == 1


def test_head_hand_model_without_a_head_is_a_note() -> None:
    stream, _ = scripted_stream(pointing_script(A), rate=30)
    tr = stream.tracks[0]
    from deixis.skeleton.joints import Joint
    from deixis.skeleton.stream import SkeletonStream, Track

    keep = [k for k, j in enumerate(tr.joints) if j is not Joint.HEAD]
    headless = Track(tr.person, tr.time, tuple(tr.joints[k] for k in keep), tr.positions[:, keep])
    cands = Candidates.from_points(["a"], np.array([A]))
    (r,) = resolve_recording(SkeletonStream((headless,)), load_model("NI-Head-Hand"), cands)
    assert r.decision == "none" and "head" in (r.note or "")
    with pytest.raises(AttributeError):
        r.gesture = None  # type: ignore[misc]
