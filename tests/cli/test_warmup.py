"""``deixis warmup``: the table or JSON of what was compiled, a separate cache folder, bad folders."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from deixis.cli.app import app

runner = CliRunner()


def test_warmup_reports_every_group() -> None:
    result = runner.invoke(app, ["warmup", "--json"])
    assert result.exit_code == 0, result.output
    groups = json.loads(result.stdout)
    assert [g["group"] for g in groups] == ["resolve", "render", "perception"]
    assert all(g["compiled"] + g["loaded"] + g["ready"] >= 1 for g in groups)
    table = runner.invoke(app, ["warmup"])
    assert table.exit_code == 0
    assert "every kernel was cached already" in table.stdout


def test_a_file_is_no_cache_folder(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    result = runner.invoke(app, ["warmup", "--cache-dir", str(f)])
    assert result.exit_code == 2


@pytest.mark.slow
def test_cache_dir_receives_the_kernels_and_later_runs_find_them(tmp_path: Path) -> None:
    cache = tmp_path / "numba-cache"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    cmd = [sys.executable, "-m", "deixis", "warmup", "--json", "--cache-dir", str(cache)]
    first = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600, check=False)
    assert first.returncode == 0, first.stderr
    groups = json.loads(first.stdout)
    assert all(g["cache_dir"].startswith(str(cache.resolve())) for g in groups)
    assert sum(g["compiled"] for g in groups) > 0
    assert any(cache.rglob("*.nbi"))
    env["NUMBA_CACHE_DIR"] = str(cache)
    second = subprocess.run(cmd[:5], capture_output=True, text=True, env=env, timeout=600, check=False)
    assert second.returncode == 0, second.stderr
    assert sum(g["compiled"] for g in json.loads(second.stdout)) == 0
