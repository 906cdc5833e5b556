"""The top-level package: ``import deixis`` is light, and every public name still resolves."""

from __future__ import annotations

import subprocess
import sys

import pytest

import deixis


def _python(script: str) -> subprocess.CompletedProcess[str]:
    """Run ``script`` in a fresh interpreter (so that nothing is imported yet); it must succeed."""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    return done


def test_import_deixis_loads_only_its_errors():
    script = (
        "import sys, deixis\n"
        "heavy = ('numpy', 'deixis.gesture', 'deixis.model', 'deixis.resolve')\n"
        "heavy = [m for m in heavy if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "print(deixis.__version__)\n"
    )
    assert _python(script).stdout.strip() == deixis.__version__


@pytest.mark.parametrize("name", sorted(set(deixis.__all__) - {"__version__"}))
def test_every_public_name_resolves_to_its_module_object(name):
    value = getattr(deixis, name)
    module = __import__(deixis._LAZY[name], fromlist=[name]) if name in deixis._LAZY else deixis
    assert value is getattr(module, name)
    assert name in dir(deixis)


def test_star_import_gives_every_public_name():
    scope: dict[str, object] = {}
    exec("from deixis import *", scope)
    assert set(deixis.__all__) <= set(scope)


def test_resolve_is_the_function_after_its_subpackage_is_imported():
    script = (
        "import deixis\n"
        "import deixis.resolve.candidates\n"
        "from deixis.resolve.decide import resolve\n"
        "assert deixis.resolve is resolve, deixis.resolve\n"
        "import deixis.resolve as r\n"
        "assert r is resolve, r\n"
    )
    _python(script)


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = deixis.nope  # type: ignore[attr-defined]
