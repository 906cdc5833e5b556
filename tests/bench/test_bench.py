"""``deixis bench``'s machinery: contexts, interleaved timing, anchors, skipping without the real frames."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from deixis.bench import BenchContext, BenchResult, all_benchmarks, time_interleaved
from deixis.cli.app import app
from deixis.errors import InputError

runner = CliRunner()


def test_context_checks_anchors_and_threads() -> None:
    with pytest.raises(InputError, match="unknown anchor"):
        BenchContext(anchors=("pcl",))
    with pytest.raises(InputError, match="threads"):
        BenchContext(threads=0)
    assert BenchContext(data=None).frames() is None


def test_time_interleaved_gives_each_function_a_median_and_a_range() -> None:
    calls = {"a": 0, "b": 0}

    def a() -> None:
        calls["a"] += 1

    def b() -> None:
        calls["b"] += 1

    t = time_interleaved({"a": a, "b": b}, repeat=3, rounds=4, warmup=1)
    assert calls == {"a": 13, "b": 13}
    assert all(x.low <= x.median <= x.high for x in t.values())


def test_anchor_ratio() -> None:
    r = BenchResult("x", "y", 0.002, anchor="memory", anchor_seconds=0.0005)
    assert r.anchor_ratio == pytest.approx(4.0)
    assert BenchResult("x", "y", 0.002).anchor_ratio is None


def test_every_benchmark_is_registered() -> None:
    names = set(all_benchmarks())
    assert {
        "resolve.cloud_300k",
        "resolve.scaling",
        "resolve.threads",
        "perception.real_reestimated",
    } <= names
    assert {"command.resolve_objects", "command.segment"} <= names


def test_real_frames_skip_with_a_note(tmp_path: Path) -> None:
    from deixis.bench.perception import real_reestimated

    r = real_reestimated(BenchContext(data=tmp_path, quick=True))
    assert (
        r.description.startswith("skipped") and str(tmp_path) in r.description and "--data" in r.description
    )


def test_resolve_benchmark_checks_against_the_reference() -> None:
    from deixis.bench.resolve import resolve_cloud_300k

    r = resolve_cloud_300k(BenchContext(repeat=5, quick=True))
    assert r.anchor_ratio is not None and r.anchor_ratio > 0
    assert float(r.extra["max_error"]) <= float(r.extra["error_bound"])


def test_cli_table_json_and_a_missing_anchor() -> None:
    table = runner.invoke(app, ["bench", "resolve.points", "--repeat", "2", "--quick"])
    assert table.exit_code == 0, table.output
    assert "vs anchor" in table.stdout
    missing = runner.invoke(
        app, ["bench", "perception.tracked", "--quick", "--repeat", "2", "--anchor", "open3d"]
    )
    try:
        import open3d  # noqa: F401
    except ImportError:
        assert missing.exit_code == 1
        assert "make anchors" in str(missing.exception)
    else:
        assert missing.exit_code == 0
    bad = runner.invoke(app, ["bench", "resolve.points", "--anchor", "pcl"])
    assert bad.exit_code == 2


def test_the_command_inputs_folder_is_removed_at_exit(tmp_path: Path) -> None:
    script = "from deixis.bench.commands import _files\nprint(_files()['folder'])\n"
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    cmd = [sys.executable, "-c", script]
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    folder = Path(done.stdout.strip())
    assert folder.parent == tmp_path and folder.name.startswith("deixis-bench-")
    assert not folder.exists()
