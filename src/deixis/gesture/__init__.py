"""Pointing gesture recognition (paper Sec. 3.2) over skeleton streams, and resolving whole recordings.

:class:`GestureRecognizer` finds pointing holds in a recorded :class:`~deixis.skeleton.SkeletonStream`
(always on, or the paper's request window), :class:`OnlineRecognizer` does the same frame by frame,
and :func:`resolve_recording` resolves every detected gesture against candidate targets.
:func:`pointing_evidence` says which arm of a single pose, if any, is in a pointing posture (and why
not), by the same per-frame conditions.
"""

from deixis.gesture.conditions import ArmEvidence, PoseEvidence, pointing_evidence
from deixis.gesture.pipeline import GestureResolution, detect_recording, resolve_gesture, resolve_recording
from deixis.gesture.recognizer import (
    FUSIONS,
    GestureConfig,
    GestureRecognizer,
    OnlineRecognizer,
    PointingGesture,
    run_online,
)

__all__ = [
    "FUSIONS",
    "ArmEvidence",
    "GestureConfig",
    "GestureRecognizer",
    "GestureResolution",
    "OnlineRecognizer",
    "PointingGesture",
    "PoseEvidence",
    "detect_recording",
    "pointing_evidence",
    "resolve_gesture",
    "resolve_recording",
    "run_online",
]
