"""Pointing error models (paper Secs. 5 and 7): the paper's per-ray model and beyond, presets, files.

One estimator family (:class:`ErrorModel`): the paper's :class:`AngularErrorModel`, the
direction-dependent :class:`DirectionalErrorModel`, the fused-ray :class:`FusedErrorModel` and the
per-person :class:`AdaptiveErrorModel`, all fitted with the same ``fit(joints, targets, *, up, arm,
subjects=None)`` and copied with :func:`clone`; files through :func:`load_model` / ``save``.
"""

from deixis.model.adaptive import AdaptiveErrorModel
from deixis.model.angular import AngularErrorModel
from deixis.model.base import ErrorModel, PointingModel, clone
from deixis.model.directional import DirectionalErrorModel
from deixis.model.fused import FusedErrorModel
from deixis.model.io import KINDS, load_model, read_model_file
from deixis.model.metric import METRICS, chi_threshold, mahalanobis
from deixis.model.presets import preset_names

__all__ = [
    "KINDS",
    "METRICS",
    "AdaptiveErrorModel",
    "AngularErrorModel",
    "DirectionalErrorModel",
    "ErrorModel",
    "FusedErrorModel",
    "PointingModel",
    "chi_threshold",
    "clone",
    "load_model",
    "mahalanobis",
    "preset_names",
    "read_model_file",
]
