"""Shared Hypothesis strategies and helpers for the deixis tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"

finite = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False, allow_infinity=False)
vectors = hnp.arrays(np.float64, (3,), elements=finite)


@st.composite
def unit_vectors(draw: st.DrawFn, min_norm: float = 1e-3) -> np.ndarray:
    """Unit 3-vectors (drawn non-degenerate)."""
    v = draw(vectors.filter(lambda x: np.linalg.norm(x) > min_norm))
    return v / np.linalg.norm(v)


@st.composite
def rotations(draw: st.DrawFn) -> np.ndarray:
    """Random proper rotation matrices from unit quaternions."""
    q = draw(
        hnp.arrays(np.float64, (4,), elements=st.floats(-1, 1)).filter(lambda x: np.linalg.norm(x) > 0.1)
    )
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def non_vertical(up: np.ndarray = np.array([0.0, 0.0, 1.0]), margin: float = 1e-3):  # type: ignore[no-untyped-def]
    """Unit vectors not within ``margin`` of +-up."""
    return unit_vectors().filter(lambda d: abs(float(np.dot(d, up))) < 1 - margin)


#: Text that readers must refuse or read right, never crash on (the fuzz campaign's list, shortened).
HOSTILE_TOKENS = (
    "1" + "0" * 400, "-" + "9" * 309, "1e400", "1e200", "NaN", "Infinity", "-inf", "[" * 70 + "]" * 70,
    "\ufeff", "[bold red]x[/]", "0_277414", "１２", "\x00", "\r", "\n", ",,", '"', "-1", "0", "", "null",
    "9223372036854775808", "\u2028", "#",
)  # fmt: skip


@st.composite
def mutated(draw: st.DrawFn, data: bytes, tokens: tuple[str, ...] = ()) -> bytes:
    """``data`` after one to three mutations: bit flips, truncation, a duplicated or deleted slice or line,
    a hostile token inserted or put in place of a number (what ``scripts/fuzz_readers.py`` does, drawn by
    Hypothesis so that a failure shrinks)."""
    for _ in range(draw(st.integers(1, 3))):
        n = len(data)
        kind = draw(st.sampled_from(["flip", "truncate", "duplicate", "delete", "line", "token", "number"]))
        pos = draw(st.integers(0, n))
        if kind == "flip" and n:
            out = bytearray(data)
            out[min(pos, n - 1)] ^= 1 << draw(st.integers(0, 7))
            data = bytes(out)
        elif kind == "truncate":
            data = data[:pos]
        elif kind in ("duplicate", "delete"):
            end = min(n, pos + draw(st.integers(1, 64)))
            data = data[:pos] + data[pos:end] + data[pos:] if kind == "duplicate" else data[:pos] + data[end:]
        elif kind == "line":
            lines = data.split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            lines.insert(i, lines[i])
            data = b"\n".join(lines)
        elif kind == "number":
            import re

            found = list(re.finditer(rb"-?\d+(?:\.\d+)?(?:[eE][+-]?\d+)?", data))
            if found:
                m = draw(st.sampled_from(found))
                token = draw(st.sampled_from(HOSTILE_TOKENS + tokens)).encode()
                data = data[: m.start()] + token + data[m.end() :]
        else:
            data = data[:pos] + draw(st.sampled_from(HOSTILE_TOKENS + tokens)).encode() + data[pos:]
    return data


def read_or_refuse(read: Callable[[Path], Any], path: Path) -> Any:
    """``read(path)``, with numpy's warnings as errors; None if it raised a :class:`DeixisError`.

    Any other exception propagates and fails the test: bad input must end in a ``DeixisError``.
    """
    import warnings

    from deixis.errors import DeixisError

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            return read(path)
        except DeixisError:
            return None
