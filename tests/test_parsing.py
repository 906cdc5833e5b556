"""deixis.parsing: strict numbers, JSON with depth and range limits, text files with a BOM."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from deixis.errors import DataFormatError
from deixis.parsing import json_depth, loads_json, read_json, read_text, strict_float


@pytest.mark.parametrize("text", ["0_277414", "1_0", "١", "0x10", "", "  ", "1e400", "-1e400", "1..2", "e5"])
def test_strict_float_refuses_what_is_not_a_plain_number(text):
    with pytest.raises(ValueError):
        strict_float(text)


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_strict_float_reads_what_python_writes(x):
    assert strict_float(repr(x)) == x


def test_strict_float_specials():
    assert math.isnan(strict_float("NaN"))
    assert strict_float("-inf") == -math.inf
    assert strict_float(" .5 ") == 0.5


@pytest.mark.parametrize(
    "text",
    ["[" + "1" * 400 + ", 0, 1]", "[1e400]", "[-1e999]", "[" * 100_000 + "]" * 100_000, "{", "[1,]"],
)
def test_loads_json_refuses_with_the_source_named(text):
    with pytest.raises(DataFormatError, match=r"^joints\.json: "):
        loads_json(text, source="joints.json")


def test_loads_json_depth_limit_and_bom():
    assert loads_json("\ufeff" + "[" * 64 + "]" * 64, source="x") is not None
    with pytest.raises(DataFormatError, match="nested deeper than 64"):
        loads_json("[" * 65 + "]" * 65, source="x")
    assert json_depth({"a": [1, {"b": []}]}) == 4
    assert loads_json(b"\xef\xbb\xbf{}", source="x") == {}


def test_read_text_names_the_problem(tmp_path):
    with pytest.raises(DataFormatError, match="not found"):
        read_text(tmp_path / "missing.csv")
    with pytest.raises(DataFormatError, match="is a folder"):
        read_text(tmp_path)
    (tmp_path / "bin.csv").write_bytes(b"id,x\n\xff\xfe\x00")
    with pytest.raises(DataFormatError, match="not UTF-8 text"):
        read_text(tmp_path / "bin.csv")
    (tmp_path / "big.json").write_text("[" + "0," * 100 + "0]")
    with pytest.raises(DataFormatError, match="more than the 10"):
        read_json(tmp_path / "big.json", max_bytes=10)
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbfid,x\n")
    assert read_text(tmp_path / "bom.csv") == "id,x\n"
