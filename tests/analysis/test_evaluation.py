import re

import numpy as np
import pytest

from data.synthetic_trials import constant_errors, make_dataset
from deixis.analysis.evaluate import (
    DEFAULT_METHODS,
    METHODS,
    EvalConfig,
    Method,
    PerpendicularBaseline,
    SelectedModel,
    evaluate,
    fit_model,
    headline_rule,
    metrics_from_distances,
)
from deixis.data.trials import TrialsDataset
from deixis.errors import InputError
from deixis.model import AdaptiveErrorModel, AngularErrorModel, FusedErrorModel
from deixis.model.base import ErrorModel
from deixis.resolve.decide import ResolverConfig
from deixis.skeleton.joints import Joint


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


def only(ds: TrialsDataset, *joints: Joint) -> TrialsDataset:
    """``ds`` with only ``joints`` recorded (a tracker that gives less)."""
    kept = {j: ds.joints[j] for j in joints}
    return TrialsDataset(ds.subject, ds.trial, ds.t, ds.target, kept, ds.targets, ds.meta, ds.radius, ds.arms)


def test_leave_one_subject_out(dataset):
    seen = []
    ev = evaluate(dataset, rays=["elbow-hand", "head-hand"], progress=lambda d, t, label: seen.append(d))
    assert ev.protocol == "leave-one-subject-out" and ev.n_trials == dataset.n_rows
    names = {m.name for m in ev.methods}
    assert names == set(DEFAULT_METHODS) and "adaptive-nested" in METHODS
    assert ev.skipped == ()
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
    assert data["skipped"] == []
    assert seen[-1] == 3 * len(ev.methods)
    assert ev.truth is not None and ev.methods[0].distances is not None
    assert ev.methods[0].distances.shape == (dataset.n_rows, len(dataset.target_ids))


def test_headline_rules_are_the_models_own_in_both_protocols(dataset):
    config = EvalConfig(adapt_rule="threshold")
    ev = evaluate(dataset, rays=["head-hand"], methods=["paper", "fused", "adaptive"], config=config)
    assert [m.rule for m in ev.methods] == ["ratio", "probability", "threshold"]
    for name in ("paper", "adaptive"):
        kind = "angular" if name == "paper" else "adaptive"
        fitted = fit_model(
            dataset, kind=kind, rays=["head-hand"] if name == "paper" else ["head-hand", "elbow-hand"]
        )
        fixed = evaluate(dataset, model=fitted, config=config)
        assert fixed.methods[0].rule == ev.method(name).rule
    assert headline_rule(PerpendicularBaseline()) == "ratio"
    assert headline_rule(FusedErrorModel()) == "probability"


def test_fixed_model_uses_its_own_rays_and_per_target_statistics(dataset):
    model = fit_model(dataset, kind="angular", rays=["head-index"], per_target=True)
    ev = evaluate(dataset, model=model)  # no --ray: the model's own, not the default head-hand
    assert ev.protocol == "fixed model"
    assert [m.name for m in ev.methods] == [
        "model (angular)",
        "model (angular), per target",
        "uncorrected",
        "perpendicular",
    ]
    assert {m.ray for m in ev.methods} == {"head-index"}
    assert "12 of the 12 targets" in ev.methods[1].notes[0]
    with pytest.raises(InputError, match="reads head-index, not head-hand"):
        evaluate(dataset, model=model, rays=["head-hand"])
    adaptive = fit_model(dataset, kind="adaptive", rays=["elbow-hand", "head-hand"])
    ev2 = evaluate(dataset, model=adaptive)
    assert ev2.methods[0].name == "model (adaptive)"
    assert [m.ray for m in ev2.methods if m.name == "perpendicular"] == ["elbow-hand", "head-hand"]
    everyone = evaluate(dataset, rays=["head-hand"], methods=["paper"], cv="none")
    assert everyone.protocol.startswith("fit and test")


def test_per_target_method_uses_each_targets_statistics():
    # Every target has its own mean error: the pooled model cannot correct them all, per-target can.
    def errors(subject, target, rng):
        phase = 11 * target[0] + 5 * target[1] + 3 * target[2]
        e = rng.normal([0.2 * np.cos(phase), 0.2 * np.sin(phase)], 0.01)
        return {"head-hand": (float(e[0]), float(e[1]))}

    ds = make_dataset(errors, n_subjects=3, reps=3, seed=1)
    ev = evaluate(ds, rays=["head-hand"], methods=["paper", "per-target"])
    paper, per_target = ev.method("paper").headline, ev.method("per-target").headline
    assert paper.accuracy_top1 < 0.8
    assert per_target.accuracy_top1 > 0.95


def test_a_dataset_with_only_a_head_and_a_fingertip():
    ds = only(
        make_dataset(constant_errors(sd=0.02), n_subjects=3, reps=1, seed=2),
        Joint.HEAD,
        Joint.RIGHT_INDEX_TIP,
    )
    ev = evaluate(ds, rays=["head-index"])
    assert {m.name for m in ev.methods} == {"uncorrected", "perpendicular", "paper", "per-target"}
    skipped = dict(ev.skipped)
    assert set(skipped) == {"directional:head-index", "fused", "fused-directional", "adaptive:head-index"}
    assert "left_shoulder, right_shoulder (its body frame)" in skipped["directional:head-index"]
    assert "needs at least 2 of its rays" in skipped["fused"] and "has 1: head-index" in skipped["fused"]
    assert "right_shoulder" in skipped["adaptive:head-index"]
    with pytest.raises(InputError, match=r"no method applies.*fused: needs at least 2 of its rays"):
        evaluate(ds, methods=["fused"])
    # The default ray is absent: the error lists the rays the dataset has.
    with pytest.raises(
        InputError, match="'head-hand' \\(the default; pass --ray\\); rays it has: head-index"
    ):
        evaluate(ds)
    with pytest.raises(InputError, match="rays it has: head-index"):
        fit_model(ds)


class ShiftedPaper(AngularErrorModel):
    """A user's own model class: the paper's model, its mean pushed off by a fixed angle."""

    def __init__(self, ray: str = "head-hand", *, shift: float = 0.0) -> None:
        super().__init__(ray)
        self.shift = shift

    def fit(self, joints, targets, **kwargs):
        super().fit(joints, targets, **kwargs)
        self.mean_ = self.mean_ + self.shift
        return self


def test_your_own_model_class_under_the_same_protocol(dataset):
    methods = [
        "paper",
        Method("mine", ShiftedPaper("head-hand", shift=0.0)),
        Method("off", ShiftedPaper(shift=0.3)),
    ]
    ev = evaluate(dataset, rays=["head-hand"], methods=methods)
    same, off = ev.method("mine").headline, ev.method("off").headline
    assert same == ev.method("paper").headline
    assert off.accuracy_top1 < same.accuracy_top1 - 0.3
    assert ev.method("mine").rule == "ratio"  # an angular kind: the paper's rule


def test_nested_selection_chooses_inside_each_training_fold():
    # Head-hand is nearly exact here and elbow-hand noisy: the selection should prefer head-hand.
    def errors(subject, target, rng):
        return {
            "head-hand": tuple(rng.normal([0.05, -0.02], 0.005)),
            "elbow-hand": tuple(rng.normal([0.1, 0.1], 0.15)),
        }

    ds = make_dataset(errors, n_subjects=4, reps=1, seed=3)
    elbow, head = (AdaptiveErrorModel((r,), degree=0) for r in ("elbow-hand", "head-hand"))
    config = EvalConfig(nested_degrees=(0,))
    fitted = SelectedModel([elbow, head], config=config).fit(
        dict(ds.joints), ds.target_positions(), subjects=ds.subject, target_ids=ds.target
    )
    assert fitted.choice_ == "head-hand, degree 0"
    assert fitted.scores_["head-hand, degree 0"] > fitted.scores_["elbow-hand, degree 0"] + 0.1
    assert fitted.rays == ("head-hand",) and isinstance(fitted.best_, AdaptiveErrorModel)
    assert fitted.to_dict()["kind"] == "adaptive"  # saving a selection saves its choice
    with pytest.raises(InputError, match="share their dof"):
        SelectedModel([elbow, AdaptiveErrorModel(("head-hand", "elbow-hand"))]).fit(
            dict(ds.joints), ds.target_positions(), subjects=ds.subject
        )
    # In the evaluation: pairs of these rays, one choice per outer fold, named in the notes.
    rays = ("elbow-hand", "head-hand", "head-index")
    ev = evaluate(ds, methods=["adaptive-nested"], config=EvalConfig(nested_rays=rays, nested_degrees=(0, 1)))
    result = ev.method("adaptive-nested")
    assert result.rule == "ratio" and result.dof == 4 and result.rays == rays
    note = result.notes[0]
    assert note.startswith("chosen inside each training fold: ")
    assert sum(int(n) for n in re.findall(r"\((\d) of 4 folds\)", note)) == 4
    assert result.headline.accuracy_top1 > 0.9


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
    angular = fit_model(dataset, per_target=True)
    assert isinstance(angular, AngularErrorModel) and angular.rays == ("head-hand",)  # the default ray
    assert isinstance(fit_model(dataset, kind="fused", rays=["elbow-hand", "head-hand"]), FusedErrorModel)
    assert isinstance(
        fit_model(dataset, kind="adaptive", rays=["elbow-hand", "head-index"]), AdaptiveErrorModel
    )
    with pytest.raises(InputError, match="one ray"):
        fit_model(dataset, kind="angular", rays=["elbow-hand", "head-hand"])
    with pytest.raises(InputError, match="unknown model kind"):
        fit_model(dataset, kind="neural")
    with pytest.raises(InputError, match=r"no joints for ray 'eye-index'.*rays it has: elbow-hand"):
        fit_model(dataset, rays=["eye-index"])
    with pytest.raises(InputError, match="unknown method"):
        evaluate(dataset, methods=["magic"])
    with pytest.raises(InputError, match="at least 2 subjects"):
        evaluate(dataset.select(dataset.subject == "s0"), methods=["paper"])


def test_fitted_source_is_shortened_at_a_word():
    ds = make_dataset(constant_errors(), n_subjects=2, reps=1)
    long = "a study of pointing gestures recorded with optical motion capture in virtual reality, 13 people"
    meta = type(ds.meta)(source=long, subjects=ds.meta.subjects)
    ds = TrialsDataset(ds.subject, ds.trial, ds.t, ds.target, ds.joints, ds.targets, meta)
    model = fit_model(ds)
    assert isinstance(model, AngularErrorModel)
    inner = model.source_.split("(", 1)[1].rstrip(")")
    assert inner.endswith(" …") and long.startswith(inner[:-2]) and long[len(inner) - 2] == " "


def test_too_few_people_after_dropping_rows_says_why(dataset):
    model = AdaptiveErrorModel(("head-hand",), max_error_deg=1.0)  # the errors here are 3-9 degrees
    with pytest.raises(
        InputError,
        match=r"at least 2 people.*got 0 \(48 of 48 rows left out: 48 with an error above max_error_deg=1 ",
    ):
        model.fit(
            dict(dataset.select(dataset.subject != "s2").joints),
            dataset.select(dataset.subject != "s2").target_positions(),
            subjects=dataset.subject[dataset.subject != "s2"],
        )
    assert isinstance(model, ErrorModel)
