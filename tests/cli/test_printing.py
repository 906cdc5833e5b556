"""What the commands print: user text literally (never as rich markup), strict JSON, a readable --help."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import typer
from rich.text import Text
from typer.testing import CliRunner

from data.synthetic_trials import constant_errors, make_dataset
from deixis.cli.app import app, main
from deixis.cli.common import echo_json, esc, json_ready
from deixis.data.trials import write_trials

JOINTS = {
    "head": [2.0, 0.0, 1.64],
    "right_shoulder": [2.0, 0.23, 1.43],
    "right_elbow": [1.79, -0.075, 1.336],
    "right_hand": [1.572, -0.0125, 1.217],
    "up": [0, 0, 1],
}
HOSTILE = (
    "id,x,y,z,label\n[x],1.0,0.10,0.75,[b]cup[/b]\n[/red],1.0,-0.05,0.75,[/red]\n3,1.0,0.4,0.75,laptop\n"
)


def run_main(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(args)
    out = capsys.readouterr()
    return int(exc.value.code or 0), out.out, out.err


def test_labels_ids_and_file_names_print_as_written(tmp_path: Path, capsys) -> None:
    joints = tmp_path / "[x].json"
    joints.write_text(json.dumps(JOINTS))
    targets = tmp_path / "t.csv"
    targets.write_text(HOSTILE)
    code, out, err = run_main(["resolve", "-j", str(joints), "-t", str(targets)], capsys)
    assert code == 0, err
    assert "[x].json (elbow-hand): ambiguous" in out
    for text in ("[b]cup[/b]", "[/red]", "[x]"):
        assert text in out
    # The question is built from the labels, and printed as written too.
    assert "Did you mean the [/red] on the left or the [b]cup[/b] on the right?" in out


def test_gestures_prints_the_recording_name_as_written(tmp_path: Path, capsys) -> None:
    from deixis.gesture.synthetic import pointing_script, scripted_stream
    from deixis.skeleton.readers import write_skeleton

    stream, _ = scripted_stream(pointing_script((2.0, 0.6, 0.9)), rate=30, noise=0.002, rng=0)
    path = tmp_path / "[bold]rec.csv"
    write_skeleton(stream, path)
    code, out, _ = run_main(["gestures", str(path)], capsys)
    assert code == 0
    assert "[bold]rec.csv: 1 people" in out


def test_analyze_prints_paths_as_written_and_json_nan_as_null(tmp_path: Path, capsys) -> None:
    ds = make_dataset(constant_errors(), n_subjects=2, reps=1)
    # Every target behind the person: the head-hand errors are all undefined (NaN statistics).
    behind = dataclasses.replace(
        ds, targets={k: v * np.array([-1.0, 1.0, 1.0]) for k, v in ds.targets.items()}
    )
    folder = write_trials(behind, tmp_path / "ds")
    out_dir = tmp_path / "[red]report"
    args = ["analyze", str(folder), "-o", str(out_dir), "--ray", "head-hand", "--no-figures"]
    code, out, err = run_main([*args, "--json"], capsys)
    assert code == 0, err
    (row,) = json.loads(out)["all_targets"]  # strict JSON: json.loads would accept NaN, so check the text
    assert "NaN" not in out and row["theta_mean_deg"] is None and row["n_invalid"] == 24
    code, out, err = run_main(args, capsys)
    assert code == 0, err
    assert f"wrote {out_dir / 'angular_errors.md'}" in out.replace("\n", "")


def test_json_ready_writes_null_for_every_non_finite_number(capsys) -> None:
    data = {"a": float("nan"), "b": [1.0, float("inf"), {"c": -float("inf")}], "d": np.float64("nan"), "e": 2}
    assert json_ready(data) == {"a": None, "b": [1.0, None, {"c": None}], "d": None, "e": 2}
    echo_json(data)
    assert json.loads(capsys.readouterr().out) == {
        "a": None,
        "b": [1.0, None, {"c": None}],
        "d": None,
        "e": 2,
    }


def test_esc_leaves_the_text_as_rich_prints_it() -> None:
    for text in ("[b]cup[/b]", "[/red]", "a\\[b]", "plain"):
        assert Text.from_markup(esc(text)).plain == text


def _commands(group: typer.Typer) -> list[list[str]]:
    import typer.main

    def walk(command: object, path: list[str]) -> list[list[str]]:
        sub = getattr(command, "commands", None)
        if not sub:
            return [path]
        return [path, *(p for name, c in sub.items() for p in walk(c, [*path, name]))]

    return walk(typer.main.get_command(group), [])


@pytest.mark.parametrize("path", _commands(app), ids=lambda p: " ".join(p) or "deixis")
def test_help_shows_flags_untyped_and_every_help_text_as_written(path: list[str]) -> None:
    import typer.main

    command = typer.main.get_command(app)
    for name in path:
        command = command.commands[name]  # type: ignore[attr-defined]
    result = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "400"})
    assert result.exit_code == 0, result.output
    assert "<bool>" not in result.output
    text = " ".join(result.output.replace("│", " ").split())
    for param in command.params:  # type: ignore[attr-defined]
        if param.help:
            written = " ".join(Text.from_markup(param.help).plain.split())
            assert written in text, f"{param.name}: {written!r} not in the help"


def test_resolve_help_keeps_the_brackets_of_the_joints_format() -> None:
    result = CliRunner().invoke(app, ["resolve", "--help"], env={"COLUMNS": "400"})
    assert "{joint: [x, y, z], ...}" in result.output


def test_output_is_spelled_the_same_everywhere() -> None:
    import typer.main

    offenders = []
    for path in _commands(app):
        command = typer.main.get_command(app)
        for name in path:
            command = command.commands[name]  # type: ignore[attr-defined]
        for param in getattr(command, "params", []):
            opts = set(getattr(param, "opts", ()))
            if "-o" in opts and "--output" not in opts:
                offenders.append((path, sorted(opts)))
            if "--out" in opts:
                offenders.append((path, sorted(opts)))
    assert offenders == []
