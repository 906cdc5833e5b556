import json

import pytest
from typer.testing import CliRunner

from data.synthetic_trials import constant_errors, make_dataset
from deixis.cli.app import app, main
from deixis.data.trials import write_trials
from deixis.model import load_model


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    ds = make_dataset(constant_errors(eh=(0.15, 0.10)), n_subjects=3, reps=1)
    return write_trials(ds, tmp_path_factory.mktemp("fit") / "ds")


def run_main(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def test_fit_angular_per_target(folder, tmp_path):
    out = tmp_path / "m.json"
    result = CliRunner().invoke(
        app, ["fit", str(folder), "--ray", "elbow-hand", "--per-target", "-o", str(out)]
    )
    assert result.exit_code == 0, result.output
    model = load_model(out)
    assert model.rays == ("elbow-hand",)
    data = json.loads(out.read_text())
    assert data["kind"] == "angular" and len(data["per_target"]) == 12
    assert data["mean_deg"][0] == pytest.approx(8.6, abs=0.5)


@pytest.mark.parametrize(
    ("kind", "rays"),
    [
        ("fused", ["elbow-hand", "head-hand"]),
        ("directional", ["head-hand"]),
        ("adaptive", ["head-index", "elbow-hand"]),
    ],
)
def test_fit_other_kinds_json(folder, tmp_path, kind, rays):
    out = tmp_path / f"{kind}.json"
    args = ["fit", str(folder), "--kind", kind, "-o", str(out), "--json"]
    for r in rays:
        args += ["--ray", r]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["kind"] == kind
    assert load_model(out).to_dict()["kind"] == kind


def test_fit_errors(folder, tmp_path, capsys):
    code, _, err = run_main(["fit", str(folder), "--kind", "neural", "-o", str(tmp_path / "x.json")], capsys)
    assert code == 1 and "unknown model kind" in err
    code, _, err = run_main(
        ["fit", str(folder), "--ray", "eye-index", "-o", str(tmp_path / "x.json")], capsys
    )
    assert code == 1 and "no joints for ray" in err
    assert CliRunner().invoke(app, ["fit", str(tmp_path / "missing"), "-o", "x.json"]).exit_code == 2
