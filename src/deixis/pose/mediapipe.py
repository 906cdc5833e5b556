"""MediaPipe Pose Landmarker as a skeleton tracker: colour image -> 33 landmarks in pixels.

The model is never downloaded: pass the path of a ``pose_landmarker_*.task`` bundle (Google publishes
``pose_landmarker_{lite,full,heavy}.task``), or set ``DEIXIS_POSE_MODEL``; the default place searched last
is ``~/.cache/deixis/pose_landmarker_full.task``. Landmark names follow MediaPipe's 33-point topology;
:mod:`deixis.skeleton.trackers` maps them onto deixis joints. MediaPipe's "left" is the person's left.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deixis.errors import DataFormatError, InputError, MissingDependencyError

__all__ = [
    "LANDMARK_NAMES",
    "OFFICIAL_MODEL_BYTES",
    "OFFICIAL_MODEL_SHA256",
    "OFFICIAL_MODEL_URL",
    "Landmarks2D",
    "MediaPipePose",
    "default_model_path",
    "missing_model_message",
    "quiet_native_stderr",
]

#: MediaPipe Pose's 33 landmarks, in index order.
LANDMARK_NAMES = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
    "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_pinky",
    "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb", "left_hip", "right_hip",
    "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel", "right_heel",
    "left_foot_index", "right_foot_index",
)  # fmt: skip


@contextlib.contextmanager
def quiet_native_stderr() -> Iterator[None]:
    """Silence what native code (LiteRT, glog) writes to file descriptor 2, for the duration.

    MediaPipe's C++ side logs several dozen INFO/WARNING lines when a model loads; Python exceptions are
    unaffected. Set ``DEIXIS_NATIVE_LOGS=1`` to see them.
    """
    if os.environ.get("DEIXIS_NATIVE_LOGS") == "1":
        yield
        return
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    try:
        with Path(os.devnull).open("w") as devnull:
            os.dup2(devnull.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


#: Google's official pose model (MediaPipe Pose Landmarker "full", float16, version 1): where to download it,
#: and its SHA-256 and size, to check the download (``sha256sum pose_landmarker_full.task``).
OFFICIAL_MODEL_URL = (
    "https://storage.googleapis.com/mediapipe-models/pose_landmarker/pose_landmarker_full/float16/1/"
    "pose_landmarker_full.task"
)
OFFICIAL_MODEL_SHA256 = "5134a3aad27a58b93da0088d431f366da362b44e3ccfbe3462b3827a839011b1"
OFFICIAL_MODEL_BYTES = 9_398_198


def missing_model_message(option: str = "--pose-model") -> str:
    """What to tell a user who has no pose model: where to get one and where deixis looks for it."""
    return (
        f"no pose model: download Google's {OFFICIAL_MODEL_URL} (SHA-256 {OFFICIAL_MODEL_SHA256}) and pass "
        f"{option} PATH, set DEIXIS_POSE_MODEL, or save it as ~/.cache/deixis/pose_landmarker_full.task; "
        "deixis never downloads models"
    )


def default_model_path() -> Path | None:
    """``$DEIXIS_POSE_MODEL`` or ``~/.cache/deixis/pose_landmarker_full.task`` if it exists."""
    env = os.environ.get("DEIXIS_POSE_MODEL")
    if env:
        return Path(env)
    cached = Path.home() / ".cache" / "deixis" / "pose_landmarker_full.task"
    return cached if cached.exists() else None


@dataclass(frozen=True)
class Landmarks2D:
    """One person's landmarks: ``pixels`` (33, 2) as (u, v), ``confidence`` (33,) in [0, 1]."""

    pixels: NDArray[np.float64]
    confidence: NDArray[np.float64]
    names: tuple[str, ...] = LANDMARK_NAMES
    mask: NDArray[np.float32] | None = None  #: (height, width) person probability, if asked for


class MediaPipePose:
    """A MediaPipe Pose Landmarker (Tasks API) on the CPU.

    Parameters
    ----------
    model_path : path, optional
        The ``.task`` bundle; default :func:`default_model_path`.
    num_poses : int
        How many people to detect at most.
    video : bool
        Use the VIDEO running mode (tracking between frames; give increasing timestamps).
    min_confidence : float
        Detection, presence and tracking confidence thresholds.
    masks : bool
        Also return each person's segmentation mask (used to keep the person out of the objects).

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(
        self,
        model_path: str | os.PathLike[str] | None = None,
        *,
        num_poses: int = 1,
        video: bool = False,
        min_confidence: float = 0.5,
        masks: bool = False,
    ) -> None:
        path = Path(model_path) if model_path is not None else default_model_path()
        if path is None:
            raise InputError(missing_model_message("model_path"))
        if not path.is_file():
            raise DataFormatError(f"{path}: no such pose model file ({missing_model_message()})")
        try:
            from mediapipe.tasks.python import BaseOptions, vision
        except ImportError as err:
            raise MissingDependencyError(
                "MediaPipe is needed for pose estimation: pip install 'deixis[pose]'"
            ) from err
        self._video = video
        options = vision.PoseLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(path)),
            running_mode=vision.RunningMode.VIDEO if video else vision.RunningMode.IMAGE,
            num_poses=num_poses,
            min_pose_detection_confidence=min_confidence,
            min_pose_presence_confidence=min_confidence,
            min_tracking_confidence=min_confidence,
            output_segmentation_masks=masks,
        )
        self._warm = False
        try:
            with quiet_native_stderr():
                self._landmarker: Any = vision.PoseLandmarker.create_from_options(options)
        except (RuntimeError, ValueError) as err:
            raise DataFormatError(f"{path}: not a usable MediaPipe pose model ({err})") from err

    def detect(self, color_rgb: NDArray[np.uint8], timestamp_ms: int | None = None) -> list[Landmarks2D]:
        """Landmarks of every person found in an RGB ``uint8`` image of shape ``(height, width, 3)``."""
        import mediapipe as mp

        img = np.asarray(color_rgb)
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise InputError(f"expected an RGB uint8 image of shape (h, w, 3), got {img.dtype} {img.shape}")
        h, w = img.shape[:2]
        image = mp.Image(image_format=mp.ImageFormat.SRGB, data=np.ascontiguousarray(img))
        if self._video and timestamp_ms is None:
            raise InputError("video mode needs a timestamp_ms per frame")
        with quiet_native_stderr() if not self._warm else contextlib.nullcontext():
            if self._video:
                result = self._landmarker.detect_for_video(image, int(timestamp_ms or 0))
            else:
                result = self._landmarker.detect(image)
        self._warm = True
        people = []
        masks = list(getattr(result, "segmentation_masks", None) or [])
        for k, landmarks in enumerate(result.pose_landmarks):
            px = np.array([[lm.x * w, lm.y * h] for lm in landmarks], dtype=np.float64)
            conf = np.array(
                [min(float(lm.visibility or 0.0), float(lm.presence or 0.0)) for lm in landmarks],
                dtype=np.float64,
            )
            # A copy: numpy_view() points into MediaPipe's buffer, which is freed with the result
            # (without it the masks of later frames read freed memory: values of -1e35 were seen).
            mask = (
                np.array(masks[k].numpy_view(), dtype=np.float32, copy=True).reshape(h, w)
                if k < len(masks)
                else None
            )
            people.append(Landmarks2D(px, np.clip(conf, 0.0, 1.0), mask=mask))
        return people

    def close(self) -> None:
        """Release the landmarker."""
        if getattr(self, "_landmarker", None) is not None:
            with quiet_native_stderr():
                self._landmarker.close()
            self._landmarker = None

    def __enter__(self) -> MediaPipePose:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __del__(self) -> None:
        # Close quietly if the caller forgot (MediaPipe's own __del__ is noisy). Plain try/except, not
        # contextlib.suppress: at interpreter shutdown module globals may already be gone.
        try:  # noqa: SIM105
            self.close()
        except Exception:
            pass
