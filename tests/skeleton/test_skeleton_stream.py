"""The stream type: tracks, slicing by time, pose and frame iterators, the builder's merging rules."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deixis.errors import InputError
from deixis.skeleton.joints import Joint
from deixis.skeleton.stream import SkeletonStream, StreamBuilder, Track


def _track(person: str = "1", n: int = 5, dt: float = 0.1) -> Track:
    t = np.arange(n) * dt
    pos = np.zeros((n, 2, 3))
    pos[:, 0] = [0.0, 0.0, 1.6]
    pos[:, 1, 0] = t
    return Track(person, t, (Joint.HEAD, Joint.RIGHT_HAND), pos)


def test_track_shapes_and_default_confidence() -> None:
    tr = _track()
    assert tr.positions.shape == (5, 2, 3)
    assert np.all(tr.confidence == 1.0)
    assert not tr.positions.flags.writeable


def test_missing_joints_get_zero_confidence() -> None:
    pos = np.zeros((3, 1, 3))
    pos[1, 0] = np.nan
    tr = Track("a", [0.0, 1.0, 2.0], (Joint.HEAD,), pos, np.full((3, 1), 0.7))
    assert tr.confidence[:, 0].tolist() == [0.7, 0.0, 0.7]
    assert Joint.HEAD not in tr.pose(1)
    assert Joint.HEAD in tr.pose(0)
    assert Joint.HEAD not in tr.pose(0, min_confidence=0.8)


def test_track_rejects_bad_input() -> None:
    with pytest.raises(InputError, match="increase strictly"):
        Track("1", [0.0, 0.0], (Joint.HEAD,), np.zeros((2, 1, 3)))
    with pytest.raises(InputError, match="shape"):
        Track("1", [0.0, 1.0], (Joint.HEAD,), np.zeros((2, 2, 3)))
    with pytest.raises(InputError, match="twice"):
        Track("1", [0.0], (Joint.HEAD, Joint.HEAD), np.zeros((1, 2, 3)))
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        Track("1", [0.0], (Joint.HEAD,), np.zeros((1, 1, 3)), np.full((1, 1), 2.0))


def test_stream_slicing_and_iterators() -> None:
    s = SkeletonStream((_track("1"), _track("2", n=2, dt=0.15)), frame="cam", up=np.array([0, 0, 2.0]))
    assert np.allclose(s.up, [0, 0, 1])
    assert s.people == ("1", "2")
    assert s.times.tolist() == pytest.approx([0.0, 0.1, 0.15, 0.2, 0.3, 0.4])
    part = s[0.1:0.3]
    assert part.track("1").time.tolist() == pytest.approx([0.1, 0.2])
    assert part.track("2").time.tolist() == pytest.approx([0.15])
    assert s[1.0:2.0].people == ()
    frames = list(s.frames())
    assert [f.time for f in frames] == pytest.approx(s.times.tolist())
    assert set(frames[0].people) == {"1", "2"}
    poses = list(s.poses())
    assert len(poses) == s.n_samples == 7
    assert [p[0] for p in poses] == sorted(p[0] for p in poses)
    assert np.allclose(poses[0][2].up, [0, 0, 1])
    with pytest.raises(InputError, match="no person"):
        s.track("3")
    with pytest.raises(InputError):
        s[0:1:2]


def test_builder_merges_duplicates_and_rejects_time_going_back() -> None:
    b = StreamBuilder()
    b.add(0.0, "1", {Joint.HEAD: [0, 0, 1]})
    b.add(0.0, "1", {Joint.HEAD: [9, 9, 9], Joint.RIGHT_HAND: [1, 0, 1]})
    b.add(0.5, "1", {Joint.HEAD: [0, 0, 1]})
    assert b.duplicates == 1
    s = b.build()
    tr = s.track("1")
    assert len(tr) == 2
    assert tr.positions[0, tr.index(Joint.HEAD)].tolist() == [0, 0, 1]
    assert tr.positions[0, tr.index(Joint.RIGHT_HAND)].tolist() == [1, 0, 1]
    assert np.isnan(tr.positions[1, tr.index(Joint.RIGHT_HAND), 0])
    with pytest.raises(InputError, match=r"row 7.*non-monotonic"):
        b.add(0.2, "1", {Joint.HEAD: [0, 0, 1]}, where="row 7")


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0, 100, allow_nan=False), min_size=1, max_size=30, unique=True), st.floats(0, 100))
def test_between_keeps_exactly_the_frames_in_range(times: list[float], cut: float) -> None:
    t = np.sort(np.asarray(times))
    tr = Track("p", t, (Joint.HEAD,), np.zeros((t.size, 1, 3)))
    s = SkeletonStream((tr,))
    before, after = s.between(None, cut), s.between(cut, None)
    assert before.n_samples + after.n_samples == t.size
    assert all(x < cut for x in (before.track("p").time if before.people else []))
    assert all(x >= cut for x in (after.track("p").time if after.people else []))


def test_transformed_rotates_positions_and_up() -> None:
    s = SkeletonStream((_track(),), up=np.array([0.0, 1.0, 0.0]))
    rot = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # y -> z
    out = s.transformed(rot, (0, 0, 1), frame="world")
    assert np.allclose(out.up, [0, 0, 1])
    assert np.allclose(out.tracks[0].positions[0, 0], rot @ [0, 0, 1.6] + [0, 0, 1])
    assert out.frame == "world"


def test_times_beyond_the_bound_are_refused() -> None:
    # Differences of times near 1e308 overflow; a time beyond 1e10 s is not seconds anyway.
    from deixis.skeleton.stream import MAX_TIME

    with pytest.raises(InputError, match=r"frame 1 is at -1e\+300 s, beyond the ±1e10 s"):
        Track("1", [0.0, -1e300], (Joint.HEAD,), np.zeros((2, 1, 3)))
    with pytest.raises(InputError, match=r"time 20000000000\.0 s is beyond"):
        StreamBuilder().add(2 * MAX_TIME, "1", {Joint.HEAD: [0.0, 0.0, 1.0]})
