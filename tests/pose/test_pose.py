import pytest

from deixis.errors import DataFormatError

from strategies import SHARED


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
