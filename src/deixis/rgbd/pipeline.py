"""The RGB-D pipeline: one frame in, the pointed-at object (or a question) out.

Per frame:

1. MediaPipe pose on the colour image (:mod:`deixis.pose.mediapipe`), with the person's segmentation
   mask; its landmarks are lifted to 3D with the depth read on the person's mask only
   (:mod:`deixis.pose.lift`) and the joints the rays need (hand, head) are derived
   (:mod:`deixis.pose.derived`).
2. The depth is segmented into a supporting plane and the objects on it
   (:class:`deixis.perception.segment.SceneSegmenter`, plane tracked between frames); segments lying
   mostly on the person's mask (dilated) are dropped, so a hand or a knee is never a candidate. The
   segmentation does not need the pose: with ``threads=True`` (the default) MediaPipe runs in a worker
   process (:class:`deixis.pose.worker.PoseWorker`) while this process segments the depth, and the
   person's mask is applied after. :meth:`RGBDPipeline.submit` hands a frame to the worker ahead of
   its :meth:`~RGBDPipeline.process`, so the worker starts on the next frame while this one is still
   being resolved (:meth:`~RGBDPipeline.run` and :func:`deixis.rgbd.run.run_pipeline` do). (Cutting the
   person out of the depth *before* segmenting was tried: it leaves fragments of the furniture behind
   the person, e.g. a sofa's front between the legs, that look like objects.)
3. The plane's normal gives "up" (the camera's tilt is unknown otherwise), so the hand frame is
   gravity-aligned even from a tilted camera.
4. The online gesture recogniser (paper Sec. 3.2) gets the pose
   (:meth:`~deixis.gesture.OnlineRecognizer.update_frame_events`). Each gesture is resolved against
   the objects of the current frame (paper Sec. 5) twice: when it *fires* (its hold reached
   ``hold_time``: the answer, ``final`` False, at that very frame) and when it is *final* (the hold
   has ended: the update, fused over the whole hold, ``final`` True). Both are in
   :attr:`FrameResult.gestures` of the frame they happen at; :attr:`FrameResult.held` keeps the
   answer of each hold still in progress. With ``every_frame=True`` each frame's pose is also judged
   on its own: :func:`deixis.gesture.pointing_evidence` says whether an arm is in a pointing posture
   (a pose at rest gives decision ``none`` with the reasons) and that arm is resolved.

Everything is in the camera's optical frame (x right, y down, z forward).

:meth:`RGBDPipeline.process` is :meth:`~RGBDPipeline.perceive` (steps 1-3: the person, the objects
and up, a :class:`Perception`) followed by :meth:`~RGBDPipeline.decide` (step 4).
:func:`deixis.rgbd.run.run_pipeline` is the whole of ``deixis run`` around this pipeline; the ROS 2
node (:mod:`deixis.ros.camera`) runs :meth:`~RGBDPipeline.perceive` on the camera's frames and hands
the person and the objects to its session, whose recogniser and resolution are the same functions
as step 4's. Without a pose model (``pose_model=None``) only the objects are found (no person is
masked out): what the node does when the skeletons come from TF.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deixis.errors import DeixisError, GeometryError, InputError
from deixis.gesture.conditions import PoseEvidence, pointing_evidence
from deixis.gesture.pipeline import GestureResolution, resolve_gesture
from deixis.gesture.recognizer import GestureConfig, OnlineRecognizer, PointingGesture
from deixis.model.base import PointingModel
from deixis.perception.intrinsics import Intrinsics
from deixis.perception.objects import Scene
from deixis.perception.segment import SceneSegmenter, SegmentConfig
from deixis.pose.derived import derive_joints
from deixis.pose.lift import lift_landmarks
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import CandidateScore, Resolution, ResolverConfig, resolve
from deixis.rgbd.sources import RGBDFrame
from deixis.skeleton.joints import Joint
from deixis.skeleton.pose import Pose
from deixis.skeleton.trackers import get_tracker

__all__ = ["STAGES", "FrameResult", "Perception", "RGBDPipeline"]

PERSON = "0"

#: The stages :attr:`FrameResult.timings` times (seconds): ``pose`` (MediaPipe, timed where it runs:
#: in the worker process with ``threads``, and the depth lift), ``scene`` (segmentation, while the
#: worker runs MediaPipe, plus the person mask and object ids), ``resolve`` (the recogniser and every
#: resolution) and ``total`` (the frame's wall time in :meth:`RGBDPipeline.process`, waiting for the
#: worker included). :func:`deixis.rgbd.run.run_pipeline` adds ``read`` and ``annotate``.
STAGES = ("pose", "scene", "resolve", "total")


@dataclass(frozen=True)
class FrameResult:
    """What one frame produced.

    Attributes
    ----------
    time, name : float, str
        The frame's time (seconds) and name.
    scene, pose, pixels
        The objects found, the person's 3D pose (None without one) and their landmarks in pixels.
    gestures : tuple of GestureResolution
        The gestures reported at this frame, in order: those that became final (``final`` True, the
        update over the whole hold), then those that fired (``final`` False: the answer, given the
        moment the hold reached ``hold_time``).
    instant : Resolution, optional
        With ``every_frame``: this frame's pose judged on its own (``none`` when :attr:`evidence`
        says no arm is pointing).
    notes : tuple of str
        What went wrong or was skipped.
    up : ndarray of shape (3,), optional
        The supporting plane's normal, "up".
    timings : dict of str to float
        Seconds per stage (:data:`STAGES`).
    held : tuple of GestureResolution
        The answers (as fired) of the holds still in progress at this frame, including those that
        fired at it: what a display shows as "pointing now".
    evidence : PoseEvidence, optional
        With ``every_frame``: the per-frame pointing evidence of :attr:`pose`.
    end_of_stream : bool
        The closing result of a stream: no frame of its own (``name`` and ``time`` are the last
        frame's), only the gestures the end of the stream made final.
    """

    time: float
    name: str
    scene: Scene | None
    pose: Pose | None
    pixels: NDArray[np.float64] | None
    gestures: tuple[GestureResolution, ...] = ()
    instant: Resolution | None = None
    notes: tuple[str, ...] = ()
    up: NDArray[np.float64] | None = None
    timings: dict[str, float] = field(default_factory=dict)
    held: tuple[GestureResolution, ...] = ()
    evidence: PoseEvidence | None = None
    end_of_stream: bool = False

    @property
    def answers(self) -> tuple[GestureResolution, ...]:
        """The gestures that fired at this frame (``final`` False): the answers to act on."""
        return tuple(g for g in self.gestures if not g.final)

    @property
    def updates(self) -> tuple[GestureResolution, ...]:
        """The gestures that became final at this frame: each an update of an earlier answer."""
        return tuple(g for g in self.gestures if g.final)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (objects without their points)."""
        return {
            "time": round(self.time, 6),
            "frame": self.name,
            "end_of_stream": self.end_of_stream,
            "person": self.pose is not None,
            "objects": [o.to_dict() for o in self.scene.objects] if self.scene is not None else [],
            "plane": None
            if self.scene is None or self.scene.plane is None
            else [*self.scene.plane.normal.tolist(), self.scene.plane.offset],
            "gestures": [g.to_dict() for g in self.gestures],
            "held": [{"arm": g.arm, "onset": round(g.onset, 6)} for g in self.held],
            "instant": self.instant.to_dict() if self.instant is not None else None,
            "evidence": self.evidence.to_dict() if self.evidence is not None else None,
            "notes": list(self.notes),
            "timings_ms": {k: round(1000 * v, 3) for k, v in self.timings.items()},
        }


@dataclass(frozen=True)
class Perception:
    """What :meth:`RGBDPipeline.perceive` found in one frame (steps 1-3 of the module docstring).

    Attributes
    ----------
    time, name : float, str
        The frame's time (seconds) and name.
    scene : Scene, optional
        The objects found, the person masked out (None when the depth gave no scene).
    pose : Pose, optional
        The person's 3D pose, with :attr:`up` (None without a person, or before any plane).
    pixels : ndarray of shape (n_landmarks, 2), optional
        Their landmarks in pixels.
    up : ndarray of shape (3,), optional
        "Up": the normal of the latest supporting plane seen (None before the first).
    candidates : Candidates, optional
        The objects of the latest frame that had any (this one's when it has some).
    notes : tuple of str
        What went wrong or was skipped.
    timings : dict of str to float
        Seconds of ``pose`` and ``scene``.
    """

    time: float
    name: str
    scene: Scene | None
    pose: Pose | None
    pixels: NDArray[np.float64] | None
    up: NDArray[np.float64] | None
    candidates: Candidates | None
    notes: tuple[str, ...] = ()
    timings: dict[str, float] = field(default_factory=dict)


def not_pointing(candidates: Candidates, config: ResolverConfig) -> Resolution:
    """Decision ``none`` over ``candidates`` for a pose in no pointing posture (no ray, no arm)."""
    scores = tuple(
        CandidateScore(id=i, distance=float("inf"), probability=0.0, label=lab)
        for i, lab in zip(candidates.ids, candidates.labels, strict=True)
    )
    return Resolution(decision="none", target=None, candidates=scores, probability_none=1.0, config=config)


def _keep_objects(scene: Scene, keep: NDArray[np.bool_]) -> Scene:
    """``scene`` with only the objects flagged in ``keep`` (the grouped arrays rebuilt to match)."""
    import dataclasses

    if bool(np.all(keep)):
        return scene
    index = np.flatnonzero(keep)
    spans = [np.arange(scene.offsets[i], scene.offsets[i + 1]) for i in index]
    take = np.concatenate(spans) if spans else np.zeros(0, dtype=np.int64)
    sizes = [len(sp) for sp in spans]
    return dataclasses.replace(
        scene,
        objects=tuple(scene.objects[i] for i in index),
        points=scene.points[take],
        offsets=np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
        pixels=None if scene.pixels is None else scene.pixels[take],
        colors=None if scene.colors is None else scene.colors[take],
    )


class _ObjectIds:
    """Stable object ids across frames.

    An object keeps the id of the previous frame's object whose centroid is nearest, within ``radius`` metres
    (greedy, nearest pairs first); new ones get new ids.
    """

    def __init__(self, radius: float = 0.1) -> None:
        self.radius = radius
        self._last: dict[str, NDArray[np.float64]] = {}
        self._next = 0

    def relabel(self, scene: Scene) -> Scene:
        import dataclasses

        cents = [np.asarray(o.centroid, dtype=np.float64) for o in scene.objects]
        old = list(self._last.items())
        pairs = sorted(
            (float(np.linalg.norm(c - oc)), i, key) for i, c in enumerate(cents) for key, oc in old
        )
        ids: dict[int, str] = {}
        used: set[str] = set()
        for dist, i, key in pairs:
            if dist <= self.radius and i not in ids and key not in used:
                ids[i] = key
                used.add(key)
        for i in range(len(cents)):
            if i not in ids:
                ids[i] = f"obj{self._next}"
                self._next += 1
        self._last = {ids[i]: c for i, c in enumerate(cents)}
        objects = tuple(dataclasses.replace(o, id=ids[i]) for i, o in enumerate(scene.objects))
        return dataclasses.replace(scene, objects=objects)


@dataclass
class _State:
    scene: Scene | None = None
    up: NDArray[np.float64] | None = None
    candidates: Any = None
    scenes: dict[float, Any] = field(default_factory=dict)


class RGBDPipeline:
    """Run deixis on a stream of RGB-D frames from one camera.

    Parameters
    ----------
    intrinsics : Intrinsics
        The (colour-aligned) depth camera's.
    model : PointingModel
        The error model that scores candidates.
    pose_model : path or None
        The MediaPipe ``.task`` bundle; None finds no person (objects only, nobody masked out).
    gesture : GestureConfig
        The recogniser's settings (paper defaults).
    resolver : ResolverConfig
        How distances become decisions.
    segment : SegmentConfig
        Segmentation settings (see :data:`deixis.perception.segment.PRESETS`).
    every_frame : bool
        Also judge every frame's pose on its own (:attr:`FrameResult.instant`).
    mask_dilation : int
        Pixels by which the person's mask grows before objects are checked against it.
    max_person_share : float
        Segments with more than this share of their pixels on the person (a hand, a knee) are not
        objects.
    rng : Generator, int or None
        Seeds the plane search.
    threads : bool
        Run MediaPipe in a worker process (:class:`deixis.pose.worker.PoseWorker`) while this process
        segments the depth, one frame ahead with :meth:`submit`. The results are the same as without
        (the same MediaPipe on the same pixels and timestamps, in order; the segmentation never sees
        the pose); only the wall time differs. Without, everything runs in the calling thread.

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(
        self,
        intrinsics: Intrinsics,
        model: PointingModel,
        pose_model: str | None,
        *,
        gesture: GestureConfig | None = None,
        resolver: ResolverConfig | None = None,
        segment: SegmentConfig | None = None,
        every_frame: bool = False,
        mask_dilation: int = 7,
        max_person_share: float = 0.3,
        rng: np.random.Generator | int | None = 0,
        threads: bool = True,
    ) -> None:
        if mask_dilation < 0:
            raise InputError(f"mask_dilation must be >= 0 pixels, got {mask_dilation}")
        self.intrinsics = intrinsics
        self.model = model
        self.resolver = resolver if resolver is not None else ResolverConfig()
        self.every_frame = every_frame
        self.mask_dilation = mask_dilation
        self.max_person_share = max_person_share
        self.gesture = gesture if gesture is not None else GestureConfig()
        self._segmenter = SceneSegmenter(
            intrinsics, segment if segment is not None else SegmentConfig(), track=True, rng=rng
        )
        self._ids = _ObjectIds()
        self._recognizer: OnlineRecognizer | None = None
        self._tracker = get_tracker("mediapipe")
        self._state = _State()
        self._last_ms = -1
        self._answers: dict[tuple[str, str, float], GestureResolution] = {}
        self._ahead: deque[RGBDFrame] = deque()  # submitted to the worker, not yet processed
        self._pose: Any = None
        self._worker: Any = None
        if pose_model is None:
            pass  # objects only: no person to find
        elif threads:
            from deixis.pose.worker import PoseWorker

            self._worker = PoseWorker(pose_model, shape=intrinsics.shape, masks=True, video=True)
            try:
                self._worker.wait_ready()
            except BaseException:
                self._worker.close()
                raise
        else:
            from deixis.pose.mediapipe import MediaPipePose

            self._pose = MediaPipePose(pose_model, masks=True, video=True)

    def close(self) -> None:
        """Release the pose model (stop the worker process, free its shared memory)."""
        self._ahead.clear()
        if self._worker is not None:
            self._worker.close()
        if self._pose is not None:
            self._pose.close()

    def __enter__(self) -> RGBDPipeline:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- one frame ---------------------------------------------------------------------------------
    def _timestamp(self, frame: RGBDFrame) -> int:
        """MediaPipe's timestamp of ``frame``: its time in milliseconds, increasing strictly."""
        ms = max(round(frame.time * 1000), self._last_ms + 1)
        self._last_ms = ms
        return ms

    def submit(self, frame: RGBDFrame) -> bool:
        """Start the pose of ``frame`` in the worker ahead of :meth:`process`; whether it was taken.

        Frames are then processed in the order submitted. Without ``threads`` (nothing to start), or
        with the worker's slots full, nothing happens and False is returned; a frame already
        submitted is not submitted again.
        """
        if any(f is frame for f in self._ahead):
            return True
        if self._worker is None or self._worker.in_flight >= self._worker.slots:
            return False
        self._worker.submit(frame.color, self._timestamp(frame))
        self._ahead.append(frame)
        return True

    def _check_order(self, frame: RGBDFrame) -> None:
        if self._ahead and self._ahead[0] is not frame:
            raise InputError(
                f"frame {frame.name!r} is not the next one submitted ({self._ahead[0].name!r}): "
                "process frames in the order submitted"
            )

    def _detect(self, frame: RGBDFrame) -> tuple[list[Any], float]:
        """MediaPipe's people in ``frame`` and the seconds it took (in the worker, with ``threads``)."""
        if self._worker is None and self._pose is None:  # objects only
            return [], 0.0
        if self._worker is None:
            t0 = time.perf_counter()
            people = self._pose.detect(frame.color, timestamp_ms=self._timestamp(frame))
            return people, time.perf_counter() - t0
        self._check_order(frame)
        if not self._ahead:
            self.submit(frame)
        try:
            people, seconds = self._worker.result()
        finally:
            self._ahead.popleft()  # its result is taken, even if it was an error
        return people, float(seconds)

    def _person(
        self, frame: RGBDFrame
    ) -> tuple[dict[Joint, NDArray[np.float64]], NDArray[np.float64], Any, float]:
        """The frame's person: joints, landmark pixels, mask, and the pose's seconds (MediaPipe, lift)."""
        people, seconds = self._detect(frame)
        if not people:
            return {}, np.empty((0, 2)), None, seconds
        t0 = time.perf_counter()
        person = people[0]
        depth_m = np.asarray(frame.depth, dtype=np.float64)
        if frame.depth.dtype == np.uint16:
            depth_m = depth_m / 1000.0
        k = self.intrinsics
        xyz, conf = lift_landmarks(
            person.pixels, person.confidence, depth_m, k.fx, k.fy, k.cx, k.cy, mask=person.mask
        )
        joints: dict[Joint, NDArray[np.float64]] = {}
        for name, p, c in zip(person.names, xyz, conf, strict=True):
            joint = self._tracker.get(name)
            if joint is not None and c >= self.gesture.min_confidence and np.all(np.isfinite(p)):
                joints[joint] = p
        return derive_joints(joints), person.pixels, person.mask, seconds + time.perf_counter() - t0

    def _segment(self, frame: RGBDFrame) -> tuple[Scene | None, str | None, float]:
        """The frame's raw scene (or why there is none) and the seconds it took; no pose needed."""
        t0 = time.perf_counter()
        try:
            scene: Scene | None = self._segmenter.segment(frame.depth, frame.color)
            why = None
        except (GeometryError, InputError) as err:
            scene, why = None, f"no scene: {err}"
        return scene, why, time.perf_counter() - t0

    def _without_person(self, scene: Scene, mask: Any) -> Scene:
        if mask is not None and scene.objects and scene.pixels is not None:
            import cv2

            person = (np.asarray(mask) > 0.5).astype(np.uint8)
            if self.mask_dilation:
                size = 2 * self.mask_dilation + 1
                person = np.asarray(cv2.dilate(person, np.ones((size, size), np.uint8)), dtype=np.uint8)
            on_person = person.reshape(-1).astype(bool)[scene.pixels]
            share = np.add.reduceat(on_person.astype(np.float64), scene.offsets[:-1]) / np.diff(scene.offsets)
            scene = _keep_objects(scene, share <= self.max_person_share)
        return self._ids.relabel(scene)

    def process(self, frame: RGBDFrame) -> FrameResult:
        """Run every step on one frame (see the module docstring): :meth:`perceive`, then :meth:`decide`."""
        t0 = time.perf_counter()
        return self.decide(self.perceive(frame), started=t0)

    def perceive(self, frame: RGBDFrame) -> Perception:
        """Steps 1-3 on one frame: the person, the objects without the person, and up."""
        notes: list[str] = []
        if self._worker is not None:
            self._check_order(frame)
            self.submit(frame)  # if not submitted yet
        if self._worker is not None:  # the depth is segmented while the worker runs MediaPipe
            raw_scene, why, seg_seconds = self._segment(frame)
            joints, pixels, mask, pose_seconds = self._person(frame)
        else:
            joints, pixels, mask, pose_seconds = self._person(frame)
            raw_scene, why, seg_seconds = self._segment(frame)
        t2 = time.perf_counter()
        scene = self._without_person(raw_scene, mask) if raw_scene is not None else None
        if why is not None:
            notes.append(why)
        t3 = time.perf_counter()
        timings = {"pose": pose_seconds, "scene": seg_seconds + (t3 - t2)}
        state = self._state
        if scene is not None and scene.plane is not None:
            state.up = scene.plane.normal.copy()
        if scene is not None and scene.objects:
            state.scene = scene
            state.candidates = scene.to_candidates()
        pose = None
        if state.up is None:
            notes.append("no supporting plane yet: cannot tell up; skipping the person")
        elif joints:
            try:
                pose = Pose(joints, up=state.up)
            except DeixisError as err:
                notes.append(f"pose rejected: {err}")
        up = None if state.up is None else state.up.copy()
        return Perception(
            frame.time, frame.name, scene, pose, pixels, up, state.candidates, tuple(notes), timings
        )

    def decide(self, seen: Perception, *, started: float | None = None) -> FrameResult:
        """Step 4 on what :meth:`perceive` found: the recogniser and the resolutions of the frame.

        ``started`` (a :func:`time.perf_counter` reading) is when the frame's processing began, for
        ``timings["total"]``; default: when :meth:`perceive` began, as far as its timings tell.
        """
        t3 = time.perf_counter()
        t0 = started if started is not None else t3 - sum(seen.timings.values())
        notes = list(seen.notes)
        timings = dict(seen.timings)
        scene, pose, pixels = seen.scene, seen.pose, seen.pixels
        state = self._state
        if seen.up is None:
            timings["resolve"] = 0.0
            timings["total"] = time.perf_counter() - t0
            return FrameResult(seen.time, seen.name, scene, None, pixels, notes=tuple(notes), timings=timings)
        if self._recognizer is None:
            self._recognizer = OnlineRecognizer(self.gesture, up=seen.up)
        events = self._recognizer.update_frame_events(seen.time, {PERSON: pose} if pose is not None else {})
        resolved = self._report(events, notes)
        held = self._held()
        instant = evidence = None
        if self.every_frame and pose is not None and state.candidates is not None:
            evidence = pointing_evidence(pose, self.gesture)
            if evidence.arm is None:
                instant = not_pointing(state.candidates, self.resolver)
            else:
                try:
                    instant = resolve(
                        self.model, pose, state.candidates, arm=evidence.arm, config=self.resolver
                    )
                except DeixisError as err:
                    notes.append(f"no instant resolution: {err}")
        timings["resolve"] = time.perf_counter() - t3
        timings["total"] = time.perf_counter() - t0
        return FrameResult(
            seen.time, seen.name, scene, pose, pixels, resolved, instant, tuple(notes), seen.up, timings,
            held, evidence,
        )  # fmt: skip

    def _report(self, events: list[PointingGesture], notes: list[str]) -> tuple[GestureResolution, ...]:
        """Resolve the recogniser's events; remember each answer while its hold lasts."""
        if not events:
            return ()
        if self._state.candidates is None:
            notes.append(f"{len(events)} gesture event(s) but no objects seen yet")
            for g in events:
                self._answers.pop((g.person, g.arm, g.onset), None)
            return ()
        out = []
        for g in events:
            r = self._resolve(g)
            key = (g.person, g.arm, g.onset)
            if g.final:
                self._answers.pop(key, None)
            else:
                self._answers[key] = r
            out.append(r)
        return tuple(out)

    def _held(self) -> tuple[GestureResolution, ...]:
        if self._recognizer is None or not self._answers:
            return ()
        active = set(self._recognizer.active())
        return tuple(r for key, r in self._answers.items() if key in active)

    def _resolve(self, gesture: PointingGesture) -> GestureResolution:
        return resolve_gesture(gesture, self.model, self._state.candidates, config=self.resolver)

    def finish(self) -> tuple[GestureResolution, ...]:
        """End the stream: gestures still holding or waiting to be final are resolved as final."""
        if self._recognizer is None:
            return ()
        events = self._recognizer.flush()
        self._answers.clear()
        if self._state.candidates is None:
            return ()
        return tuple(self._resolve(g) for g in events)

    def run(self, frames: Iterable[RGBDFrame]) -> Iterator[FrameResult]:
        """:meth:`process` every frame; the gestures that :meth:`finish` makes final come last."""
        for _, result in self.run_with_frames(frames):
            yield result

    def run_with_frames(self, frames: Iterable[RGBDFrame]) -> Iterator[tuple[RGBDFrame | None, FrameResult]]:
        """:meth:`run`, each result with its frame.

        With ``threads`` the next frame is taken from ``frames`` and submitted before this one is
        processed (an error reading it is raised after this frame's result, as without threads).

        The closing result (``end_of_stream`` True, only when the end made gestures final) has frame
        ``None`` and carries the last frame's name and time.
        """
        last: RGBDFrame | None = None
        it = iter(frames)
        frame = next(it, None)
        while frame is not None:
            last = frame
            self.submit(frame)
            nxt: RGBDFrame | None = None
            failed: DeixisError | None = None
            if self._worker is not None:  # one frame ahead, for the worker to start on
                try:
                    nxt = next(it, None)
                except DeixisError as err:  # raised after this frame's result, as without threads
                    failed = err
                if nxt is not None:
                    self.submit(nxt)
            yield frame, self.process(frame)
            if failed is not None:
                raise failed
            frame = nxt if self._worker is not None else next(it, None)
        tail = self.finish()
        if tail and last is not None:
            yield None, self.closing(last, tail)

    def closing(self, last: RGBDFrame, tail: tuple[GestureResolution, ...]) -> FrameResult:
        """The ``end_of_stream`` result after frame ``last`` with the gestures ``tail`` of :meth:`finish`."""
        return FrameResult(
            last.time, last.name, None, None, None, tail, notes=("end of stream",), up=self._state.up,
            end_of_stream=True,
        )  # fmt: skip
