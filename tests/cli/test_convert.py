import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from deixis.cli.app import app, main

ATHCC = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "athcc"


def run_main(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


@pytest.mark.shared
@pytest.mark.skipif(not (ATHCC / "endpoints").is_dir(), reason=f"../shared/data/athcc not found: {ATHCC}")
def test_convert_athcc_json(tmp_path):
    out = tmp_path / "athcc"
    result = CliRunner().invoke(app, ["convert", "athcc", str(ATHCC), str(out), "--subject", "3", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["trials"] == 135 and summary["targets"] == 27 and summary["subjects"] == 1
    assert {"right_elbow", "head", "right_index_tip"} <= set(summary["joints"])
    assert (out / "trials.csv").exists() and (out / "meta.json").exists()


def test_convert_missing_source_is_a_usage_error(tmp_path):
    result = CliRunner().invoke(app, ["convert", "athcc", str(tmp_path / "nope"), str(tmp_path / "out")])
    assert result.exit_code == 2


def test_convert_not_athcc_is_one_line_error(tmp_path, capsys):
    code, _, err = run_main(["convert", "athcc", str(tmp_path), str(tmp_path / "out")], capsys)
    assert code == 1
    assert err.startswith("deixis: error:") and "no such file" in err and "Traceback" not in err
