"""``deixis warmup``'s library half: every kernel group compiled or loaded, and the no-cache advice."""

import pytest

from deixis.bench import warmup
from deixis.errors import OutputError


def test_every_group_is_compiled_or_loaded_and_names_its_cache() -> None:
    seen: list[str] = []
    groups = warmup.warm_kernels(progress=seen.append)
    assert [g.name for g in groups] == seen == ["resolve", "render", "perception"]
    for g in groups:
        assert g.compiled + g.loaded + g.ready >= 1, g
        assert g.cache_dir
    # A second run has nothing to compile or load.
    again = warmup.warm_kernels()
    assert sum(g.compiled + g.loaded for g in again) == 0
    assert all(g.ready >= 1 for g in again)


def test_nowhere_to_cache_is_an_output_error_with_the_advice(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_locator() -> list[object]:
        raise RuntimeError("cannot cache function 'kernel': no locator available for file 'x.py'")

    monkeypatch.setattr(warmup, "_resolve", no_locator)
    with pytest.raises(OutputError, match="NUMBA_CACHE_DIR"):
        warmup.warm_kernels()
