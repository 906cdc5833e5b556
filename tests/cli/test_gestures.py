"""``deixis gestures``: a synthetic recording written as CSV/JSONL, listed as a table and as JSON lines."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from deixis.cli.app import app, main
from deixis.gesture.synthetic import Segment, pointing_script, scripted_stream
from deixis.sim.people import SyntheticPerson
from deixis.skeleton.readers import write_skeleton

runner = CliRunner()


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    stream, _ = scripted_stream(pointing_script((2.0, 0.6, 0.9)), rate=30, noise=0.002, rng=0)
    path = tmp_path / "rec.csv"
    write_skeleton(stream, path)
    return path


def test_json_lines(recording: Path) -> None:
    result = runner.invoke(app, ["gestures", str(recording), "--json"])
    assert result.exit_code == 0, result.output
    lines = [json.loads(line) for line in result.output.splitlines()]
    assert len(lines) == 1
    g = lines[0]
    assert g["person"] == "1" and g["arm"] == "right"
    assert 1.8 < g["onset"] < 2.3 and g["end"] > g["fired"] > g["onset"]
    assert len(g["ray"]["direction"]) == 3


def test_table(recording: Path) -> None:
    result = runner.invoke(app, ["gestures", str(recording)])
    assert result.exit_code == 0, result.output
    assert "right" in result.output and "rec.csv" in result.output


def test_options_reach_the_recogniser(recording: Path) -> None:
    longer = runner.invoke(app, ["gestures", str(recording), "--json", "--hold-time", "5"])
    assert longer.exit_code == 0 and longer.output.strip() == ""
    request = runner.invoke(app, ["gestures", str(recording), "--json", "--at", "3.5"])
    assert request.exit_code == 0 and request.output.strip() == ""


def test_paper_conditions_fire_on_a_seated_rest(tmp_path: Path) -> None:
    stream, _ = scripted_stream(
        [Segment("rest", 4.0, posture="seated_lap")], person=SyntheticPerson(seated=True), rate=30
    )
    path = tmp_path / "seated.jsonl"
    write_skeleton(stream, path)
    default = runner.invoke(app, ["gestures", str(path), "--json"])
    paper = runner.invoke(app, ["gestures", str(path), "--json", "--paper"])
    assert default.exit_code == 0 and default.output.strip() == ""
    assert paper.exit_code == 0 and len(paper.output.splitlines()) == 2  # both forearms


def test_bad_file_is_one_line_and_exit_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t,person,hadn_x,hadn_y,hadn_z\n0,1,0,0,0\n")
    with pytest.raises(SystemExit) as exit_info:
        main(["gestures", str(bad)])
    assert exit_info.value.code == 1
    err = capsys.readouterr().err
    assert err.startswith("deixis: error:") and "unknown joint 'hadn'" in err
