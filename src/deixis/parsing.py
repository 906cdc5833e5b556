"""Where data enters: text files, JSON and numbers read strictly, with errors that name the source.

Every reader and every network input of deixis goes through these few functions, so the same hostile
input gets the same clear :class:`~deixis.errors.DataFormatError` everywhere:

- :func:`read_text` reads a UTF-8 file, accepting the byte-order mark spreadsheet tools write, and turns
  a missing file, a folder, undecodable bytes or a file over ``max_bytes`` into one message naming it.
- :func:`loads_json` parses JSON with a nesting limit (``max_depth``, checked without recursion) and
  numbers checked for range: an integer that no float holds (``10**400``) or a float literal that
  overflows (``1e400``) is an error, not an ``OverflowError`` later or an infinity.
- :func:`strict_float` parses one number as CSV and the command line write it: ``[+-]`` digits, an
  optional fraction and exponent, or ``nan``/``inf``. Python's ``float`` also takes ``0_277414``
  (277414) and full-width digits; a coordinate written that way is a typo, not 277 km.
- :func:`csv_rows` splits CSV text into records numbered by the line they start on, so a reader can
  name the line of a bad cell; malformed CSV is an error naming the source and line.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deixis.errors import DataFormatError

__all__ = [
    "DEFAULT_MAX_BYTES",
    "DEFAULT_MAX_DEPTH",
    "csv_rows",
    "json_depth",
    "loads_json",
    "read_json",
    "read_text",
    "strict_float",
    "strict_floats",
]

#: Nesting deeper than this is refused: no deixis file or message nests more than a few levels.
DEFAULT_MAX_DEPTH = 64
#: Text and JSON files larger than this are refused before they are read whole (1 GiB).
DEFAULT_MAX_BYTES = 1 << 30

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?", re.ASCII)
_SPECIAL = {
    **dict.fromkeys(("nan", "+nan", "-nan"), math.nan),
    **dict.fromkeys(("inf", "+inf", "infinity", "+infinity"), math.inf),
    **dict.fromkeys(("-inf", "-infinity"), -math.inf),
}
_MAX_INT_DIGITS = 309  # 1.8e308 is the largest float: longer integers cannot be a coordinate or a time


def strict_float(text: str) -> float:
    """Parse ``text`` (surrounding whitespace allowed) as a decimal number; raise ``ValueError`` otherwise.

    Accepts what a CSV file or a command line writes: ``-1.5``, ``.5``, ``2e-3``, ``nan``, ``inf``. Refuses
    underscores, non-ASCII digits, hexadecimal and empty text. A literal beyond the float range
    (``1e400``) is refused rather than read as infinity.
    """
    s = text.strip()
    special = _SPECIAL.get(s.lower())
    if special is not None:
        return special
    if not _NUMBER.fullmatch(s):
        raise ValueError(f"not a number: {text!r}")
    value = float(s)
    if math.isinf(value):
        raise ValueError(f"number out of range: {text!r}")
    return value


def strict_floats(texts: Sequence[str]) -> NDArray[np.float64]:
    """:func:`strict_float` of every text, as a float64 array; ``ValueError`` if one is not a number.

    Vectorised when it can be: for ASCII text without underscores Python's ``float`` (which numpy uses)
    accepts exactly what :func:`strict_float` does, apart from overflow to infinity, checked after.
    The error does not say which text is bad: call :func:`strict_float` on each to find it.
    """
    joined = "".join(texts)
    if joined.isascii() and "_" not in joined:
        try:
            values = np.array(texts, dtype=np.float64).reshape(len(texts))
        except ValueError:
            pass  # an empty or malformed text: found below
        else:
            if not np.any(np.isinf(values)):
                return values
    return np.array([strict_float(t) for t in texts], dtype=np.float64).reshape(len(texts))


def read_text(path: str | os.PathLike[str], *, what: str = "file", max_bytes: int = DEFAULT_MAX_BYTES) -> str:
    """The text of the UTF-8 file ``path`` (a leading byte-order mark dropped, newlines as they are).

    Raises :class:`DataFormatError` naming the path when it is missing, a folder, larger than
    ``max_bytes``, unreadable, or not UTF-8 (with the byte offset of the first bad byte).
    """
    p = Path(path)
    try:
        if p.is_dir():
            raise DataFormatError(f"{p}: is a folder, expected a {what}")
        size = p.stat().st_size
        if size > max_bytes:
            raise DataFormatError(f"{p}: {size} bytes, more than the {max_bytes} a {what} may have")
        data = p.read_bytes()
    except FileNotFoundError:
        raise DataFormatError(f"{p}: {what} not found") from None
    except OSError as err:
        raise DataFormatError(f"{p}: cannot read the {what}: {err.strerror or err}") from err
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise DataFormatError(
            f"{p}: not UTF-8 text (byte {err.start}: {data[err.start : err.start + 1]!r}); is it a {what}?"
        ) from None


def _parse_int(text: str) -> int | float:
    digits = len(text.lstrip("+-"))
    if digits > _MAX_INT_DIGITS:
        raise _NumberRangeError(f"an integer of {digits} digits")
    value = int(text)
    if abs(value) > 2**53:  # beyond exact float integers: keep it if a float holds it, it is data anyway
        try:
            float(value)
        except OverflowError:  # 309 digits can still exceed 1.8e308
            raise _NumberRangeError(f"an integer of {digits} digits") from None
    return value


def _parse_float(text: str) -> float:
    value = float(text)
    if math.isinf(value):
        raise _NumberRangeError(f"the number {text[:40]}{'…' if len(text) > 40 else ''}")
    return value


class _NumberRangeError(ValueError):
    pass


def json_depth(value: Any) -> int:
    """The nesting depth of a parsed JSON value (a scalar is 0, ``[1]`` is 1), without recursion."""
    depth, stack = 0, [(value, 0)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, dict):
            children: Any = item.values()
        elif isinstance(item, list):
            children = item
        else:
            continue
        depth = max(depth, level + 1)
        stack.extend((child, level + 1) for child in children if isinstance(child, dict | list))
    return depth


def loads_json(text: str | bytes, *, source: str, max_depth: int = DEFAULT_MAX_DEPTH) -> Any:
    """Parse JSON ``text`` from ``source`` (named in every error) with a depth and a number-range limit.

    ``NaN`` and ``Infinity`` literals are accepted as Python writes them (readers check values against
    what they expect); integers longer than 309 digits and float literals beyond the float range are
    refused, as is nesting deeper than ``max_depth``.
    """
    if isinstance(text, bytes | bytearray):
        try:
            text = bytes(text).decode("utf-8-sig")
        except UnicodeDecodeError as err:
            raise DataFormatError(f"{source}: not UTF-8 (byte {err.start})") from None
    elif text.startswith("\ufeff"):
        text = text[1:]
    try:
        value = json.loads(text, parse_int=_parse_int, parse_float=_parse_float)
    except _NumberRangeError as err:
        raise DataFormatError(f"{source}: {err} is out of range") from None
    except RecursionError:
        raise DataFormatError(f"{source}: JSON nested deeper than {max_depth} levels") from None
    except json.JSONDecodeError as err:
        raise DataFormatError(
            f"{source}: invalid JSON at line {err.lineno} column {err.colno}: {err.msg}"
        ) from None
    except ValueError as err:  # e.g. Python's limit on integer-string conversion
        raise DataFormatError(f"{source}: invalid JSON: {err}") from None
    if json_depth(value) > max_depth:
        raise DataFormatError(f"{source}: JSON nested deeper than {max_depth} levels")
    return value


def read_json(
    path: str | os.PathLike[str],
    *,
    what: str = "JSON file",
    max_depth: int = DEFAULT_MAX_DEPTH,
    max_bytes: int = DEFAULT_MAX_BYTES,
) -> Any:
    """:func:`read_text` then :func:`loads_json`, every error naming ``path``."""
    return loads_json(read_text(path, what=what, max_bytes=max_bytes), source=str(path), max_depth=max_depth)


def csv_rows(text: str, *, source: str, comments: bool = False) -> list[tuple[int, list[str]]]:
    """The records of CSV ``text`` as ``(line, cells)``, ``line`` being the 1-based line it starts on.

    Records whose cells are all blank are dropped, and so are lines starting with ``#`` (after spaces)
    when ``comments``. Malformed CSV (a field over the csv module's size limit, a stray quote at the end)
    raises :class:`DataFormatError` naming ``source`` and the line.
    """
    numbered = [
        (n, line)
        for n, line in enumerate(io.StringIO(text, newline=""), start=1)
        if not (comments and line.lstrip().startswith("#"))
    ]
    reader = csv.reader(line for _, line in numbered)
    rows: list[tuple[int, list[str]]] = []
    consumed = 0
    try:
        for cells in reader:
            start = numbered[consumed][0]
            consumed = reader.line_num
            if any(c.strip() for c in cells):
                rows.append((start, cells))
    except csv.Error as err:
        line = numbered[min(reader.line_num, len(numbered)) - 1][0] if numbered else 1
        raise DataFormatError(f"{source}: line {line}: malformed CSV ({err})") from None
    return rows
