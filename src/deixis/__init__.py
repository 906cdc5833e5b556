"""deixis: which object a person is pointing at, and when we can't tell.

An implementation of Cosgun, Trevor and Christensen, "Did you Mean this Object?: Detecting Ambiguity in
Pointing Gesture Targets" (2015), on today's sensors. The package's rooms follow the paper:

- :mod:`deixis.geometry` — rays, hand frames and (theta, psi) angles (Sec. 4);
- :mod:`deixis.model` — the angular error model and the paper's Tables 1-2 (Secs. 5, 7);
- :mod:`deixis.resolve` — distances, none/unique/ambiguous, probabilities, questions (Sec. 5);
- :mod:`deixis.skeleton`, :mod:`deixis.gesture` — skeleton input and gesture recognition (Sec. 3);
- :mod:`deixis.perception` — depth to clouds, planes, objects, ground truth (Secs. 6.1, 8.1);
- :mod:`deixis.data`, :mod:`deixis.analysis` — datasets, error analysis, evaluation (Secs. 6-8);
- :mod:`deixis.sim` — synthetic people and scenes.

``import deixis`` loads only its errors; the names below load when first used, heavy dependencies where
they are used.
"""

from __future__ import annotations

import sys
import types
from importlib import import_module
from typing import TYPE_CHECKING, Any

from deixis.errors import DeixisError, InputError, NotFittedError

if TYPE_CHECKING:
    from deixis.geometry import Plane, Ray, RaySpec, hand_frames
    from deixis.gesture.recognizer import GestureConfig, GestureRecognizer, OnlineRecognizer
    from deixis.model import AngularErrorModel, PointingModel, load_model
    from deixis.resolve import Candidates, Resolution, ResolverConfig, resolve
    from deixis.skeleton import Joint, Pose
    from deixis.skeleton.readers import read_skeleton, write_skeleton
    from deixis.skeleton.stream import SkeletonStream

#: Where each name of the public API lives. They are imported when first used (PEP 562), so that a
#: command that needs none of them (``deixis segment``, ``deixis --version``) does not load the gesture
#: recognizer, the models and the resolver first: some 60 ms of every start.
_LAZY = {
    "Plane": "deixis.geometry",
    "Ray": "deixis.geometry",
    "RaySpec": "deixis.geometry",
    "hand_frames": "deixis.geometry",
    "GestureConfig": "deixis.gesture.recognizer",
    "GestureRecognizer": "deixis.gesture.recognizer",
    "OnlineRecognizer": "deixis.gesture.recognizer",
    "AngularErrorModel": "deixis.model",
    "PointingModel": "deixis.model",
    "load_model": "deixis.model",
    "Candidates": "deixis.resolve",
    "Resolution": "deixis.resolve",
    "ResolverConfig": "deixis.resolve",
    "resolve": "deixis.resolve",
    "Joint": "deixis.skeleton",
    "Pose": "deixis.skeleton",
    "read_skeleton": "deixis.skeleton.readers",
    "write_skeleton": "deixis.skeleton.readers",
    "SkeletonStream": "deixis.skeleton.stream",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'deixis' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


class _Package(types.ModuleType):
    """The package's module type, for one name: ``deixis.resolve`` is the function, not the subpackage.

    Importing a subpackage binds it on its parent (``deixis.resolve = <module>``) once it has run. The
    eager import of the function used to run after that and rebind the name; imported lazily, the
    function is given by this property, and the import system's binding of the subpackage is let go
    (the subpackage itself is in ``sys.modules``, where every ``from deixis.resolve import ...`` finds it).
    """

    @property
    def resolve(self) -> Any:
        from deixis.resolve.decide import resolve

        return resolve

    @resolve.setter
    def resolve(self, value: Any) -> None:
        if not (isinstance(value, types.ModuleType) and value.__name__ == "deixis.resolve"):
            raise AttributeError("deixis.resolve is the resolve function; it cannot be reassigned")


sys.modules[__name__].__class__ = _Package


#: The package version: the one place it is written (pyproject.toml reads it from here).
__version__ = "0.2.0.dev0"

__all__ = [
    "AngularErrorModel",
    "Candidates",
    "DeixisError",
    "GestureConfig",
    "GestureRecognizer",
    "InputError",
    "Joint",
    "NotFittedError",
    "OnlineRecognizer",
    "Plane",
    "PointingModel",
    "Pose",
    "Ray",
    "RaySpec",
    "Resolution",
    "ResolverConfig",
    "SkeletonStream",
    "__version__",
    "hand_frames",
    "load_model",
    "read_skeleton",
    "resolve",
    "write_skeleton",
]
