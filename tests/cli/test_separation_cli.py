"""``deixis separation``: a quick run writes Figure 7 and the tables; bad options fail in one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from deixis.cli.app import app, main
from deixis.outputs import MARKER


def test_separation_json(tmp_path: Path) -> None:
    out = tmp_path / "sep"
    args = ["separation", "-o", str(out), "--gestures", "1", "--separations", "3,30", "--json"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["config"]["separations"] == [0.03, 0.3] and data["config"]["gestures"] == 1
    assert {p.name for p in out.iterdir()} == {
        MARKER,
        "figure7.png",
        "separation.csv",
        "separation.md",
        "separation.json",
    }
    assert data["files"]["figure"].endswith("figure7.png")


def test_separation_table(tmp_path: Path) -> None:
    args = ["separation", "-o", str(tmp_path), "--gestures", "1", "--separations", "10", "--paper-metric"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "Where ambiguity ends" in result.stdout and "head-hand" in result.stdout


def test_bad_separations(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["separation", "-o", str(tmp_path), "--separations", "2,x"])
    assert exc.value.code == 2  # a usage error, naming the option
    assert "Invalid value for '--separations'" in capsys.readouterr().err
