"""Helpers shared by the CLI commands: parsing vectors, printing JSON, loading inputs with clear errors."""

from __future__ import annotations

import json
import sys
from typing import Any

import numpy as np

from deixis.errors import InputError

__all__ = ["echo_json", "model_for", "parse_vector"]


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


def model_for(ray: str | None, model: str | None, *, metric: str | None = None) -> Any:
    """The model a command resolves with: ``model`` (preset or JSON file), else the paper's ALL-targets
    OpenNI preset for ``ray`` (elbow-hand by default); checks that the model reads ``ray``."""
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
