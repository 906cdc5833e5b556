"""When gestures are reported: at firing (the robot's answer) and when final (the whole hold)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deixis.gesture.pipeline import resolve_recording
from deixis.gesture.recognizer import (
    GestureConfig,
    GestureRecognizer,
    OnlineRecognizer,
    PointingGesture,
    run_online,
)
from deixis.gesture.synthetic import Segment, pointing_script, scripted_stream
from deixis.model import load_model
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.skeleton.stream import SkeletonStream

TARGET = (2.0, 0.6, 0.9)


def _events(
    stream: SkeletonStream, config: GestureConfig | None = None
) -> list[tuple[float, PointingGesture]]:
    """``(frame time, gesture)`` for everything :meth:`OnlineRecognizer.update_events` reports."""
    rec = OnlineRecognizer(config)
    out: list[tuple[float, PointingGesture]] = []
    for t, person, pose in stream.poses():
        out += [(t, g) for g in rec.update_events(t, person, pose)]
    out += [(np.inf, g) for g in rec.flush()]
    return out


@pytest.mark.parametrize(("rate", "hold_time"), [(30.0, 0.5), (30.0, 0.3), (5.0, 0.3), (15.0, 0.5)])
def test_a_gesture_is_reported_when_it_fires_and_again_when_final(rate: float, hold_time: float) -> None:
    stream, holds = scripted_stream(pointing_script(TARGET), rate=rate, noise=0.003, rng=0)
    cfg = GestureConfig(hold_time=hold_time)
    events = _events(stream, cfg)
    assert [g.final for _, g in events] == [False, True]
    (t_fire, fire), (t_final, final) = events
    # The decision comes at the frame where the hold reaches Delta t_g: within one frame of it.
    assert t_fire == fire.fired and fire.end == fire.fired
    assert 0.0 <= fire.fired - (fire.onset + hold_time) < 1.0 / rate + 1e-9
    assert fire.fired - holds[0].onset < hold_time + 0.1 + 1.0 / rate
    # The final one is the same gesture over the whole hold, reported soon after the hold ends
    # (before this change: hold_time + max_gap + merge_gap = 1.2-1.4 s after it).
    assert (final.onset, final.fired) == (fire.onset, fire.fired)
    assert final.end == pytest.approx(holds[0].end, abs=0.15 + 1.0 / rate)
    assert final.n_frames > fire.n_frames
    delay = t_final - final.end
    assert cfg.max_gap < delay <= cfg.merge_gap + hold_time + 2.0 / rate


def test_the_at_fire_pose_is_fused_from_the_frames_up_to_firing() -> None:
    stream, _ = scripted_stream(pointing_script(TARGET), rate=30, noise=0.004, rng=2)
    (_, fire), (_, final) = _events(stream)
    assert fire.hold_times.max() <= fire.fired
    assert np.array_equal(final.hold_times[: fire.n_frames], fire.hold_times)
    assert not np.allclose(fire.ray().direction, final.ray().direction)
    assert fire.to_dict()["final"] is False and final.to_dict()["final"] is True


def test_batch_with_fired_gives_what_online_reports() -> None:
    stream, _ = scripted_stream(
        pointing_script(TARGET) + pointing_script((2.0, 1.5, 1.2), arm="left"),
        rate=30,
        timing_jitter=0.2,
        drop=0.1,
        noise=0.004,
        rng=3,
    )
    online = [g for _, g in _events(stream)]
    batch = GestureRecognizer().detect(stream, fired=True)
    assert len(batch) == 4 and [g.final for g in batch] == [False, True, False, True]

    def key(g: PointingGesture) -> tuple[object, ...]:
        return (g.arm, g.onset, g.fired, g.end, g.n_frames, g.final)

    assert sorted(map(key, online)) == sorted(map(key, batch))
    by_key = {key(g): g for g in batch}
    for g in online:
        assert np.allclose(g.ray().direction, by_key[key(g)].ray().direction)
    # The old API is unchanged: final gestures only, in both.
    assert [key(g) for g in GestureRecognizer().detect(stream)] == [key(g) for g in batch if g.final]
    finals = list(run_online(OnlineRecognizer(), stream.poses()))
    assert sorted(map(key, finals)) == sorted(key(g) for g in batch if g.final)
    assert len(list(run_online(OnlineRecognizer(), stream.poses(), fired=True))) == 4


def test_a_hold_that_breaks_and_resumes_fires_once() -> None:
    stream, _ = scripted_stream(pointing_script(TARGET, hold=3.0), rate=30)
    tr = stream.tracks[0]
    keep = (tr.time < 3.0) | (tr.time > 3.3)  # a brief dropout: the same gesture continues
    events = _events(SkeletonStream((tr.take(keep),)))
    assert [g.final for _, g in events] == [False, True]


@settings(max_examples=15, deadline=None, derandomize=True)
@given(
    rate=st.floats(10, 60),
    jitter=st.floats(0, 0.3),
    drop=st.floats(0, 0.2),
    noise=st.floats(0, 0.005),
    hold_time=st.sampled_from([0.3, 0.5]),
    seed=st.integers(0, 2**32 - 1),
)
def test_final_is_never_later_than_merge_gap_plus_hold_time(
    rate: float, jitter: float, drop: float, noise: float, hold_time: float, seed: int
) -> None:
    script = (
        pointing_script(TARGET, hold=1.5) + [Segment("move", 0.6)] + pointing_script((1.5, -1.0, 1.2))[2:]
    )
    stream, _ = scripted_stream(script, rate=rate, timing_jitter=jitter, drop=drop, noise=noise, rng=seed)
    cfg = GestureConfig(hold_time=hold_time)
    events = _events(stream, cfg)
    finals = [(t, g) for t, g in events if g.final]
    fired = [(t, g) for t, g in events if not g.final]
    assert len(finals) == len(fired) >= 1
    for t, g in fired:
        assert t == g.fired
    for t, g in finals:
        if np.isfinite(t):
            # Up to one frame period (with jitter and drops: a few) after the bound.
            assert t - g.end <= cfg.merge_gap + hold_time + 4.0 / rate
    # Final and batch agree on every gesture.
    batch = GestureRecognizer(cfg).detect(stream)
    assert sorted((g.onset, g.end) for _, g in finals) == sorted((g.onset, g.end) for g in batch)


def test_holding_is_marked_not_final() -> None:
    stream, _ = scripted_stream(pointing_script(TARGET), rate=30)
    rec = OnlineRecognizer()
    for t, person, pose in stream.poses():
        rec.update(t, person, pose)
        if t > 2.9:
            break
    (g,) = rec.holding()
    assert not g.final and g.end == pytest.approx(t) and g.fired < g.end


def test_resolve_recording_marks_final_and_optionally_the_at_fire_resolution() -> None:
    a, b = (2.0, 0.8, 0.8), (2.0, -0.8, 0.8)
    script = pointing_script(a) + [Segment("move", 0.6)] + pointing_script(b, arm="left")[2:]
    stream, _ = scripted_stream(script, rate=30, noise=0.002, rng=0)
    cands = Candidates.from_points(["a", "b"], np.array([a, b]))
    model, config = load_model("NI-Head-Hand"), ResolverConfig(correction=False)
    finals = resolve_recording(stream, model, cands, config=config)
    assert [(r.arm, r.final, r.target) for r in finals] == [("right", True, "a"), ("left", True, "b")]
    both = resolve_recording(stream, model, cands, config=config, fired=True)
    assert [(r.arm, r.final, r.target) for r in both] == [
        ("right", False, "a"),
        ("right", True, "a"),
        ("left", False, "b"),
        ("left", True, "b"),
    ]
    d = both[0].to_dict()
    assert d["final"] is False and d["end"] == d["fired"]
    assert [r.to_dict() for r in both[1::2]] == [r.to_dict() for r in finals]
