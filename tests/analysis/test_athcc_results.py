"""Regression guard for the headline numbers of docs/RESULTS.md, on the real ATHCC data.

Leave one participant out, all 27 targets competing. If one of these moves, a change altered what the
models compute: find out why before updating RESULTS.md. Skipped when ../shared is absent.
"""

import pytest

from strategies import SHARED

ATHCC = SHARED / "data" / "athcc"
pytestmark = pytest.mark.skipif(not ATHCC.is_dir(), reason=f"../shared/data/athcc not found: {ATHCC}")


@pytest.fixture(scope="module")
def evaluation():
    from deixis.analysis.evaluate import evaluate
    from deixis.data.convert import convert_athcc

    dataset = convert_athcc(ATHCC)
    return evaluate(
        dataset,
        rays=("head-hand", "elbow-hand", "head-index"),
        methods=("uncorrected", "paper", "per-target", "adaptive"),
    )


@pytest.mark.parametrize(
    ("method", "ray", "top1"),
    [
        ("paper", "head-hand", 70.0),
        ("paper", "elbow-hand", 52.1),
        ("paper", "head-index", 77.1),
        ("uncorrected", "head-hand", 37.6),
        ("uncorrected", "elbow-hand", 15.7),
    ],
)
def test_the_papers_model_matches_the_independent_reference(evaluation, method, ray, top1):
    result = evaluation.method(method, ray).by_rule["ratio"]
    assert 100 * result.accuracy_top1 == pytest.approx(top1, abs=0.15)


def test_per_target_statistics_do_not_help_across_people(evaluation):
    """RESULTS.md, "What helped": the paper's Tables 1-2 as a model, below the pooled model."""
    per_target = evaluation.method("per-target", "head-hand").by_rule["ratio"]
    assert 100 * per_target.accuracy_top1 == pytest.approx(65.2, abs=0.15)
    assert per_target.accuracy_top1 < evaluation.method("paper", "head-hand").by_rule["ratio"].accuracy_top1


def test_the_best_model_meets_the_goals(evaluation):
    result = evaluation.method("adaptive").by_rule["ratio"]
    assert 100 * result.accuracy_top1 == pytest.approx(90.9, abs=0.15)
    assert 100 * result.rate_unique == pytest.approx(63.5, abs=0.15)
    assert 100 * result.accuracy_unique == pytest.approx(97.8, abs=0.15)
    assert result.accuracy_top1 >= 0.90 and result.accuracy_unique >= 0.97 and result.rate_unique >= 0.60


def test_the_options_chosen_inside_each_fold():
    """The nested selection's headline (RESULTS.md, "Selection without peeking"): a minute of CPU."""
    from deixis.analysis.evaluate import evaluate
    from deixis.data.convert import convert_athcc

    result = evaluate(convert_athcc(ATHCC), methods=("adaptive-nested",)).method("adaptive-nested")
    ratio = result.by_rule["ratio"]
    assert 100 * ratio.accuracy_top1 == pytest.approx(89.8, abs=0.15)
    assert 100 * ratio.rate_unique == pytest.approx(62.6, abs=0.15)
    assert 100 * ratio.accuracy_unique == pytest.approx(97.4, abs=0.15)
    assert "head-hand+shoulder-index, degree 1 (6 of 13 folds)" in result.notes[0]
