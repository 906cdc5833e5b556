"""The sample recordings in examples/ are what scripts/make_examples.py makes, and the docs' commands on
them give the documented answers (the cup, the laptop, the bananas)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from deixis.cli.app import main

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPT = EXAMPLES.parent / "scripts" / "make_examples.py"


def _run(args, capsys):
    try:
        main(args)
        code = 0
    except SystemExit as exit_info:
        code = exit_info.code
    out = capsys.readouterr()
    return code, out.out, out.err


def test_examples_are_what_the_script_makes(tmp_path):
    spec = importlib.util.spec_from_file_location("make_examples", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--out", str(tmp_path)]) == 0
    assert (tmp_path / "pointing.csv").read_bytes() == (EXAMPLES / "pointing.csv").read_bytes()
    for name in ("bag.mcap", "metadata.yaml"):
        assert (tmp_path / "pointing_bag" / name).read_bytes() == (
            EXAMPLES / "pointing_bag" / name
        ).read_bytes()


@pytest.mark.parametrize("recording", ["pointing.csv", "pointing_bag"])
def test_resolve_skeleton_on_the_examples_finds_each_target(recording, capsys):
    code, out, err = _run(
        [
            "resolve",
            "--skeleton",
            str(EXAMPLES / recording),
            "--targets",
            str(EXAMPLES / "targets.csv"),
            "--json",
        ],
        capsys,
    )
    assert code == 0, err
    rows = [json.loads(line) for line in out.splitlines()]
    assert [(r["arm"], r["decision"], r["target"]) for r in rows] == [
        ("right", "unique", "1"),
        ("right", "unique", "3"),
        ("left", "unique", "4"),
    ]
