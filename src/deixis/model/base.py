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
    ``from_dict`` checks every field through :class:`ModelFields`, so a malformed file is one
    :class:`~deixis.errors.DataFormatError` naming the file and the field.
"""

from __future__ import annotations

import copy
import inspect
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, Self, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deixis.errors import DataFormatError, InputError, NotFittedError
from deixis.geometry.rays import as_points
from deixis.model.batch import JointArrays, joints_of_pose, ray_joints
from deixis.outputs import write_json
from deixis.skeleton.joints import Joint
from deixis.skeleton.pose import Pose

__all__ = [
    "FORMAT",
    "VERSION",
    "ErrorModel",
    "ModelFields",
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
        """Learn from one labelled gesture (``pose`` pointed at ``target`` ``(3,)``); False when the
        model does not learn, or the gesture cannot teach it (a failed gesture)."""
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
    """Base of the estimator family (module docstring). Subclasses define ``kind``, ``rays``, ``fit``,
    ``distances_batch``, ``to_dict`` and ``from_dict``."""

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
        """The joints a posture must have for this model, pointing with ``arm`` (its rays' ends, and
        what else it reads, such as the shoulders of a body frame)."""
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


# -- reading files ----------------------------------------------------------------------------------------
_MISSING: Any = object()


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:59] + "…"


class ModelFields:
    """Typed reads of a model file's fields: every failure is one :class:`DataFormatError` that starts
    with ``source`` (the file) and names the field (``per_target.T1.std_deg``)."""

    def __init__(self, data: Any, source: str, *, prefix: str = "") -> None:
        if not isinstance(data, Mapping):
            where = f"field {prefix.rstrip('.')!r}: " if prefix else ""
            raise DataFormatError(f"{source}: {where}expected a JSON object, got {type(data).__name__}")
        self.data = data
        self.source = source
        self.prefix = prefix

    def error(
        self, key: str, expected: str, value: Any = _MISSING, *, got: str | None = None
    ) -> DataFormatError:
        """The error for field ``key``: what was expected, and what arrived (``value``, or ``got``)."""
        if got is None:
            got = "it is missing" if value is _MISSING else f"got {_shown(value)}"
        return DataFormatError(f"{self.source}: field {self.prefix + key!r}: expected {expected}, {got}")

    def get(self, key: str, default: Any = _MISSING, *, expected: str = "a value") -> Any:
        if key in self.data:
            return self.data[key]
        if default is _MISSING:
            raise self.error(key, expected)
        return default

    def check_units(self, units: str) -> None:
        """Refuse a file whose ``"units"`` says its numbers are in other units than ``units``."""
        value = self.data.get("units", units)
        if value != units:
            raise self.error("units", repr(units), value)

    def text(self, key: str, default: Any = _MISSING) -> str:
        value = self.get(key, default, expected="text")
        if not isinstance(value, str):
            raise self.error(key, "text", value)
        return value

    def flag(self, key: str, default: Any = _MISSING) -> bool:
        value = self.get(key, default, expected="true or false")
        if not isinstance(value, bool):
            raise self.error(key, "true or false", value)
        return value

    def integer(self, key: str, default: Any = _MISSING, *, lo: int = 0, hi: int = 2**53) -> int:
        expected = f"an integer in {lo}..{hi}"
        value = self.get(key, default, expected=expected)
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise self.error(key, expected, value)
        return value

    def number(
        self,
        key: str,
        default: Any = _MISSING,
        *,
        lo: float = -math.inf,
        hi: float = math.inf,
        lo_open: bool = False,
        optional: bool = False,
    ) -> float:
        """A finite number in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``)."""
        bracket = "(" if lo_open else "["
        expected = f"a finite number in {bracket}{lo:g}, {hi:g}]" + (" or null" if optional else "")
        value = self.get(key, default, expected=expected)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, expected, value)
        x = float(value)
        if not math.isfinite(x) or x > hi or x < lo or (lo_open and x == lo):
            raise self.error(key, expected, value)
        return x

    def optional_number(self, key: str, default: Any = _MISSING, **bounds: Any) -> float | None:
        """:meth:`number`, or None for a ``null`` (or a missing field whose default is None)."""
        value = self.get(key, default, expected="a number or null")
        if value is None:
            return None
        return self.number(key, value, optional=True, **bounds)

    def array(
        self,
        key: str,
        shape: tuple[int, ...],
        default: Any = _MISSING,
        *,
        bound: float = 1e6,
        positive: bool = False,
    ) -> NDArray[np.float64]:
        """Finite numbers of ``shape`` with magnitudes up to ``bound`` (and above 0 with ``positive``)."""
        dims = " x ".join(str(s) for s in shape)
        expected = f"{dims} finite {'positive ' if positive else ''}numbers of magnitude <= {bound:g}"
        value = self.get(key, default, expected=expected)
        if not _numbers_only(value):
            raise self.error(key, expected, value)
        try:
            out = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise self.error(key, expected, value) from None
        if out.shape != shape:
            raise self.error(key, expected, value, got=f"got shape {out.shape}" if out.ndim else None)
        if not np.all(np.isfinite(out)) or np.any(np.abs(out) > bound) or (positive and np.any(out <= 0)):
            raise self.error(key, expected, value)
        return out

    def covariance(
        self, key: str, size: int, default: Any = _MISSING, *, bound: float = 1e6, tolerance: float = 0.0
    ) -> NDArray[np.float64]:
        """A symmetric ``size x size`` matrix whose eigenvalues are positive (above ``-tolerance``
        times the largest, for the state of a filter that may have become nearly singular)."""
        out = self.array(key, (size, size), default, bound=bound)
        expected = f"a symmetric positive definite {size} x {size} matrix"
        if not np.allclose(out, out.T, rtol=1e-9, atol=1e-15):
            raise self.error(key, expected, got="got a matrix that is not symmetric")
        eig = np.linalg.eigvalsh(0.5 * (out + out.T))
        floor = -tolerance * max(float(np.max(np.abs(eig))), 1e-300) if tolerance else 0.0
        if (tolerance and np.min(eig) < floor) or (not tolerance and np.min(eig) <= 0):
            raise self.error(key, expected, got=f"got a matrix with eigenvalue {float(np.min(eig)):.3g}")
        return out

    def direction(self, key: str, default: Any = _MISSING) -> NDArray[np.float64]:
        """A unit 3-vector (given as any non-zero finite vector)."""
        v = self.array(key, (3,), default)
        norm = float(np.linalg.norm(v))
        if not norm > 1e-12:
            raise self.error(key, "a non-zero 3-vector", self.data.get(key))
        out: NDArray[np.float64] = v / norm
        return out

    def rays(self, key: str) -> list[str]:
        value = self.get(key, expected="a list of ray names")
        if not isinstance(value, list) or not value or not all(isinstance(r, str) for r in value):
            raise self.error(key, "a non-empty list of ray names", value)
        return list(value)

    def strings(self, key: str, default: Any = _MISSING) -> list[str]:
        value = self.get(key, default, expected="a list of text")
        if not isinstance(value, list) or not all(isinstance(r, str) for r in value):
            raise self.error(key, "a list of text", value)
        return list(value)

    def child(self, key: str, default: Any = _MISSING) -> ModelFields:
        """The fields of the object ``key`` (``{}`` when missing and ``default`` is ``{}``)."""
        value = self.get(key, default, expected="a JSON object")
        return ModelFields(value, self.source, prefix=f"{self.prefix}{key}.")

    def names(self) -> list[str]:
        return [str(k) for k in self.data]

    def params(self, check: Any) -> None:
        """Run a model's ``_check_params`` on the parameters read, naming the file in its error."""
        try:
            check()
        except InputError as err:
            raise DataFormatError(f"{self.source}: {err}") from None


def _numbers_only(value: Any) -> bool:
    """Whether ``value`` is a number or (nested) lists of numbers, booleans and text excluded."""
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, list):
            stack.extend(item)
        elif isinstance(item, bool) or not isinstance(item, int | float):
            return False
    return True
