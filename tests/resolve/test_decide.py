import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from deixis.errors import GeometryError, InputError
from deixis.model import AngularErrorModel
from deixis.resolve import Candidates, ResolverConfig, decide, decide_batch, probabilities, resolve
from deixis.skeleton import Pose

from strategies import rotations

UP = (0.0, 0.0, 1.0)


def pose_pointing_along_x() -> Pose:
    return Pose(
        {
            "head": [0.0, 0.0, 1.6],
            "right_shoulder": [0.0, -0.2, 1.4],
            "right_elbow": [0.2, -0.2, 1.2],
            "right_hand": [0.5, -0.2, 1.2],
        },
        up=UP,
    )


def unit_model(ray: str = "elbow-hand", sigma_deg: float = 5.0) -> AngularErrorModel:
    m = AngularErrorModel(ray)
    m.fit_angles(
        np.array([[-1.0, -1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, 1.0]])
        * np.deg2rad(sigma_deg)
        * np.sqrt(3)
        / 2
    )
    return m


@pytest.mark.parametrize(
    ("distances", "rule", "expected", "best"),
    [
        ([3.0, 4.0], "ratio", "none", None),
        ([0.5, 3.0], "ratio", "unique", 0),
        ([1.8, 0.5], "ratio", "unique", 1),  # 0.5 / 1.8 = 0.28 <= 0.5
        ([1.2, 1.0], "ratio", "ambiguous", 1),  # 1.0 / 1.2 = 0.83 > 0.5
        ([1.8, 0.5], "threshold", "ambiguous", 1),  # the Sec. 8 reading: two under the threshold
        ([2.0, 2.5], "ratio", "unique", 0),  # D <= D_thresh is kept
    ],
)
def test_decision_rules(distances, rule, expected, best):
    decision, idx, probs, p_none = decide(np.array(distances), ResolverConfig(rule=rule))
    assert decision == expected
    assert idx == best or expected == "none"
    assert np.isclose(probs.sum() + p_none, 1.0)


def reference_decision(d: list[float], cfg: ResolverConfig) -> tuple[str, int | None, list[float], float]:
    """The rule of the module docstring, written out for one trial in plain Python (an independent
    reference for the one numpy implementation)."""
    import math

    logl = [-0.5 * x * x if math.isfinite(x) else -math.inf for x in d]
    log_none = -0.5 * cfg.none_d**2
    top = max([*logl, log_none])
    w = [math.exp(v - top) for v in logl]
    w_none = math.exp(log_none - top)
    total = sum(w) + w_none
    probs, p_none = [v / total for v in w], w_none / total
    order = sorted(range(len(d)), key=lambda i: d[i])
    best = order[0] if math.isfinite(d[order[0]]) else None
    if cfg.rule == "probability":
        if best is None or p_none >= probs[best]:
            return "none", None, probs, p_none
        return ("unique" if probs[best] >= cfg.p_unique else "ambiguous"), best, probs, p_none
    under = [d[i] for i in order if d[i] <= cfg.d_thresh]
    if not under:
        return "none", None, probs, p_none
    if len(under) == 1:
        return "unique", best, probs, p_none
    if cfg.rule == "threshold":
        return "ambiguous", best, probs, p_none
    ratio = under[0] / under[1] if under[1] > 0 else 1.0
    return ("ambiguous" if ratio > cfg.ratio else "unique"), best, probs, p_none


distance_arrays = hnp.arrays(
    np.float64,
    st.tuples(st.integers(1, 6), st.integers(1, 6)),
    elements=st.one_of(st.floats(0.0, 6.0), st.just(np.inf)),
)


@settings(max_examples=200, deadline=None)
@given(distance_arrays, st.sampled_from(["ratio", "threshold", "probability"]), st.floats(0.5, 3.0))
def test_the_batch_rule_matches_the_plain_reference_and_decide_is_its_batch_of_one(d, rule, d_thresh):
    cfg = ResolverConfig(d_thresh=d_thresh, rule=rule, none_distance=2.5)  # type: ignore[arg-type]
    out = decide_batch(d, cfg)
    names = ("none", "unique", "ambiguous")
    for i in range(d.shape[0]):
        ref, ref_best, ref_probs, ref_none = reference_decision(d[i].tolist(), cfg)
        assert names[out.decision[i]] == ref
        assert np.allclose(out.probabilities[i], ref_probs) and np.isclose(out.p_none[i], ref_none)
        if ref_best is not None:  # ties: any candidate at the least distance
            assert d[i, out.best[i]] == d[i, ref_best]
        elif np.all(np.isinf(d[i])):
            assert out.best[i] == -1
        single = decide(d[i], cfg)
        assert single[0] == ref and (single[1] is None) == (ref == "none")
        assert np.array_equal(single[2], out.probabilities[i])


def test_the_ambiguous_set_is_what_the_resolution_asks_about():
    d = np.array([[1.0, 1.2, 5.0], [0.3, 4.0, 5.0]])
    out = decide_batch(d, ResolverConfig())
    assert out.decision.tolist() == [2, 1]
    assert out.ambiguous.tolist() == [[True, True, False], [False, False, False]]
    with pytest.raises(InputError, match="n_candidates"):
        decide_batch(np.zeros((2, 0)))


def test_probability_rule():
    d, i, _, _ = decide(np.array([0.0, 5.0]), ResolverConfig(rule="probability"))
    assert (d, i) == ("unique", 0)
    d, _, _, _ = decide(np.array([1.0, 1.1]), ResolverConfig(rule="probability"))
    assert d == "ambiguous"
    d, _, _, _ = decide(np.array([4.0, 5.0]), ResolverConfig(rule="probability"))
    assert d == "none"


def test_probabilities_known_values():
    probs, p_none = probabilities(np.array([0.0, 2.0]), none_distance=2.0)
    w = np.array([1.0, np.exp(-2.0), np.exp(-2.0)])
    assert np.allclose([*probs, p_none], w / w.sum())
    probs, p_none = probabilities(np.array([np.inf]), 2.0)
    assert probs[0] == 0.0 and p_none == 1.0


def test_config_validation():
    with pytest.raises(InputError, match="ratio"):
        ResolverConfig(ratio=1.5)
    with pytest.raises(InputError, match="rule"):
        ResolverConfig(rule="vote")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="d_thresh"):
        ResolverConfig(d_thresh=-1)


def test_resolve_point_targets_known_answer():
    pose = pose_pointing_along_x()
    model = unit_model(sigma_deg=5.0)
    # Targets 2 m ahead of the hand: on the ray, 10 degrees to the left, 30 degrees to the left.
    hand = np.array([0.5, -0.2, 1.2])
    pts = [hand + 2 * np.array([np.cos(a), np.sin(a), 0.0]) for a in np.deg2rad([0.0, 10.0, 30.0])]
    cands = Candidates.from_points(["on", "near", "far"], pts)
    r = resolve(model, pose, cands, arm="right")
    assert r.decision == "unique" and r.target == "on"
    assert [c.id for c in r.candidates] == ["on", "near", "far"]
    assert np.isclose(r.candidates[0].distance, 0.0, atol=1e-9)
    assert np.isclose(r.candidates[1].distance, 10.0 / 5.0, rtol=1e-6)  # pure theta error
    assert r.to_dict()["candidates"][0]["id"] == "on"


def test_ambiguous_result_asks_a_question_with_labels_and_sides():
    pose = pose_pointing_along_x()
    model = unit_model(sigma_deg=10.0)
    hand = np.array([0.5, -0.2, 1.2])
    left = hand + 2 * np.array([np.cos(0.05), np.sin(0.05), 0.0])  # +y is the person's left
    right = hand + 2 * np.array([np.cos(-0.05), np.sin(-0.05), 0.0])
    cands = Candidates.from_points(["a", "b"], [left, right], ["cup", "bowl"])
    r = resolve(model, pose, cands)
    assert r.decision == "ambiguous" and r.target is None
    assert r.question == "Did you mean the cup on the left or the bowl on the right?"
    assert set(r.ambiguous_ids) == {"a", "b"}


def test_unlabelled_nearer_farther_question():
    pose = pose_pointing_along_x()
    model = unit_model(sigma_deg=10.0)
    hand = np.array([0.5, -0.2, 1.2])
    cands = Candidates.from_points(["n", "f"], [hand + [1.0, 0.0, -0.05], hand + [2.0, 0.0, -0.1]])
    r = resolve(model, pose, cands)
    assert r.decision == "ambiguous"
    assert r.question == "Did you mean the one nearer to you or the one farther away?"


def test_cloud_object_distance_is_minimum_over_points():
    pose = pose_pointing_along_x()
    model = unit_model()
    hand = np.array([0.5, -0.2, 1.2])
    big = np.array([hand + [2.0, y, 0.0] for y in np.linspace(0.0, 1.0, 50)])  # touches the ray
    small = np.array([hand + [2.0, -0.3, 0.0]])
    cands = Candidates.from_objects([("door", big), ("can", small)])
    r = resolve(model, pose, cands)
    assert r.target == "door"
    assert np.isclose(r.candidates[0].distance, 0.0, atol=1e-9)
    # The centroid alone would have picked the can.
    centroid_d = model.distances(pose, cands.centroids)
    assert centroid_d[1] < centroid_d[0]


def test_every_candidate_behind_the_hand_is_an_error():
    pose = pose_pointing_along_x()
    cands = Candidates.from_points(["x"], [[-3.0, 0.0, 1.0]])
    with pytest.raises(GeometryError, match="behind the pointing hand"):
        resolve(unit_model(), pose, cands)


def test_behind_candidates_get_infinite_distance_and_zero_probability():
    pose = pose_pointing_along_x()
    cands = Candidates.from_points(["front", "back"], [[2.5, -0.2, 1.2], [-3.0, 0.0, 1.0]])
    r = resolve(unit_model(), pose, cands)
    back = next(c for c in r.candidates if c.id == "back")
    assert back.distance == np.inf and back.probability == 0.0
    assert r.to_dict()["candidates"][1]["distance"] is None


@settings(max_examples=30, deadline=None)
@given(rotations(), st.floats(-2, 2), st.floats(-2, 2))
def test_distances_invariant_under_rigid_motion_of_the_whole_scene(rot, tx, ty):
    pose = pose_pointing_along_x()
    model = AngularErrorModel.from_preset("NI-Elbow-Hand/T2")
    pts = np.array([[2.0, 0.1, 0.8], [2.5, -0.5, 1.0], [1.5, 0.3, 1.5]])
    d1 = model.distances(pose, pts)
    t = np.array([tx, ty, 0.3])
    moved = pose.transformed(rot, t)
    d2 = model.distances(moved, pts @ rot.T + t)
    assert np.allclose(d1, d2, atol=1e-8)


def test_correction_off_uses_raw_angles():
    pose = pose_pointing_along_x()
    m = AngularErrorModel.from_preset("NI-Elbow-Hand")
    pts = np.array([[2.5, -0.2, 1.2]])  # exactly on the ray
    assert np.isclose(m.distances(pose, pts, correction=False)[0], 0.0, atol=1e-9)
    assert m.distances(pose, pts)[0] > 1.0


def test_questions_are_said_left_to_right_and_name_three_candidates():
    from deixis.resolve.question import clarification_question, describe_candidates

    pose = pose_pointing_along_x()  # facing +x, so +y is the person's left
    pts = [[2.0, -0.3, 1.0], [2.0, 0.3, 1.0], [2.0, 0.0, 1.0]]
    q = clarification_question(["bowl", "cup", "can"], pts, pose, "right")
    assert q == "Did you mean the cup on the left, the can in the middle or the bowl on the right?"
    phrases, order = describe_candidates(["bowl", "cup"], pts[:2], pose, "right")
    assert phrases == ["the bowl on the right", "the cup on the left"] and order == [1, 0]
