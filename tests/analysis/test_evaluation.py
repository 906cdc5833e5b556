import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from data.synthetic_trials import constant_errors, make_dataset
from deixis.analysis.evaluate import (
    METHODS,
    EvalConfig,
    decide_batch,
    evaluate,
    fit_model,
    metrics_from_distances,
)
from deixis.errors import InputError
from deixis.model.adaptive import AdaptiveErrorModel
from deixis.model.angular import AngularErrorModel
from deixis.model.fused import FusedErrorModel
from deixis.resolve.decide import ResolverConfig, decide

distances = hnp.arrays(
    np.float64,
    st.tuples(st.integers(1, 6), st.integers(1, 6)),
    elements=st.one_of(st.floats(0.0, 6.0), st.just(np.inf)),
)


@settings(max_examples=200, deadline=None)
@given(distances, st.sampled_from(["ratio", "threshold", "probability"]), st.floats(0.5, 3.0))
def test_batch_decisions_match_the_resolver(d, rule, d_thresh):
    cfg = ResolverConfig(d_thresh=d_thresh, rule=rule, none_distance=2.5)  # type: ignore[arg-type]
    decision, best, probs, p_none, _ = decide_batch(d, cfg)
    names = ("none", "unique", "ambiguous")
    for i in range(d.shape[0]):
        ref, ref_best, ref_probs, ref_none = decide(d[i], cfg)
        assert names[decision[i]] == ref
        assert np.allclose(probs[i], ref_probs) and np.isclose(p_none[i], ref_none)
        # decide() names no candidate when it says none; the batch keeps the nearest for top-1.
        if ref_best is not None:
            assert d[i, best[i]] == d[i, ref_best]
        elif np.all(np.isinf(d[i])):
            assert best[i] == -1


def test_metrics_hand_computed():
    # Trial 0: unique and right; trial 1: unique and wrong; trial 2: ambiguous containing the truth;
    # trial 3: none.
    d = np.array([[0.5, 5.0, 6.0], [4.0, 0.3, 5.0], [1.0, 1.2, 5.0], [5.0, 5.0, 5.0]])
    truth = np.array([0, 0, 1, 2])
    m = metrics_from_distances(d, truth, ResolverConfig(d_thresh=2.0, rule="ratio"))
    assert m.n_trials == 4
    assert m.accuracy_top1 == 0.25
    assert (m.rate_unique, m.rate_ambiguous, m.rate_none) == (0.5, 0.25, 0.25)
    assert m.accuracy_unique == 0.5 and m.rate_wrong_unique == 0.25
    assert m.ambiguous_contains_true == 1.0 and m.mean_ambiguous_size == 2.0
    assert 0 <= m.ece <= 1 and m.brier > 0 and m.log_loss > 0


@pytest.fixture(scope="module")
def dataset():
    return make_dataset(constant_errors(sd=0.02), n_subjects=3, reps=2, seed=4)


def test_leave_one_subject_out(dataset):
    seen = []
    ev = evaluate(dataset, rays=["elbow-hand", "head-hand"], progress=lambda d, t, label: seen.append(d))
    assert ev.protocol == "leave-one-subject-out" and ev.n_trials == dataset.n_rows
    names = {m.name for m in ev.methods}
    assert names == set(METHODS)
    paper = ev.method("paper", "elbow-hand").headline
    unc = ev.method("uncorrected", "elbow-hand").headline
    assert paper.accuracy_top1 > unc.accuracy_top1
    assert paper.accuracy_top1 > 0.8
    data = ev.to_dict()
    keys = {
        "n_trials",
        "accuracy_top1",
        "rate_unique",
        "rate_ambiguous",
        "rate_none",
        "accuracy_unique",
        "brier",
        "ece",
    }
    for m in data["methods"]:
        assert keys <= set(m)
        assert set(m["rules"]) == {"ratio", "threshold", "probability"}
        assert m["rate_unique"] + m["rate_ambiguous"] + m["rate_none"] == pytest.approx(1.0, abs=1e-5)
        assert set(m["per_subject_top1"]) == {"s0", "s1", "s2"}
        assert set(m["per_target"]) == set(dataset.target_ids)
    assert seen[-1] == 3 * len(ev.methods)


def test_fixed_model_and_optimistic_protocol(dataset):
    model = fit_model(dataset, kind="angular", rays=["head-hand"])
    ev = evaluate(dataset, rays=["head-hand"], model=model)
    assert ev.protocol == "fixed model"
    assert [m.name for m in ev.methods] == ["model (angular)", "uncorrected", "perpendicular"]
    adaptive = fit_model(dataset, kind="adaptive", rays=["elbow-hand", "head-hand"])
    ev2 = evaluate(dataset, model=adaptive)
    assert ev2.methods[0].name == "model (adaptive)"
    everyone = evaluate(dataset, rays=["head-hand"], methods=["paper"], cv="none")
    assert everyone.protocol.startswith("fit and test")


def test_adaptive_labels_policies(dataset):
    results = {}
    for labels in ("none", "asked", "all"):
        cfg = EvalConfig(adapt_labels=labels, adaptive_rays=("elbow-hand", "head-hand"))  # type: ignore[arg-type]
        results[labels] = evaluate(dataset, methods=["adaptive"], config=cfg).methods[0].headline
    # With constant errors people do not differ, so adapting cannot hurt much.
    assert results["all"].accuracy_top1 >= results["none"].accuracy_top1 - 0.05
    one = evaluate(dataset, methods=["adaptive"], config=EvalConfig(adaptive_rays=("head-hand",)))
    assert one.methods[0].rays == ("head-hand",)
    assert 0.0 <= one.methods[0].headline.mean_confidence <= 1.0


def test_fit_model_kinds_and_errors(dataset):
    assert isinstance(fit_model(dataset, rays=["elbow-hand"], per_target=True), AngularErrorModel)
    assert isinstance(fit_model(dataset, kind="fused", rays=["elbow-hand", "head-hand"]), FusedErrorModel)
    assert isinstance(
        fit_model(dataset, kind="adaptive", rays=["elbow-hand", "head-index"]), AdaptiveErrorModel
    )
    with pytest.raises(InputError, match="one ray"):
        fit_model(dataset, kind="angular", rays=["elbow-hand", "head-hand"])
    with pytest.raises(InputError, match="unknown model kind"):
        fit_model(dataset, kind="neural")
    with pytest.raises(InputError, match="no joints for ray"):
        fit_model(dataset, rays=["eye-index"])
    with pytest.raises(InputError, match="unknown method"):
        evaluate(dataset, methods=["magic"])
    with pytest.raises(InputError, match="at least 2 subjects"):
        evaluate(dataset.select(dataset.subject == "s0"), methods=["paper"])
