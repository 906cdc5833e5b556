import json

import pytest
from typer.testing import CliRunner

from data.synthetic_trials import constant_errors, make_dataset
from deixis.cli.app import app, main
from deixis.data.trials import write_trials
from deixis.outputs import MARKER


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    ds = make_dataset(constant_errors(), n_subjects=2, reps=1)
    return write_trials(ds, tmp_path_factory.mktemp("an") / "ds")


def test_analyze_json(folder, tmp_path):
    out = tmp_path / "report"
    result = CliRunner().invoke(app, ["analyze", str(folder), "-o", str(out), "--ray", "head-hand", "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["rays"] == ["head-hand"]
    assert {"angular_errors.md", "angular_errors.csv", "figure5_head-hand.png", "figure6.png", MARKER} == {
        p.name for p in out.iterdir()
    }
    (row,) = data["all_targets"]
    assert row["ray"] == "head-hand" and row["n"] == 24 and row["n_invalid"] == 0


def test_analyze_table_without_figures(folder, tmp_path):
    result = CliRunner().invoke(app, ["analyze", str(folder), "-o", str(tmp_path / "r"), "--no-figures"])
    assert result.exit_code == 0, result.output
    assert "elbow-hand" in result.stdout
    assert not list((tmp_path / "r").glob("*.png"))


def test_analyze_bad_ray(folder, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["analyze", str(folder), "-o", str(tmp_path / "r"), "--ray", "eye-index"])
    assert exc.value.code == 1
    assert "no joints for ray 'eye-index'" in capsys.readouterr().err
