"""What every pointing error model offers, and the JSON file format they share.

A model turns one pose and candidate points into Mahalanobis-like distances ``D`` (0 = exactly where
the model expects the target; ``D`` around 1-2 = typical). The resolver only needs that, so the paper's
single-ray model, the fused-ray model and the direction-dependent model are interchangeable.

File format: a JSON object with ``"format": "deixis.model"``, ``"version": 1``, ``"kind"`` (which
class reads it) and plain values (degrees at the edge). :func:`load_model` reads a file or a preset
name; :func:`register_kind` lets each model class announce its kind.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError, InputError
from deixis.skeleton.pose import Pose

__all__ = [
    "FORMAT",
    "METRICS",
    "PointingModel",
    "chi_threshold",
    "load_model",
    "read_model_file",
    "register_kind",
    "write_json_atomic",
]

FORMAT = "deixis.model"
#: ``mahalanobis``: covariance diag(sigma^2) (or full), unitless. ``paper``: the paper's literal
#: S = diag(sigma) with angles and sigmas in degrees (D then has units of sqrt(degrees)).
METRICS = ("mahalanobis", "paper")


@runtime_checkable
class PointingModel(Protocol):
    """The interface the resolver uses."""

    @property
    def rays(self) -> tuple[str, ...]:
        """The rays (``elbow-hand``...) this model reads from a pose."""
        ...

    def distances(
        self, pose: Pose, points: ArrayLike, *, arm: str = "right", correction: bool = True
    ) -> NDArray[np.float64]:
        """Distances ``D`` of shape ``(n_points,)``; ``inf`` for points behind the hand."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (see module docstring)."""
        ...


def chi_threshold(dof: int, d_thresh: float = 2.0) -> float:
    """The distance threshold in ``dof`` dimensions with the coverage ``d_thresh`` has in two.

    ``D <= 2`` holds ``1 - exp(-2) = 86.5%`` of a 2-D Gaussian; this returns the ``D`` that holds the
    same share of a ``dof``-dimensional one (chi-square quantile).
    """
    from scipy.stats import chi2

    if dof == 2:
        return float(d_thresh)
    coverage = float(chi2.cdf(d_thresh**2, 2))
    return float(np.sqrt(chi2.ppf(coverage, dof)))


_KINDS: dict[str, Callable[[dict[str, Any]], PointingModel]] = {}


def register_kind(kind: str, reader: Callable[[dict[str, Any]], PointingModel]) -> None:
    """Register ``reader(data) -> model`` for files whose ``"kind"`` is ``kind``."""
    _KINDS[kind] = reader


def write_json_atomic(path: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file and a rename (never half-written)."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2)
            fh.write("\n")
        Path(tmp).chmod(0o644)
        Path(tmp).replace(target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_model_file(path: str | os.PathLike[str]) -> PointingModel:
    """Read a model JSON file written by any model's ``save``."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataFormatError(f"{p}: no such model file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataFormatError(f"{p}: not a readable JSON model file ({err})") from err
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise DataFormatError(f'{p}: not a deixis model file (expected "format": "{FORMAT}")')
    kind = data.get("kind")
    if kind not in _KINDS:
        _load_builtin_kinds()
    if kind not in _KINDS:
        raise DataFormatError(f"{p}: unknown model kind {kind!r}; known: {', '.join(sorted(_KINDS))}")
    try:
        return _KINDS[kind](data)
    except (KeyError, TypeError, ValueError) as err:
        raise DataFormatError(f"{p}: malformed {kind} model ({err})") from err


def _load_builtin_kinds() -> None:
    # Importing the modules registers their kinds.
    import importlib

    for module in (
        "deixis.model.angular",
        "deixis.model.fused",
        "deixis.model.directional",
        "deixis.model.adaptive",
    ):
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as err:
            if err.name != module:
                raise


def load_model(spec: str | os.PathLike[str], *, metric: str | None = None) -> PointingModel:
    """A model from a preset name (``NI-Elbow-Hand/T2``) or a JSON file path.

    ``metric`` overrides the metric of single-ray angular models (``mahalanobis`` or ``paper``).
    """
    from deixis.model.angular import AngularErrorModel
    from deixis.model.presets import preset_row

    text = str(spec)
    try:
        preset_row(text)
        is_preset = True
    except InputError:
        is_preset = False
    if is_preset:
        model: PointingModel = AngularErrorModel.from_preset(text)
    elif Path(text).suffix.lower() == ".json" or Path(text).exists():
        model = read_model_file(text)
    else:
        raise InputError(
            f"unknown model {text!r}: expected a model JSON file or a preset such as 'NI-Elbow-Hand' or "
            f"'NI-Head-Hand/T2' (see `deixis presets`)"
        )
    if metric is not None:
        if not isinstance(model, AngularErrorModel):
            raise InputError(f"metric {metric!r} applies to single-ray angular models only")
        model = model.with_metric(metric)
    return model
