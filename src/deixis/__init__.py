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

``import deixis`` loads only numpy and the core; heavy dependencies load where they are used.
"""

from deixis.errors import DeixisError, InputError, NotFittedError
from deixis.geometry import Plane, Ray, RaySpec, hand_frames
from deixis.gesture.recognizer import GestureConfig, GestureRecognizer, OnlineRecognizer
from deixis.model import AngularErrorModel, PointingModel, load_model
from deixis.resolve import Candidates, Resolution, ResolverConfig, resolve
from deixis.skeleton import Joint, Pose
from deixis.skeleton.readers import read_skeleton, write_skeleton
from deixis.skeleton.stream import SkeletonStream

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
