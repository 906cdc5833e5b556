"""The one exception hierarchy of deixis.

Every error the library raises on purpose is a :class:`DeixisError`. Errors caused by bad input also
subclass :class:`ValueError`, so ``except ValueError`` keeps working for callers that do not know deixis.
Messages say what was expected and what arrived, and name the file, row, column or joint involved. The
CLI turns any :class:`DeixisError` into one line on stderr and exit code 1.
"""

from __future__ import annotations

__all__ = [
    "DataFormatError",
    "DeixisError",
    "GeometryError",
    "InputError",
    "MissingDependencyError",
    "NotFittedError",
    "OutputError",
    "WorkerError",
]


class DeixisError(Exception):
    """Base class of every error raised on purpose by deixis."""


class InputError(DeixisError, ValueError):
    """An argument has the wrong shape, type or value."""


class GeometryError(InputError):
    """Degenerate geometry: a zero-length ray, a ray parallel to a plane, every target behind the hand."""


class DataFormatError(InputError):
    """A file could not be read: missing, malformed, wrong columns, unknown joints.

    The message always starts with the file's path (and row or column where known).
    """


class NotFittedError(DeixisError, ValueError, AttributeError):
    """An estimator was used before ``fit`` (scikit-learn's convention)."""


class MissingDependencyError(DeixisError, ImportError):
    """An optional dependency is needed for this feature; the message names the extra to install."""


class OutputError(InputError):
    """An output path cannot be written: a folder where a file goes, no permission, one of the inputs.

    The message starts with the option (where known) and the path.
    """


class WorkerError(DeixisError, RuntimeError):
    """A helper process of deixis (the pose worker) died, stopped answering or failed unexpectedly."""
