import json

import pytest
from typer.testing import CliRunner

from data.synthetic_trials import constant_errors, make_dataset
from deixis.cli.app import app, main
from deixis.data.trials import write_trials

KEYS = {
    "n_trials",
    "accuracy_top1",
    "rate_unique",
    "rate_ambiguous",
    "rate_none",
    "accuracy_unique",
    "brier",
    "ece",
}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    ds = make_dataset(constant_errors(sd=0.02), n_subjects=3, reps=1, seed=2)
    return write_trials(ds, tmp_path_factory.mktemp("ev") / "ds")


def test_evaluate_cv_json(folder, tmp_path):
    md = tmp_path / "table.md"
    args = ["evaluate", str(folder), "--cv", "subject", "--ray", "elbow-hand", "--ray", "head-hand"]
    result = CliRunner().invoke(app, [*args, "--json", "--markdown", str(md)])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["protocol"] == "leave-one-subject-out" and data["n_trials"] == 36 and data["n_targets"] == 12
    names = {(m["name"], m["ray"]) for m in data["methods"]}
    assert ("paper", "elbow-hand") in names and ("perpendicular", "head-hand") in names
    assert ("uncorrected", "head-hand") in names and any(n == "adaptive" for n, _ in names)
    for m in data["methods"]:
        assert set(m) >= KEYS
    assert md.read_text().startswith("| method | ray(s) | rule |")


def test_evaluate_fixed_model_table(folder, tmp_path):
    model = tmp_path / "m.json"
    assert (
        CliRunner().invoke(app, ["fit", str(folder), "--ray", "head-hand", "-o", str(model)]).exit_code == 0
    )
    result = CliRunner().invoke(app, ["evaluate", str(folder), "--model", str(model), "--ray", "head-hand"])
    assert result.exit_code == 0, result.output
    assert "fixed model" in result.stdout and "perpendicular" in result.stdout


def test_evaluate_subset_of_methods(folder):
    result = CliRunner().invoke(app, ["evaluate", str(folder), "--method", "paper", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert [m["name"] for m in data["methods"]] == ["paper"]


def test_evaluate_errors(folder, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", str(folder), "--cv", "random"])
    assert exc.value.code == 1 and "--cv must be" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", str(folder), "--method", "magic"])
    assert exc.value.code == 1 and "unknown method" in capsys.readouterr().err


def run_main(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def test_outputs_are_checked_before_any_work(folder, tmp_path, capsys):
    before = (folder / "targets.csv").read_bytes()
    for option, path in (("--markdown", folder / "targets.csv"), ("--csv", folder / "meta.json")):
        code, _, err = run_main(["evaluate", str(folder), "--method", "paper", option, str(path)], capsys)
        assert code == 1 and option in err and "would overwrite the input" in err
    code, _, err = run_main(["evaluate", str(folder), "--method", "paper", "--figures", str(folder)], capsys)
    assert code == 1 and "would replace the folder holding the input" in err
    figs = tmp_path / "figs"
    code, _, err = run_main(
        [
            "evaluate",
            str(folder),
            "--method",
            "paper",
            "--figures",
            str(figs),
            "--markdown",
            str(figs / "t.md"),
        ],
        capsys,
    )
    assert code == 1 and "is inside --figures" in err and not figs.exists()
    assert (folder / "targets.csv").read_bytes() == before


def test_evaluate_writes_csv_and_figures(folder, tmp_path):
    figs, table = tmp_path / "figs", tmp_path / "table.csv"
    args = ["evaluate", str(folder), "--method", "paper", "--method", "per-target", "--csv", str(table)]
    result = CliRunner().invoke(app, [*args, "--figures", str(figs)])
    assert result.exit_code == 0, result.output
    assert table.read_text().startswith("method,rays,rule,headline,")
    names = sorted(p.name for p in figs.glob("*.png"))
    assert names == [
        "confusion_paper_head-hand.png",
        "confusion_per-target_head-hand.png",
        "reliability.png",
        "targets_paper_head-hand.png",
        "targets_per-target_head-hand.png",
    ]


def test_methods_that_cannot_apply_are_listed_with_the_reason(tmp_path):
    from deixis.data.trials import TrialsDataset
    from deixis.skeleton.joints import Joint

    ds = make_dataset(constant_errors(sd=0.02), n_subjects=3, reps=1, seed=2)
    kept = {j: ds.joints[j] for j in (Joint.HEAD, Joint.RIGHT_INDEX_TIP)}
    small = write_trials(
        TrialsDataset(ds.subject, ds.trial, ds.t, ds.target, kept, ds.targets, ds.meta), tmp_path / "ds"
    )
    md = tmp_path / "t.md"
    result = CliRunner().invoke(app, ["evaluate", str(small), "--ray", "head-index", "--markdown", str(md)])
    assert result.exit_code == 0, result.output
    assert "skipped fused: needs at least 2 of its rays" in " ".join(result.stdout.split())
    assert (
        "- skipped directional:head-index: needs joint(s) left_shoulder, right_shoulder (its body"
        in md.read_text()
    )
    data = json.loads(
        CliRunner().invoke(app, ["evaluate", str(small), "--ray", "head-index", "--json"]).stdout
    )
    assert {s["method"] for s in data["skipped"]} == {
        "directional:head-index",
        "fused",
        "fused-directional",
        "adaptive:head-index",
    }
    result = CliRunner().invoke(app, ["evaluate", str(small), "--method", "fused"])
    assert result.exit_code == 1 and "needs at least 2 of its rays" in str(result.exception)


def test_fixed_model_notes_print_user_text_as_written(folder, tmp_path):
    import numpy as np

    from deixis.data.trials import TrialsDataset

    ds = make_dataset(constant_errors(sd=0.02), n_subjects=2, reps=1, seed=9)
    names = {t: f"[bold]{t}[/bold]" for t in ds.target_ids}
    other = TrialsDataset(
        ds.subject, ds.trial, ds.t, np.array([names[str(t)] for t in ds.target]), ds.joints,
        {names[k]: v for k, v in ds.targets.items()}, ds.meta,
    )  # fmt: skip
    model = tmp_path / "m.json"
    fit = CliRunner().invoke(
        app, ["fit", str(write_trials(other, tmp_path / "o")), "--per-target", "-o", str(model)]
    )
    assert fit.exit_code == 0, fit.output
    result = CliRunner().invoke(app, ["evaluate", str(folder), "--model", str(model)])
    assert result.exit_code == 0, result.output
    flat = " ".join(result.stdout.split())
    assert "(targets [bold]T00[/bold]" in flat and "scored with the pooled statistics" in flat


def test_a_figures_folder_of_other_files_is_refused_before_any_work(folder, tmp_path, capsys):
    figs = tmp_path / "figs"
    figs.mkdir()
    (figs / "notes.txt").write_text("mine")
    code, _, err = run_main(["evaluate", str(folder), "--figures", str(figs)], capsys)
    assert code == 1 and "holds files deixis did not write (notes.txt)" in err
    assert (figs / "notes.txt").read_text() == "mine"
