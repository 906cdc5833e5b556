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
