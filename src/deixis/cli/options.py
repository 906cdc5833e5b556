"""The options several commands share, declared once, and the parsers that check every option value.

Each alias below is an ``Annotated`` type a command uses as ``d_thresh: DThresh = 2.0``; the default
stays in the command's signature, the declaration (names, help, parser) lives here.

Values are checked where they enter, by the parsers: numbers are read with
:func:`deixis.parsing.strict_float` (``0_277414`` is a typo, not 277414, and ``1e400`` is not infinity),
must be finite unless said otherwise, and must lie in the option's range. A bad value is a usage error
(exit code 2) naming the option: ``deixis: error: Invalid value for '--seed': expected an integer >= 0,
got '-1'``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from numpy.typing import NDArray

from deixis.parsing import strict_float

__all__ = [
    "MAX_SEED",
    "DThresh",
    "HoldTime",
    "Json",
    "Model",
    "NoCorrection",
    "OutputFolder",
    "PaperMetric",
    "Ratio",
    "Ray",
    "Rule",
    "Seed",
    "Up",
    "choice",
    "integer",
    "number",
    "vector",
]

_INT = re.compile(r"[+-]?\d+", re.ASCII)


def _num(x: float) -> str:
    """A bound as a user reads it: whole numbers in full (4294967295, not 4.29497e+09)."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e18 else f"{x:g}"


def _bounds(gt: float | None, ge: float | None, lt: float | None, le: float | None) -> str:
    marks = ((">", gt), (">=", ge), ("<", lt), ("<=", le))
    return " and ".join(f"{mark} {_num(bound)}" for mark, bound in marks if bound is not None)


def _in_range(x: float, gt: float | None, ge: float | None, lt: float | None, le: float | None) -> bool:
    return (
        (gt is None or x > gt)
        and (ge is None or x >= ge)
        and (lt is None or x < lt)
        and (le is None or x <= le)
    )


def number(
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> Callable[[str | float], float]:
    """A parser of one finite decimal number within the given bounds (none: any finite number)."""
    bounds = _bounds(gt, ge, lt, le)
    expected = f"a number {bounds}" if bounds else "a finite number"

    def parse(text: str | float) -> float:
        try:
            value = strict_float(text) if isinstance(text, str) else float(text)
        except ValueError:
            raise typer.BadParameter(f"expected {expected}, got {text!r}") from None
        if not math.isfinite(value) or not _in_range(value, gt, ge, lt, le):
            raise typer.BadParameter(f"expected {expected}, got {text!r}")
        return value

    return parse


def integer(*, ge: int | None = None, le: int | None = None) -> Callable[[str | int], int]:
    """A parser of one decimal integer (ASCII digits, no underscores) within the given bounds."""
    bounds = _bounds(None, ge, None, le)
    expected = f"an integer {bounds}" if bounds else "an integer"

    def parse(text: str | int) -> int:
        if isinstance(text, bool) or not isinstance(text, int | str):
            raise typer.BadParameter(f"expected {expected}, got {text!r}")
        if isinstance(text, str):
            if not _INT.fullmatch(text.strip()) or len(text.strip()) > 30:
                raise typer.BadParameter(f"expected {expected}, got {text!r}")
            value = int(text.strip())
        else:
            value = text
        if not _in_range(value, None, ge, None, le):
            raise typer.BadParameter(f"expected {expected}, got {text!r}")
        return value

    return parse


def choice(*names: str) -> Callable[[str], str]:
    """A parser accepting exactly one of ``names``."""
    listed = ", ".join(names[:-1]) + f" or {names[-1]}" if len(names) > 1 else names[0]

    def parse(text: str) -> str:
        if text not in names:
            raise typer.BadParameter(f"expected {listed}, got {text!r}")
        return text

    return parse


def vector(text: str | NDArray[np.float64]) -> NDArray[np.float64]:
    """Parse ``"0,0,1"``: three finite numbers, not all zero (a direction such as "up")."""
    if not isinstance(text, str):
        return np.asarray(text, dtype=np.float64)
    try:
        values = [strict_float(v) for v in text.split(",")]
    except ValueError:
        raise typer.BadParameter(f"expected three comma-separated numbers like 0,0,1, got {text!r}") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values) or not any(values):
        raise typer.BadParameter(f"expected three finite numbers, not all zero, got {text!r}")
    return np.asarray(values, dtype=np.float64)


# -- the shared declarations ------------------------------------------------------------------------------
Ray = Annotated[
    str | None,
    typer.Option(help="Ray: elbow-hand (default), head-hand or A-B joint names; picks the preset."),
]
Model = Annotated[
    str | None,
    typer.Option(help="Preset (NI-Elbow-Hand, MS-Head-Hand/T2...) or model JSON. Default: NI-<ray>."),
]
DThresh = Annotated[
    float,
    typer.Option(
        "--d-thresh", parser=number(gt=0), help="D_thresh (> 0): candidates with D above it are out."
    ),
]
Rule = Annotated[
    str,
    typer.Option(
        parser=choice("ratio", "threshold", "probability"),
        help="Ambiguity rule: ratio, threshold or probability.",
    ),
]
Ratio = Annotated[
    float,
    typer.Option(parser=number(gt=0, le=1), help="Ratio test (0 < r <= 1): ambiguous when D1/D2 exceeds it."),
]
NoCorrection = Annotated[bool, typer.Option("--no-correction", help="Do not subtract the mean error.")]
PaperMetric = Annotated[
    bool, typer.Option("--paper-metric", help="Use the paper's literal S = diag(sigma) in degrees.")
]
HoldTime = Annotated[
    float,
    typer.Option(
        "--hold-time", parser=number(gt=0), help="Delta t_g (s, > 0): how long a gesture must hold."
    ),
]
Up = Annotated[
    NDArray[np.float64] | None,
    typer.Option(
        parser=vector,
        metavar="X,Y,Z",
        help="Up vector of the skeleton's frame, e.g. 0,0,1 or 0,-1,0 (default: the input's own, else z).",
    ),
]
#: Largest seed (NumPy's legacy seeds, and what fits every kernel's integer).
MAX_SEED = 2**32 - 1
Seed = Annotated[int, typer.Option(parser=integer(ge=0, le=MAX_SEED), help="Random seed (0 to 2^32 - 1).")]
Json = Annotated[
    bool,
    typer.Option("--json", help="Print JSON instead of a table (NaN and infinite numbers as null)."),
]
OutputFolder = Annotated[
    Path,
    typer.Option(
        "--output",
        "-o",
        file_okay=False,
        help="Folder to write; it appears whole when every file is written, replacing an earlier "
        "output of deixis (never a folder holding other files).",
    ),
]
