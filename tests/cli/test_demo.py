import json

from typer.testing import CliRunner

from deixis.cli.app import app


def test_demo_writes_figure_and_tables(tmp_path):
    out = tmp_path / "demo"
    result = CliRunner().invoke(app, ["demo", "--output", str(out), "--gestures", "1"])
    assert result.exit_code == 0, result.output
    assert "elbow-hand" in result.stdout and "head-hand" in result.stdout
    assert "never within D_thresh" in result.stdout
    for name in ("figure7.png", "separation.csv", "separation.md", "separation.json"):
        assert (out / name).stat().st_size > 0
    summary = json.loads((out / "separation.json").read_text())
    assert summary  # a JSON summary of the run
    assert not list(tmp_path.glob(".*.tmp"))
