"""The sample recordings in examples/ are what scripts/make_examples.py makes, and the docs' commands on
them give the documented answers (the cup, the laptop, the bananas)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from deixis.cli.app import main
from deixis.skeleton.readers import read_skeleton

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


def _same_numbers(made: str, kept: str) -> None:
    """The same lines and fields; numbers equal to 1e-12 (numpy's SIMD sin/cos differ by an ulp or so from
    one CPU to another, so the last digit of a printed float may too)."""
    made_lines, kept_lines = made.splitlines(), kept.splitlines()
    assert len(made_lines) == len(kept_lines)
    for i, (a, b) in enumerate(zip(made_lines, kept_lines, strict=True)):
        fa, fb = a.split(","), b.split(",")
        assert len(fa) == len(fb), f"line {i + 1}"
        for x, y in zip(fa, fb, strict=True):
            if x == y:
                continue
            assert float(x) == pytest.approx(float(y), rel=1e-12, abs=1e-12), f"line {i + 1}: {x} vs {y}"


def test_examples_are_what_the_script_makes(tmp_path):
    spec = importlib.util.spec_from_file_location("make_examples", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--out", str(tmp_path)]) == 0
    _same_numbers((tmp_path / "pointing.csv").read_text(), (EXAMPLES / "pointing.csv").read_text())
    made_yaml = (tmp_path / "pointing_bag" / "metadata.yaml").read_bytes()
    assert made_yaml == (EXAMPLES / "pointing_bag" / "metadata.yaml").read_bytes()
    made, kept = (read_skeleton(p) for p in (tmp_path / "pointing_bag", EXAMPLES / "pointing_bag"))
    assert made.frame == kept.frame
    assert [t.person for t in made.tracks] == [t.person for t in kept.tracks]
    for a, b in zip(made.tracks, kept.tracks, strict=True):
        assert a.joints == b.joints
        np.testing.assert_array_equal(a.time, b.time)
        np.testing.assert_allclose(a.positions, b.positions, rtol=1e-12, atol=1e-12)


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
