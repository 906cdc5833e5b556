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


def test_fit_refuses_to_overwrite_its_own_input_before_any_work(folder, capsys):
    before = (folder / "trials.csv").read_bytes()
    code, _, err = run_main(["fit", str(folder), "-o", str(folder / "trials.csv")], capsys)
    assert code == 1 and "--out" in err and "would overwrite the input" in err
    assert (folder / "trials.csv").read_bytes() == before
    code, _, err = run_main(["fit", str(folder), "-o", str(folder)], capsys)
    assert code != 0


def test_fit_defaults_to_the_evaluations_ray(folder, tmp_path):
    out = tmp_path / "m.json"
    result = CliRunner().invoke(app, ["fit", str(folder), "-o", str(out), "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["ray"] == "head-hand"


def test_fit_prints_target_ids_as_written(tmp_path):
    import numpy as np

    from deixis.data.trials import TrialsDataset

    ds = make_dataset(constant_errors(), n_subjects=2, reps=1)
    names = {t: f"[red]{t}[/red]" for t in ds.target_ids}
    renamed = TrialsDataset(
        ds.subject, ds.trial, ds.t, np.array([names[str(t)] for t in ds.target]), ds.joints,
        {names[k]: v for k, v in ds.targets.items()}, ds.meta,
    )  # fmt: skip
    folder = write_trials(renamed, tmp_path / "ds")
    result = CliRunner().invoke(app, ["fit", str(folder), "--per-target", "-o", str(tmp_path / "m.json")])
    assert result.exit_code == 0, result.output
    assert "[red]T00[/red]" in result.stdout


def test_fit_lists_the_rays_a_dataset_has(tmp_path, capsys):
    from deixis.data.trials import TrialsDataset
    from deixis.skeleton.joints import Joint

    ds = make_dataset(constant_errors(), n_subjects=2, reps=1)
    kept = {j: ds.joints[j] for j in (Joint.HEAD, Joint.RIGHT_INDEX_TIP)}
    small = TrialsDataset(ds.subject, ds.trial, ds.t, ds.target, kept, ds.targets, ds.meta)
    folder = write_trials(small, tmp_path / "ds")
    code, _, err = run_main(["fit", str(folder), "-o", str(tmp_path / "m.json")], capsys)
    assert code == 1 and "'head-hand' (the default; pass --ray); rays it has: head-index" in err
