"""Shared Hypothesis strategies and helpers for the deixis tests."""

from __future__ import annotations

from pathlib import Path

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
