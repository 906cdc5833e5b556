"""A whole recording in, one resolved target per pointing gesture out (paper Secs. 3 and 5 together).

:func:`resolve_recording` runs the recogniser over a :class:`~deixis.skeleton.stream.SkeletonStream`
and resolves each gesture's fused pose (by default the joint-wise median over the first
``fuse_time`` of the hold, see :mod:`deixis.gesture.recognizer`) with the error model against the
candidates, with the gesture's own arm. This is what ``deixis resolve --skeleton REC`` prints.

Each resolution says whether it is ``final`` (the whole hold, what the recording finally shows) or
the gesture *as it fired* (``final`` False: the pose fused up to the moment the hold reached
``hold_time``, which is when a live robot answers; see :class:`~deixis.gesture.OnlineRecognizer`).
By default only the final ones are returned; ``fired=True`` adds each gesture's at-fire resolution
just before its final one, so a recording can be replayed as a robot would have answered it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from deixis.errors import GeometryError, InputError
from deixis.geometry.rays import Ray
from deixis.gesture.recognizer import GestureConfig, GestureRecognizer, PointingGesture
from deixis.model.base import PointingModel
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import CandidateScore, Resolution, ResolverConfig, resolve
from deixis.skeleton.stream import SkeletonStream

_DEFAULT_CONFIG = ResolverConfig()

__all__ = ["GestureResolution", "detect_recording", "resolve_gesture", "resolve_recording"]


@dataclass(frozen=True)
class GestureResolution:
    """One detected gesture and what it points at.

    ``note`` says why a gesture could not be scored (e.g. the model's ray needs a joint the tracker
    lost during the hold); its decision is then ``none``. :attr:`final` is the gesture's: False for
    the resolution made when the gesture fired, True for the whole hold.
    """

    gesture: PointingGesture
    resolution: Resolution
    note: str | None = None

    @property
    def person(self) -> str:
        """The gesture's person id."""
        return self.gesture.person

    @property
    def arm(self) -> str:
        """The pointing arm, ``"left"`` or ``"right"``."""
        return self.gesture.arm

    @property
    def onset(self) -> float:
        """The hold's first frame time (s)."""
        return self.gesture.onset

    @property
    def end(self) -> float:
        """The hold's last good frame time (s); the fire time while not final."""
        return self.gesture.end

    @property
    def final(self) -> bool:
        """Resolved from the whole hold (True) or from the hold as it fired (False)."""
        return self.gesture.final

    @property
    def ray(self) -> Ray | None:
        """The fused ray the model scored (``None`` when it could not be formed)."""
        return self.resolution.ray

    @property
    def decision(self) -> str:
        """The resolution's decision: ``"unique"``, ``"ambiguous"`` or ``"none"``."""
        return self.resolution.decision

    @property
    def target(self) -> str | None:
        """The unique target's id, else None."""
        return self.resolution.target

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: the gesture's keys, then the resolution's.

        Person, arm, onset, fired, end, duration, frames, final; then decision, target, candidates,
        question, probability_none, ambiguous, ray, config.
        """
        g = self.gesture.to_dict()
        out: dict[str, Any] = {
            k: g[k] for k in ("person", "arm", "onset", "fired", "end", "duration", "frames", "final")
        }
        res = self.resolution.to_dict()
        res.pop("arm", None)
        out.update(res)
        out["note"] = self.note
        return out


def _none_resolution(candidates: Candidates, config: ResolverConfig, arm: str, ray: Ray | None) -> Resolution:
    scores = tuple(
        CandidateScore(id=i, distance=float("inf"), probability=0.0, label=lab)
        for i, lab in zip(candidates.ids, candidates.labels, strict=True)
    )
    return Resolution(
        decision="none", target=None, candidates=scores, probability_none=1.0, ray=ray, arm=arm, config=config
    )


def resolve_gesture(
    gesture: PointingGesture,
    model: PointingModel,
    candidates: Candidates,
    *,
    config: ResolverConfig = _DEFAULT_CONFIG,
    ask: bool = True,
) -> GestureResolution:
    """Resolve one gesture's fused pose with its arm.

    A gesture pointing away from every candidate gives decision ``none`` (not an error): over a
    whole recording people also point at things that are not candidates.
    """
    try:
        res = resolve(model, gesture.pose, candidates, arm=gesture.arm, config=config, ask=ask)
    except GeometryError as err:
        ray: Ray | None
        try:
            ray = gesture.pose.ray(model.rays[0], gesture.arm)
        except InputError:
            ray = None
        return GestureResolution(
            gesture, _none_resolution(candidates, config, gesture.arm, ray), note=str(err)
        )
    except InputError as err:
        # The fused pose lacks a joint the model's ray needs (e.g. no head for head-hand).
        return GestureResolution(
            gesture, _none_resolution(candidates, config, gesture.arm, None), note=str(err)
        )
    return GestureResolution(gesture, res)


def resolve_recording(
    stream: SkeletonStream,
    model: PointingModel,
    candidates: Candidates,
    *,
    config: ResolverConfig = _DEFAULT_CONFIG,
    recognizer: GestureRecognizer | GestureConfig | None = None,
    ask: bool = True,
    fired: bool = False,
) -> list[GestureResolution]:
    """Detect every pointing gesture in ``stream`` and resolve each one (in onset order).

    Parameters
    ----------
    stream : SkeletonStream
        The recording; its ``up`` is the frame of the candidates too.
    model : PointingModel
        The error model (``load_model("NI-Elbow-Hand")``...).
    candidates : Candidates
        Targets or objects, in the stream's frame.
    config : ResolverConfig
        The decision rule.
    recognizer : GestureRecognizer or GestureConfig, optional
        The recogniser (default: :class:`GestureRecognizer` with its defaults).
    ask : bool
        Phrase a clarification question for ambiguous gestures.
    fired : bool
        Also resolve each gesture as it fired (``final`` False), just before its final resolution:
        what a live robot answers when the hold reaches ``hold_time``.
    """
    if recognizer is None:
        rec = GestureRecognizer()
    elif isinstance(recognizer, GestureConfig):
        rec = GestureRecognizer(recognizer)
    else:
        rec = recognizer
    gestures = rec.detect(stream, fired=fired)
    return [resolve_gesture(g, model, candidates, config=config, ask=ask) for g in gestures]


def detect_recording(
    path: str | os.PathLike[str],
    format: str | None = None,
    *,
    config: GestureConfig | None = None,
    start: float | None = None,
    **reader_options: Any,
) -> tuple[SkeletonStream, list[PointingGesture]]:
    """Read a recording (any format of :func:`deixis.skeleton.readers.read_skeleton`) and detect its gestures.

    With ``start`` (seconds, in the recording's clock) this is the paper's request: only the first
    gesture firing in ``[start, start + config.window)`` is returned. Without it, every gesture of the
    recording ("always on"). Returns the stream too (for its summary) and the (final) gestures; for
    the at-fire ones too, call ``GestureRecognizer(config).detect(stream, fired=True)``.
    """
    from deixis.skeleton.readers import read_skeleton

    stream = read_skeleton(path, format=format, **reader_options)
    rec = GestureRecognizer(config)
    if start is None:
        return stream, rec.detect(stream)
    found = rec.request(stream, start)
    return stream, [] if found is None else [found]
