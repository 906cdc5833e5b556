import numpy as np
import pytest

from deixis.errors import DataFormatError, InputError
from deixis.pose.lift import lift_landmarks

from strategies import SHARED

FX = FY = 600.0
CX, CY = 320.0, 240.0


def test_lift_known_answer_on_a_flat_depth_image():
    depth = np.full((480, 640), 2.0)
    px = np.array([[320.0, 240.0], [620.0, 40.0]])
    xyz, conf = lift_landmarks(px, [1.0, 0.9], depth, FX, FY, CX, CY, surface_offset=0.0)
    assert np.allclose(xyz[0], [0.0, 0.0, 2.0])
    assert np.allclose(xyz[1], [(620 - CX) / FX * 2, (40 - CY) / FY * 2, 2.0])
    assert conf.tolist() == [1.0, 0.9]


def test_lift_prefers_the_foreground_and_pushes_behind_the_surface():
    depth = np.full((480, 640), 3.0)
    depth[235:246, 315:321] = 1.5  # an arm in front of a wall, covering part of the window
    xyz, _ = lift_landmarks([[320.0, 240.0]], [1.0], depth, FX, FY, CX, CY, surface_offset=0.02)
    assert np.isclose(xyz[0, 2], 1.52)


def test_lift_invalid_depth_or_outside_image_gives_zero_confidence():
    depth = np.zeros((480, 640))
    depth[:, 600:] = np.nan
    xyz, conf = lift_landmarks(
        [[100.0, 100.0], [700.0, 10.0], [620.0, 10.0]], [1, 1, 1], depth, FX, FY, CX, CY
    )
    assert conf.tolist() == [0.0, 0.0, 0.0]
    assert np.all(np.isnan(xyz))


def test_lift_bad_shapes():
    with pytest.raises(InputError, match="pixels"):
        lift_landmarks([1.0, 2.0], [1.0], np.zeros((4, 4)), FX, FY, CX, CY)
    with pytest.raises(InputError, match="confidences"):
        lift_landmarks([[1.0, 2.0]], [1.0, 1.0], np.zeros((4, 4)), FX, FY, CX, CY)


def test_missing_model_is_a_clear_error(tmp_path):
    pytest.importorskip("mediapipe")
    from deixis.pose.mediapipe import MediaPipePose

    with pytest.raises(DataFormatError, match="no such pose model"):
        MediaPipePose(tmp_path / "nope.task")
    bad = tmp_path / "bad.task"
    bad.write_bytes(b"not a model")
    with pytest.raises(DataFormatError, match="not a usable MediaPipe pose model"):
        MediaPipePose(bad)


def test_mediapipe_finds_the_person_in_a_real_frame():
    pytest.importorskip("mediapipe")
    cv2 = pytest.importorskip("cv2")
    model = SHARED / "models" / "pose_landmarker_full.task"
    frame = SHARED / "data" / "rgbd-pointing" / "color" / "00010.png"
    if not (model.exists() and frame.exists()):
        pytest.skip("../shared/models/pose_landmarker_full.task or ../shared/data/rgbd-pointing not found")
    from deixis.pose.mediapipe import LANDMARK_NAMES, MediaPipePose

    with MediaPipePose(model) as pose:
        people = pose.detect(cv2.imread(str(frame))[:, :, ::-1].copy())
    assert len(people) == 1
    lm = people[0]
    assert lm.pixels.shape == (33, 2) and len(LANDMARK_NAMES) == 33
    nose = lm.pixels[LANDMARK_NAMES.index("nose")]
    # The seated person's face is in the upper middle of the 640x480 frame.
    assert 150 < nose[0] < 400 and nose[1] < 120
    assert lm.confidence[LANDMARK_NAMES.index("right_wrist")] > 0.5
