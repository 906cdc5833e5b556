"""Helpers shared by the CLI commands: parsing vectors, printing JSON, loading inputs with clear errors."""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np

from deixis.errors import InputError

__all__ = ["echo_json", "parse_vector"]


def parse_vector(text: str, name: str = "vector") -> np.ndarray:
    """Parse ``"0,0,1"`` into a 3-vector; raise :class:`InputError` naming ``name`` otherwise."""
    try:
        values = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        raise InputError(f"{name}: expected three comma-separated numbers like 0,0,1, got {text!r}") from None
    if len(values) != 3 or not np.all(np.isfinite(values)) or np.linalg.norm(values) == 0:
        raise InputError(f"{name}: expected three finite numbers, not all zero, got {text!r}")
    return np.asarray(values)


def echo_json(data: Any) -> None:
    """Print ``data`` as one JSON line on stdout."""
    sys.stdout.write(json.dumps(data, allow_nan=False) + "\n")
    sys.stdout.flush()
