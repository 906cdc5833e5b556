"""What every pointing error model offers: the resolver's protocol, and the estimator family's base.

A model turns one pose and candidate points into Mahalanobis-like distances ``D`` (0 = exactly where
the model expects the target; ``D`` around 1-2 = typical). The resolver only needs that
(:class:`PointingModel`), so the paper's single-ray model, the fused-ray model and the
direction-dependent model are interchangeable.

The estimator family (:class:`ErrorModel`), in scikit-learn's manner without depending on it
    ``__init__`` stores hyper-parameters only, each under its own name, so :meth:`~ErrorModel.get_params`,
    :meth:`~ErrorModel.set_params` and :func:`clone` need no per-model code; ``fit(joints, targets, *, up,
    arm, subjects=None, target_ids=None)`` is the same on every model (batched postures, see
    :mod:`deixis.model.batch`), validates, learns attributes ending in ``_`` and returns ``self``; use
    before fitting raises :class:`~deixis.errors.NotFittedError`; :meth:`~ErrorModel.required_joints` says
    what a dataset must hold; ``distances_batch`` scores many postures at once and the resolver's
    ``distances`` is its batch of one. A model that learns the person at hand (``adapts``) also has
    ``reset``, ``update`` and ``stream`` (labelled gestures, one at a time).
File format
    A JSON object with ``"format": "deixis.model"``, ``"version": 1``, ``"kind"`` (which class reads it),
    the hyper-parameters under their names and the learned values (degrees at the edge where said).
    :func:`deixis.model.io.read_model_file` picks the class from a fixed table of kinds; each class's
    ``from_dict`` checks every field (:mod:`deixis.model.fields`), so a malformed file is one
    :class:`~deixis.errors.DataFormatError` naming the file and the field.
"""

from __future__ import annotations

import copy
import inspect
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, Self, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import InputError, NotFittedError
from deixis.geometry.rays import as_points
from deixis.model.batch import JointArrays, joints_of_pose, ray_joints
from deixis.outputs import write_json
from deixis.skeleton.joints import Joint
from deixis.skeleton.pose import Pose

__all__ = [
    "FORMAT",
    "VERSION",
    "ErrorModel",
    "PointingModel",
    "Stream",
    "clone",
]

FORMAT = "deixis.model"
VERSION = 1


@runtime_checkable
class PointingModel(Protocol):
    """The interface the resolver (and the ROS node, the gesture and RGB-D pipelines) uses."""

    @property
    def rays(self) -> tuple[str, ...]:
        """The rays (``elbow-hand``...) this model reads from a pose."""
        ...

    @property
    def dof(self) -> int:
        """Dimensions of the residual: the chi-square degrees of freedom of ``D^2`` (2 per ray)."""
        ...

    def distances(
        self, pose: Pose, points: ArrayLike, *, arm: str = "right", correction: bool = True
    ) -> NDArray[np.float64]:
        """Distances ``D`` of shape ``(n_points,)``; ``inf`` for points behind the hand."""
        ...

    def update(self, pose: Pose, target: ArrayLike, *, arm: str = "right") -> bool:
        """Learn from one labelled gesture (``pose`` pointed at ``target`` ``(3,)``).

        Returns False when the model does not learn, or the gesture cannot teach it (a failed gesture).
        """
        ...

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (see module docstring)."""
        ...


class Stream(Protocol):
    """Scores the postures of one person in order and learns from labels between them (``stream``)."""

    def distances(self, row: int) -> NDArray[np.float64]:
        """Distances ``(n_candidates,)`` of posture ``row`` with what was learned so far."""
        ...

    def update(self, row: int, target: int) -> bool:
        """Learn that posture ``row`` pointed at candidate ``target``; False if it teaches nothing."""
        ...


class _Fixed:
    """The stream of a model that does not learn: every row's distances, computed at once."""

    def __init__(self, distances: NDArray[np.float64]) -> None:
        self._d = distances

    def distances(self, row: int) -> NDArray[np.float64]:
        out: NDArray[np.float64] = self._d[row]
        return out

    def update(self, row: int, target: int) -> bool:
        return False


class ErrorModel:
    """Base of the estimator family (module docstring).

    Subclasses define ``kind``, ``rays``, ``fit``, ``distances_batch``, ``to_dict`` and ``from_dict``.
    """

    #: The ``"kind"`` of this class's files.
    kind: ClassVar[str] = ""

    if TYPE_CHECKING:

        @property
        def rays(self) -> tuple[str, ...]:
            """The rays this model reads (a hyper-parameter of multi-ray models)."""
            ...

    # -- hyper-parameters -----------------------------------------------------------------------------
    @classmethod
    def param_names(cls) -> tuple[str, ...]:
        """The names of the ``__init__`` arguments, which are also the attributes holding them."""
        sig = inspect.signature(cls.__init__)
        names = []
        for name, p in sig.parameters.items():
            if name == "self":
                continue
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                raise TypeError(f"{cls.__name__}.__init__ must name its parameters, not take *{name}")
            names.append(name)
        return tuple(names)

    def get_params(self) -> dict[str, Any]:
        """The hyper-parameters, by name (what :func:`clone` passes to ``__init__``)."""
        return {name: getattr(self, name) for name in self.param_names()}

    def set_params(self, **params: Any) -> Self:
        """Set hyper-parameters by name (checked when the model is next fitted); returns ``self``."""
        known = self.param_names()
        for name, value in params.items():
            if name not in known:
                raise InputError(
                    f"{type(self).__name__} has no parameter {name!r}; its parameters: {', '.join(known)}"
                )
            setattr(self, name, value)
        return self

    # -- fitted state ---------------------------------------------------------------------------------
    @property
    def is_fitted(self) -> bool:
        """Whether learned attributes (names ending in ``_``) are set."""
        return any(k.endswith("_") and not k.startswith("_") for k in vars(self))

    def _check_fitted(self) -> None:
        if not self.is_fitted:
            raise NotFittedError(
                f"this {type(self).__name__} is not fitted yet: call fit(...) first{self._not_fitted_hint}"
            )

    _not_fitted_hint: ClassVar[str] = ""

    # -- what it reads --------------------------------------------------------------------------------
    @property
    def dof(self) -> int:
        """Dimensions of the residual (the chi-square degrees of freedom of ``D^2``): 2 per ray."""
        return 2 * len(self.rays)

    def required_joints(self, arm: str = "right") -> frozenset[Joint]:
        """The joints a posture must have for this model, pointing with ``arm``.

        Its rays' ends, and what else it reads, such as the shoulders of a body frame.
        """
        return ray_joints(self.rays, arm)

    # -- learning and scoring -------------------------------------------------------------------------
    def fit(
        self,
        joints: JointArrays,
        targets: ArrayLike,
        *,
        up: ArrayLike = (0.0, 0.0, 1.0),
        arm: str = "right",
        subjects: ArrayLike | None = None,
        target_ids: ArrayLike | None = None,
    ) -> Self:
        """Learn from postures ``joints`` (joint -> ``(n, 3)``) pointing at ``targets`` ``(n, 3)``.

        ``subjects`` (n,) names each row's person (models that learn how people differ need it);
        ``target_ids`` (n,) names each row's target (models with per-target statistics need it).
        """
        raise NotImplementedError

    def distances_batch(
        self,
        joints: JointArrays,
        points: ArrayLike,
        *,
        up: ArrayLike | None = None,
        arm: str = "right",
        correction: bool = True,
        target_ids: Sequence[str] | None = None,
    ) -> NDArray[np.float64]:
        """Distances ``(n, m)`` of ``points`` ``(n, m, 3)`` or ``(m, 3)``; ``inf`` behind a hand.

        ``up`` defaults to the one of the training data; ``target_ids`` (m,) names the candidates, for
        models with per-target statistics.
        """
        raise NotImplementedError

    def distances(
        self, pose: Pose, points: ArrayLike, *, arm: str = "right", correction: bool = True
    ) -> NDArray[np.float64]:
        """``D`` for every point ``(n_points, 3)`` (the resolver's interface): a batch of one."""
        pts = as_points(points).reshape(-1, 3)
        out: NDArray[np.float64] = self.distances_batch(
            joints_of_pose(pose), pts, up=pose.up, arm=arm, correction=correction
        )[0]
        return out

    @property
    def adapts(self) -> bool:
        """Whether the model learns the person at hand from labelled gestures (``update``)."""
        return False

    def reset(self) -> Self:
        """Forget the person at hand (nothing, for a model that does not adapt)."""
        return self

    def update(self, pose: Pose, target: ArrayLike, *, arm: str = "right") -> bool:
        """Learn from one labelled gesture; a model that does not adapt learns nothing (False)."""
        return False

    def stream(
        self,
        joints: JointArrays,
        points: ArrayLike,
        *,
        up: ArrayLike | None = None,
        arm: str = "right",
        target_ids: Sequence[str] | None = None,
    ) -> Stream:
        """A :class:`Stream` over the postures ``joints`` of one person and candidates ``points``."""
        return _Fixed(self.distances_batch(joints, points, up=up, arm=arm, target_ids=target_ids))

    # -- persistence ----------------------------------------------------------------------------------
    def _header(self) -> dict[str, Any]:
        return {"format": FORMAT, "version": VERSION, "kind": self.kind}

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: header, hyper-parameters, learned values (see module docstring)."""
        raise NotImplementedError

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, source: str = "model") -> Self:
        """Inverse of :meth:`to_dict`; ``source`` (the file) names the input in every error."""
        raise NotImplementedError

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model as JSON, atomically; returns the path."""
        return write_json(path, self.to_dict())

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({params})"


M = TypeVar("M", bound=ErrorModel)


def clone(model: M) -> M:
    """A new, unfitted model with the hyper-parameters of ``model`` (copied, so none is shared)."""
    params = {k: copy.deepcopy(v) for k, v in model.get_params().items()}
    return type(model)(**params)
