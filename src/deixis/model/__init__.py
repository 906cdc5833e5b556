"""Pointing error models (paper Secs. 5 and 7): the paper's per-ray model, presets, files."""

from deixis.model.angular import AngularErrorModel, mahalanobis
from deixis.model.base import PointingModel, load_model, read_model_file, register_kind
from deixis.model.presets import preset_names

__all__ = [
    "AngularErrorModel",
    "PointingModel",
    "load_model",
    "mahalanobis",
    "preset_names",
    "read_model_file",
    "register_kind",
]
