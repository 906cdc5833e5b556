"""The pointing recogniser on synthetic streams with known holds (paper Sec. 3.2 and the extra evidence)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deixis.errors import InputError
from deixis.gesture.recognizer import GestureConfig, GestureRecognizer, OnlineRecognizer, run_online
from deixis.gesture.synthetic import Segment, pointing_script, scripted_stream
from deixis.sim.people import SyntheticPerson
from deixis.skeleton.joints import Joint
from deixis.skeleton.stream import SkeletonStream, Track

TARGET = (2.0, 0.6, 0.9)


def _one(gestures: list, holds: list, tol_before: float = 0.25, tol_after: float = 0.15) -> None:  # type: ignore[type-arg]
    assert len(gestures) == 1, [(g.arm, g.onset, g.end) for g in gestures]
    g, h = gestures[0], holds[0]
    assert g.arm == h.arm
    assert h.onset - tol_before <= g.onset <= h.onset + tol_after
    assert h.end - 0.3 <= g.end <= h.end + 0.3
    assert g.fired - g.onset >= GestureConfig().hold_time - 1e-9


def test_clean_pointing_is_found_with_its_onset_and_end() -> None:
    stream, holds = scripted_stream(pointing_script(TARGET), rate=30)
    gestures = GestureRecognizer().detect(stream)
    _one(gestures, holds, tol_before=0.2, tol_after=0.05)
    g = gestures[0]
    assert g.person == "1"
    assert 25 <= g.n_frames <= 31  # the first second of the hold, as the paper used
    truth = SyntheticPerson().point_at(TARGET).ray("elbow-hand")
    assert np.allclose(g.ray().direction, truth.direction, atol=1e-9)
    d = g.to_dict()
    assert d["arm"] == "right" and d["ray"]["origin"] == pytest.approx(truth.origin.tolist())


def test_left_arm_is_reported() -> None:
    stream, holds = scripted_stream(pointing_script((2.0, -0.8, 1.0), arm="left"), rate=30)
    gestures = GestureRecognizer().detect(stream)
    _one(gestures, holds)
    assert gestures[0].arm == "left"


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    rate=st.floats(15, 60),
    jitter=st.floats(0, 0.3),
    drop=st.floats(0, 0.2),
    duplicate=st.floats(0, 0.2),
    noise=st.floats(0, 0.006),
    missing=st.floats(0, 0.03),
    start=st.floats(0, 1e6),
    seed=st.integers(0, 2**32 - 1),
)
def test_one_gesture_despite_what_real_streams_do(
    rate: float,
    jitter: float,
    drop: float,
    duplicate: float,
    noise: float,
    missing: float,
    start: float,
    seed: int,
) -> None:
    stream, holds = scripted_stream(
        pointing_script(TARGET, hold=2.0),
        rate=rate,
        start=start,
        timing_jitter=jitter,
        drop=drop,
        duplicate=duplicate,
        noise=noise,
        missing=missing,
        rng=seed,
    )
    _one(GestureRecognizer().detect(stream), holds, tol_before=0.3, tol_after=0.45)


@pytest.mark.parametrize("seated", [False, True])
@pytest.mark.parametrize("rest", ["standing", "seated_lap", "arms_crossed", "hands_on_hips"])
def test_rest_postures_give_no_gesture(seated: bool, rest: str) -> None:
    person = SyntheticPerson(seated=seated)
    stream, _ = scripted_stream([Segment("rest", 6.0, posture=rest)], person=person, noise=0.003, rng=0)
    assert GestureRecognizer().detect(stream) == []


@pytest.mark.parametrize(
    ("seated", "rest"), [(True, "seated_lap"), (False, "arms_crossed"), (True, "arms_crossed")]
)
def test_the_papers_two_conditions_alone_fire_on_rest_postures(seated: bool, rest: str) -> None:
    person = SyntheticPerson(seated=seated)
    stream, _ = scripted_stream([Segment("rest", 6.0, posture=rest)], person=person, noise=0.003, rng=0)
    assert len(GestureRecognizer(GestureConfig.paper()).detect(stream)) >= 1


@pytest.mark.parametrize("rest", ["seated_lap", "arms_crossed"])
@pytest.mark.parametrize("target", [(2.0, 0.6, 0.9), (1.5, -0.5, 0.4), (2.5, 1.5, 1.8)])
def test_a_seated_person_pointing_from_rest_is_still_found(
    rest: str, target: tuple[float, float, float]
) -> None:
    person = SyntheticPerson(seated=True)
    stream, holds = scripted_stream(pointing_script(target, rest=rest), person=person, noise=0.003, rng=1)
    _one(GestureRecognizer().detect(stream), holds)


def test_each_extra_condition_can_be_switched_off() -> None:
    person = SyntheticPerson(seated=True)
    stream, _ = scripted_stream([Segment("rest", 4.0, posture="seated_lap")], person=person)
    assert GestureRecognizer().detect(stream) == []
    off = GestureConfig(min_elbow_angle=None, max_hand_drop=None, min_thigh_distance=None)
    assert len(GestureRecognizer(off).detect(stream)) >= 1
    # The hands rest on the thighs: the thigh condition alone rejects them, and so does the drop
    # condition alone (a bent arm, 131° at the elbow).
    assert GestureRecognizer(off, min_thigh_distance=0.3).detect(stream) == []
    assert GestureRecognizer(off, max_hand_drop=0.55).detect(stream) == []


def test_a_hold_shorter_than_delta_t_g_is_not_a_gesture() -> None:
    stream, _ = scripted_stream(pointing_script(TARGET, hold=0.3, move=0.25), rate=30)
    assert GestureRecognizer().detect(stream) == []
    assert len(GestureRecognizer(hold_time=0.25).detect(stream)) == 1


def test_a_sweeping_arm_is_not_a_gesture() -> None:
    # The target glides 6 m across in 2 s: the hand moves at 0.3-0.6 m/s, never still for 0.5 s
    # (a hand moving slower than 2 * hold_radius / hold_time = 0.2 m/s counts as near-constant).
    person = SyntheticPerson()
    t = np.arange(0, 2.0, 1 / 30)
    poses = [person.point_at((2.5, -3.0 + 3.0 * x, 1.0)) for x in t]
    joints = tuple(poses[0].joints)
    pos = np.stack([np.stack([p.joints[j] for j in joints]) for p in poses])
    stream = SkeletonStream((Track("1", t, joints, pos),))
    assert GestureRecognizer().detect(stream) == []
    assert len(GestureRecognizer(hold_radius=0.2, extend_radius=0.3).detect(stream)) >= 1


def test_two_gestures_and_two_people() -> None:
    script = pointing_script(TARGET) + [Segment("move", 0.6)] + pointing_script((1.0, -1.5, 0.5))[2:]
    a, holds = scripted_stream(script, rate=30, person_id="a")
    b, _ = scripted_stream([Segment("rest", 8.0)], rate=25, person_id="b")
    stream = SkeletonStream((a.tracks[0], b.tracks[0]))
    gestures = GestureRecognizer().detect(stream)
    assert [g.person for g in gestures] == ["a", "a"]
    assert [round(h.onset, 1) for h in holds] == pytest.approx([round(g.onset, 1) for g in gestures], abs=0.3)


def test_leaving_and_coming_back() -> None:
    stream, _ = scripted_stream(pointing_script(TARGET, hold=3.0), rate=30)
    tr = stream.tracks[0]
    keep = (tr.time < 2.8) | (tr.time > 4.2)  # out of view for 1.4 s in the middle of the hold
    gestures = GestureRecognizer().detect(SkeletonStream((tr.take(keep),)))
    assert len(gestures) == 2
    assert gestures[0].end < 2.8 < 4.2 < gestures[1].onset


def test_a_brief_dropout_does_not_split_the_gesture() -> None:
    stream, holds = scripted_stream(pointing_script(TARGET, hold=3.0), rate=30)
    tr = stream.tracks[0]
    keep = (tr.time < 3.0) | (tr.time > 3.3)
    _one(GestureRecognizer().detect(SkeletonStream((tr.take(keep),))), holds)


def test_low_confidence_joints_are_ignored() -> None:
    stream, _ = scripted_stream(pointing_script(TARGET), rate=30)
    tr = stream.tracks[0]
    conf = np.ones_like(tr.confidence)
    conf[:, tr.index(Joint.RIGHT_HAND)] = 0.1
    conf[:, tr.index(Joint.RIGHT_WRIST)] = 0.1  # the wrist stands in for a missing hand
    low = Track(tr.person, tr.time, tr.joints, tr.positions, conf)
    assert GestureRecognizer().detect(SkeletonStream((low,))) == []
    assert len(GestureRecognizer(min_confidence=0.05).detect(SkeletonStream((low,)))) == 1


def test_median_fusion_resists_an_outlier_frame() -> None:
    stream, _ = scripted_stream(pointing_script(TARGET), rate=30)
    tr = stream.tracks[0]
    pos = tr.positions.copy()
    k = tr.index(Joint.RIGHT_HAND)
    i = int(np.searchsorted(tr.time, 2.6))
    pos[i, k] += [0.0, 0.0, 0.04]  # one frame 4 cm off, inside extend_radius
    s = SkeletonStream((Track(tr.person, tr.time, tr.joints, pos),))
    truth = SyntheticPerson().point_at(TARGET).ray("elbow-hand").direction
    med = GestureRecognizer().detect(s)[0].ray().direction
    mean = GestureRecognizer(fusion="mean").detect(s)[0].ray().direction
    assert np.degrees(np.arccos(min(1.0, med @ truth))) < 1e-6
    assert np.degrees(np.arccos(min(1.0, mean @ truth))) > 0.01


def test_online_gives_the_same_gestures_as_batch() -> None:
    stream, _ = scripted_stream(
        pointing_script(TARGET) + pointing_script((2.0, 1.5, 1.2), arm="left"),
        rate=30,
        timing_jitter=0.2,
        drop=0.1,
        noise=0.004,
        rng=3,
    )
    batch = GestureRecognizer().detect(stream)
    online = sorted(run_online(OnlineRecognizer(), stream.poses()), key=lambda g: g.onset)
    assert len(batch) == 2
    assert [(g.arm, g.onset, g.fired, g.end, g.n_frames) for g in online] == [
        (g.arm, g.onset, g.fired, g.end, g.n_frames) for g in batch
    ]
    for a, b in zip(online, batch, strict=True):
        assert np.allclose(a.ray().direction, b.ray().direction)


def test_online_reports_an_active_hold_and_rejects_time_going_back() -> None:
    stream, _ = scripted_stream(pointing_script(TARGET), rate=30)
    rec = OnlineRecognizer()
    for t, person, pose in stream.poses():
        rec.update(t, person, pose)
        if t > 2.8:
            break
    assert rec.active() and rec.active()[0][:2] == ("1", "right")
    with pytest.raises(InputError, match="time must increase"):
        rec.update(0.0, "1", pose)


def test_request_searches_a_window_of_t_seconds() -> None:
    stream, holds = scripted_stream([Segment("rest", 5.0), *pointing_script(TARGET)], rate=20)
    rec = GestureRecognizer()
    g = rec.request(stream, start=0.0)
    assert g is not None and abs(g.onset - holds[0].onset) < 0.3
    assert GestureRecognizer(window=3.0).request(stream, start=0.0) is None
    assert rec.request(stream, start=holds[0].end + 1.0) is None


def test_config_validation_and_degrees_at_the_edge() -> None:
    with pytest.raises(InputError, match="phi_g"):
        GestureConfig(phi_g=2.0)
    with pytest.raises(InputError, match="hold_time"):
        GestureConfig(hold_time=0)
    with pytest.raises(InputError, match="fusion"):
        GestureConfig(fusion="max")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="arms"):
        GestureConfig(arms=("middle",))
    d = GestureConfig().to_dict()
    assert d["phi_g_deg"] == pytest.approx(45.0) and d["hold_time"] == 0.5 and d["window"] == 30.0
    assert GestureConfig.paper().min_elbow_angle is None
    assert replace(GestureConfig(), hold_radius=0.06).hold_radius == 0.06


def test_online_frame_by_frame_with_people_coming_and_going() -> None:
    a, _ = scripted_stream(pointing_script(TARGET), rate=30, person_id="a")
    b, _ = scripted_stream(pointing_script((2.0, -1.0, 1.0), arm="left"), rate=30, start=3.0, person_id="b")
    stream = SkeletonStream((a.tracks[0], b.tracks[0]))
    rec = OnlineRecognizer()
    online = []
    for frame in stream.frames():
        online += rec.update_frame(frame.time, dict(frame.people))
    online += rec.flush()
    batch = GestureRecognizer().detect(stream)
    key = sorted((g.person, g.arm, g.onset, g.end) for g in online)
    assert key == sorted((g.person, g.arm, g.onset, g.end) for g in batch)
    assert {(g.person, g.arm) for g in batch} == {("a", "right"), ("b", "left")}
