"""Evaluation figures: one folder, written as a whole, one reliability diagram and two figures per method."""

import numpy as np
import pytest

from data.synthetic_trials import constant_errors, make_dataset
from deixis.analysis.evaluate import evaluate
from deixis.analysis.evaluation_figures import evaluation_figures, slug
from deixis.data.trials import TrialsDataset
from deixis.errors import InputError, OutputError
from deixis.outputs import MARKER

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def evaluation():
    ds = make_dataset(constant_errors(sd=0.03), n_subjects=3, reps=1, seed=5)
    # A target id that matplotlib would read as mathematics, and one with markup-like brackets.
    names = dict(zip(ds.target_ids, ["$x^2$", "[bold]t[/bold]", *ds.target_ids[2:]], strict=True))
    renamed = TrialsDataset(
        ds.subject,
        ds.trial,
        ds.t,
        np.array([names[str(t)] for t in ds.target]),
        ds.joints,
        {names[k]: v for k, v in ds.targets.items()},
        ds.meta,
    )
    return evaluate(renamed, rays=["head-hand"], methods=["paper", "fused"])


def test_the_folder_holds_every_figure(evaluation, tmp_path):
    out = tmp_path / "figures"
    files = evaluation_figures(evaluation, out)
    expected = {"reliability.png"} | {
        f"{p}_{slug(m)}.png" for m in evaluation.methods for p in ("targets", "confusion")
    }
    assert {f.name for f in files} == expected and len(files) == 5
    assert {p.name for p in out.iterdir()} == expected | {MARKER}
    for f in files:
        assert f.read_bytes()[:8] == PNG
    assert slug(evaluation.methods[1]) == "fused_elbow-hand+head-hand+head-index+shoulder-index"
    # A second run replaces the folder as a whole; no temporary folder stays behind.
    evaluation_figures(evaluation, out)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_a_folder_of_other_files_is_not_replaced(evaluation, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(OutputError, match="holds files deixis did not write"):
        evaluation_figures(evaluation, out)
    assert (out / "notes.txt").read_text() == "keep me"


def test_figures_need_the_per_trial_distances(evaluation, tmp_path):
    from dataclasses import replace

    bare = replace(evaluation, methods=tuple(replace(m, distances=None) for m in evaluation.methods))
    with pytest.raises(InputError, match="no per-trial distances"):
        evaluation_figures(bare, tmp_path / "x")
    assert not (tmp_path / "x").exists()
