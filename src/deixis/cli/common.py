"""Helpers shared by the CLI commands: parsing vectors, printing JSON and rich text safely, loading models.

Text a user controls (target labels, object ids, person ids, file names, questions built from labels)
is printed through :func:`esc` or as :class:`rich.text.Text`, never as rich markup: a label
``[b]cup[/b]`` prints as written, and ``[/red]`` cannot break the table.
"""

from __future__ import annotations

import json
import math
import sys
from typing import Any

import numpy as np
from rich.markup import escape

from deixis.errors import InputError
from deixis.parsing import strict_float

__all__ = ["echo_json", "esc", "json_ready", "model_for", "parse_vector"]


def esc(value: object) -> str:
    """``str(value)`` escaped for rich markup (``None`` is the empty string)."""
    return "" if value is None else escape(str(value))


def parse_vector(text: str, name: str = "vector") -> np.ndarray:
    """Parse ``"0,0,1"`` into a 3-vector; raise :class:`InputError` naming ``name`` otherwise.

    Numbers are read strictly (:func:`deixis.parsing.strict_float`): ``0_5`` is refused, not read as 5.
    """
    try:
        values = [strict_float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{name}: expected three comma-separated numbers like 0,0,1, got {text!r}") from None
    if len(values) != 3 or not np.all(np.isfinite(values)) or np.linalg.norm(values) == 0:
        raise InputError(f"{name}: expected three finite numbers, not all zero, got {text!r}")
    return np.asarray(values)


def json_ready(data: Any) -> Any:
    """``data`` with every NaN or infinite float replaced by ``None`` (JSON has no such numbers)."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: json_ready(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [json_ready(v) for v in data]
    if isinstance(data, np.generic):
        return json_ready(data.item())
    return data


def echo_json(data: Any) -> None:
    """Print ``data`` as one line of strict JSON on stdout; NaN and infinities are written as ``null``."""
    sys.stdout.write(json.dumps(json_ready(data), allow_nan=False) + "\n")
    sys.stdout.flush()


def model_for(ray: str | None, model: str | None, *, metric: str | None = None) -> Any:
    """The model a command resolves with; checks that the model reads ``ray``.

    ``model`` (preset or JSON file), else the paper's ALL-targets OpenNI preset for ``ray`` (elbow-hand by
    default).
    """
    from deixis.geometry.rays import RaySpec
    from deixis.model import load_model

    if model is None:
        spec = RaySpec.parse(ray or "elbow-hand")
        if spec.name not in ("elbow-hand", "head-hand"):
            raise InputError(f"no preset for ray {spec.name!r}: pass --model with a fitted model JSON")
        model = "NI-Elbow-Hand" if spec.name == "elbow-hand" else "NI-Head-Hand"
    pm = load_model(model, metric=metric)
    if ray is not None and RaySpec.parse(ray).name not in pm.rays:
        raise InputError(f"model {model!r} reads the {', '.join(pm.rays)} ray, not {RaySpec.parse(ray).name}")
    return pm
