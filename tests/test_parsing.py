"""deixis.parsing: strict numbers, JSON with depth and range limits, text files with a BOM."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from deixis.errors import DataFormatError
from deixis.parsing import csv_rows, json_depth, loads_json, read_json, read_text, strict_float, strict_floats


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


def test_loads_json_309_digit_integers_beyond_the_float_range():
    # 309 digits pass the length check, yet 9...9 (309 nines) > 1.8e308: no OverflowError may escape.
    with pytest.raises(DataFormatError, match="out of range"):
        loads_json("[" + "9" * 309 + "]", source="x")
    assert loads_json("[" + "1" + "0" * 307 + "]", source="x") == [10**307]


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), max_size=20))
def test_strict_floats_agrees_with_strict_float(values):
    texts = [repr(v) for v in values]
    assert strict_floats(texts).tolist() == [strict_float(t) for t in texts]


@pytest.mark.parametrize("bad", ["0_277414", "1e400", "", "１２", "0x10"])
def test_strict_floats_refuses_what_strict_float_refuses(bad):
    with pytest.raises(ValueError):
        strict_floats(["1.5", bad])


def test_csv_rows_numbers_records_by_their_first_line():
    text = 'a,b\n\n# note\n"x\ny",2\r\n3,4'
    assert csv_rows(text, source="s", comments=True) == [(1, ["a", "b"]), (4, ["x\ny", "2"]), (6, ["3", "4"])]
    assert csv_rows("a\n# b\n", source="s") == [(1, ["a"]), (2, ["# b"])]


def test_csv_rows_names_the_line_of_malformed_csv():
    with pytest.raises(DataFormatError, match=r"^s: line 2: malformed CSV"):
        csv_rows("a\n" + "x" * 200_000 + "\n", source="s")
