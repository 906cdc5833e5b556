"""scripts/fuzz_readers.py (``make fuzz``) runs: every reader's seed files are valid and a few mutations of
each end in a DeixisError or are accepted (the campaign itself, 10,000 per reader, is make fuzz's)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "fuzz_readers.py"


def test_a_short_campaign_finds_no_foreign_exception(capsys, monkeypatch):
    spec = importlib.util.spec_from_file_location("fuzz_readers", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "fuzz_readers", module)  # its dataclasses look their module up
    spec.loader.exec_module(module)
    assert module.main(["--n", "8", "--seed", "3"]) == 0
    table = capsys.readouterr().out
    for name in ("skeleton-csv", "ply-binary", "model-json", "ros-params-yaml", "rgbd-folder"):
        assert f"| {name} | 8 |" in table
