"""Reading a model file's fields: typed, bounded, and every failure one error naming file and field.

Each model's ``from_dict`` reads its fields through :class:`ModelFields`: text, flags, integers and
numbers in a range, arrays of a shape with finite values of a bounded magnitude, symmetric positive
definite covariances, unit vectors, lists of rays. Whatever arrives (a string for a number, NaN, a
negative spread, a 3 x 3 matrix for a 2 x 2 one, a number beyond any pointing), the error is one
:class:`~deixis.errors.DataFormatError` that starts with the source (the file) and names the field,
``per_target.T1.std_deg`` for a nested one.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deixis.errors import DataFormatError, InputError

__all__ = ["ModelFields"]

_MISSING: Any = object()


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:59] + "…"


class ModelFields:
    """Typed reads of a model file's fields.

    Every failure is one :class:`DataFormatError` that starts with ``source`` (the file) and names the field
    (``per_target.T1.std_deg``).
    """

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
        """The raw value of field ``key``, or ``default`` when it is missing (without one: the error)."""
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
        """A text field."""
        value = self.get(key, default, expected="text")
        if not isinstance(value, str):
            raise self.error(key, "text", value)
        return value

    def flag(self, key: str, default: Any = _MISSING) -> bool:
        """A ``true``/``false`` field (not a number)."""
        value = self.get(key, default, expected="true or false")
        if not isinstance(value, bool):
            raise self.error(key, "true or false", value)
        return value

    def integer(self, key: str, default: Any = _MISSING, *, lo: int = 0, hi: int = 2**53) -> int:
        """An integer in ``[lo, hi]`` (not a boolean, not a float)."""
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
        """A symmetric ``size x size`` matrix whose eigenvalues are positive.

        Positive here means above ``-tolerance`` times the largest, for the state of a filter that may have
        become nearly singular.
        """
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
        """A non-empty list of ray names (text)."""
        value = self.get(key, expected="a list of ray names")
        if not isinstance(value, list) or not value or not all(isinstance(r, str) for r in value):
            raise self.error(key, "a non-empty list of ray names", value)
        return list(value)

    def strings(self, key: str, default: Any = _MISSING) -> list[str]:
        """A list of text."""
        value = self.get(key, default, expected="a list of text")
        if not isinstance(value, list) or not all(isinstance(r, str) for r in value):
            raise self.error(key, "a list of text", value)
        return list(value)

    def child(self, key: str, default: Any = _MISSING) -> ModelFields:
        """The fields of the object ``key`` (``{}`` when missing and ``default`` is ``{}``)."""
        value = self.get(key, default, expected="a JSON object")
        return ModelFields(value, self.source, prefix=f"{self.prefix}{key}.")

    def names(self) -> list[str]:
        """The field names, as text."""
        return [str(k) for k in self.data]

    def params(self, check: Callable[[], None]) -> None:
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
