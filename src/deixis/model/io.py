"""Model files and names: read a model JSON file, or a preset of the paper's Tables 1-2.

The kinds a file may name are a fixed table (:data:`KINDS`), as rosbags keeps its storage plugins:
plain data, read here, and nothing registers itself at import time. A file is read through
:func:`deixis.parsing.read_json` (size, encoding, nesting depth and number range checked) and then by
its class's ``from_dict``, which checks every field; every malformed file ends in one
:class:`~deixis.errors.DataFormatError` that starts with the file's path. The format:
:mod:`deixis.model.base`.
"""

from __future__ import annotations

import os
from pathlib import Path

from deixis.errors import DataFormatError, InputError
from deixis.model.adaptive import AdaptiveErrorModel
from deixis.model.angular import AngularErrorModel
from deixis.model.base import FORMAT, VERSION, ErrorModel
from deixis.model.directional import DirectionalErrorModel
from deixis.model.fused import FusedErrorModel
from deixis.model.presets import preset_row
from deixis.parsing import read_json

__all__ = ["KINDS", "load_model", "read_model_file"]

#: Model classes by the ``"kind"`` their files carry.
KINDS: dict[str, type[ErrorModel]] = {
    "angular": AngularErrorModel,
    "directional": DirectionalErrorModel,
    "fused": FusedErrorModel,
    "adaptive": AdaptiveErrorModel,
}


def read_model_file(path: str | os.PathLike[str]) -> ErrorModel:
    """Read a model JSON file written by any model's ``save``."""
    source = str(path)
    data = read_json(path, what="model file")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise DataFormatError(f'{source}: not a deixis model file (expected "format": "{FORMAT}")')
    version = data.get("version", VERSION)
    if version != VERSION or isinstance(version, bool):
        raise DataFormatError(
            f"{source}: model file version {version!r}; this deixis reads version {VERSION}"
        )
    kind = data.get("kind")
    cls = KINDS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise DataFormatError(f"{source}: unknown model kind {kind!r}; known: {', '.join(KINDS)}")
    return cls.from_dict(data, source=source)


def load_model(spec: str | os.PathLike[str], *, metric: str | None = None) -> ErrorModel:
    """A model from a preset name (``NI-Elbow-Hand/T2``) or a JSON file path.

    ``metric`` overrides the metric of single-ray angular models (``mahalanobis`` or ``paper``).
    """
    text = str(spec)
    try:
        preset_row(text)
        is_preset = True
    except InputError:
        is_preset = False
    if is_preset:
        model: ErrorModel = AngularErrorModel.from_preset(text)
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
