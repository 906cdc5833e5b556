"""The recogniser on simulated people pointing at the floor among everyday postures (a small seeded
version of scripts/gesture_postures_eval.py; the full numbers are in docs/GESTURES.md)."""

from __future__ import annotations

import numpy as np
import pytest

from deixis.errors import InputError
from deixis.gesture.evaluation import NEGATIVES, POSITIVES, evaluate, make_session, make_sessions, score
from deixis.gesture.recognizer import GestureConfig, GestureRecognizer

# Neither the tuning seed (1) nor the reported one (3).
SEED, PEOPLE = 11, 24


@pytest.fixture(scope="module")
def sessions():  # type: ignore[no-untyped-def]
    return make_sessions(PEOPLE, SEED)


def test_floor_pointing_is_found_and_rest_is_not(sessions) -> None:  # type: ignore[no-untyped-def]
    ev = evaluate(sessions=sessions)
    floor = ev.cases["floor, standing"].holds + ev.cases["floor, seated"].holds
    assert floor >= 25  # the draw covers the case
    assert ev.recall_of("floor") >= 0.9
    assert ev.precision >= 0.9
    assert ev.wrong_arm == 0
    for case in ("seated rest (thighs, knees)", "arms hanging", "arms crossed", "holding a phone"):
        assert ev.cases[case].false <= 1, case


def test_the_old_evidence_misses_floor_pointing(sessions) -> None:  # type: ignore[no-untyped-def]
    """What the issue reported: the hand-drop condition rejects pointing at the floor."""
    before = GestureConfig(min_hand_offset=0.45, min_thigh_distance=None, phi_steep=None)
    assert evaluate(before, sessions=sessions).recall_of("floor") < 0.7
    paper = evaluate(GestureConfig.paper(), sessions=sessions)
    assert paper.precision < 0.6 and paper.cases["seated rest (thighs, knees)"].false > 10


def test_a_session_says_what_the_person_did() -> None:
    s = make_session(5, seated=True, n_activities=6)
    assert s.person.seated
    assert s.activities[0].start == 0.0
    assert all(a.case in POSITIVES or a.case in NEGATIVES for a in s.activities)
    for a, b in zip(s.activities, s.activities[1:], strict=False):
        assert a.stop <= b.start + 1e-9
    pointing = [a for a in s.activities if a.pointing]
    assert all(a.arm in ("left", "right") and a.target is not None for a in pointing)
    assert s.stream.tracks[0].time[-1] <= s.activities[-1].stop + 1e-6
    # Same seed, same session.
    again = make_session(5, seated=True, n_activities=6)
    assert np.array_equal(again.stream.tracks[0].positions, s.stream.tracks[0].positions, equal_nan=True)


def test_scoring_counts_true_false_and_wrong_arm() -> None:
    s = make_session(3, seated=False, n_activities=8, pointing_share=0.6)
    found = GestureRecognizer().detect(s.stream)
    ev = score([s], [found])
    assert ev.detections == len(found) == ev.true + ev.false + ev.wrong_arm
    assert ev.holds == sum(a.pointing for a in s.activities)
    # The same gestures with the arms swapped are all wrong (or false) and find nothing.
    import dataclasses

    swapped = [dataclasses.replace(g, arm="left" if g.arm == "right" else "right") for g in found]
    bad = score([s], [swapped])
    assert bad.true == 0 and bad.wrong_arm + bad.false == len(found)
    with pytest.raises(InputError, match="detections for 1 sessions"):
        score([s], [])
