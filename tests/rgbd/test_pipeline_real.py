"""The whole RGB-D pipeline on the real MIT RGB-D pointing frames (skipped when ../shared is absent)."""

import json

import numpy as np
import pytest

from strategies import SHARED

FRAMES = SHARED / "data" / "rgbd-pointing"
MODEL = SHARED / "models" / "pose_landmarker_full.task"

pytestmark = pytest.mark.skipif(
    not (FRAMES.is_dir() and MODEL.is_file()),
    reason="../shared/data/rgbd-pointing or ../shared/models/pose_landmarker_full.task not found",
)


@pytest.fixture
def first_frames(tmp_path):
    """The first 16 frames (the seated person raises the right arm towards the laptop) via symlinks."""
    for sub in ("color", "depth"):
        (tmp_path / sub).mkdir()
        for i in range(16):
            (tmp_path / sub / f"{i:05d}.png").symlink_to(FRAMES / sub / f"{i:05d}.png")
    (tmp_path / "cam.json").symlink_to(FRAMES / "cam_params_realsense.json")
    return tmp_path


def test_pipeline_finds_person_objects_and_the_right_arm_gesture(first_frames):
    pytest.importorskip("mediapipe")
    from deixis.gesture.recognizer import GestureConfig
    from deixis.model import load_model
    from deixis.perception.segment import preset
    from deixis.rgbd.pipeline import RGBDPipeline
    from deixis.rgbd.sources import open_rgbd

    src = open_rgbd(first_frames, fps=5)
    model = load_model("NI-Elbow-Hand")
    with RGBDPipeline(
        src.intrinsics, model, str(MODEL), segment=preset("realsense"), every_frame=True,
        gesture=GestureConfig(hold_time=0.3),
    ) as pipeline:  # fmt: skip
        results = list(pipeline.run(src.frames))
    frames = [r for r in results if r.name != "end"]
    assert len(frames) == 16
    assert all(r.pose is not None for r in frames)
    # The floor is the plane, and "up" points away from it towards the camera (y down in the image).
    assert all(r.up is not None and r.up[1] < -0.5 for r in frames)
    # The four floor objects (laptop, bananas, cup, bowl) are seen in every frame.
    assert all(r.scene is not None and len(r.scene.objects) >= 4 for r in frames)
    gestures = [g for r in results for g in r.gestures]
    assert len(gestures) == 1 and gestures[0].gesture.arm == "right"
    assert 0.8 <= gestures[0].gesture.onset <= 1.6
    # Object ids stay the same from frame to frame.
    ids = [sorted(o.id for o in r.scene.objects) for r in frames]
    assert sum(i == ids[0] for i in ids) >= 12
    # The person is not an object: nothing as large as a body survives segmentation.
    assert all(max(o.extent) < 1.0 for r in frames for o in r.scene.objects)
    assert json.dumps(frames[8].to_dict())


def test_deixis_run_cli_json_and_annotations(first_frames, tmp_path, capsys):
    pytest.importorskip("mediapipe")
    from deixis.cli.app import main

    out = tmp_path / "ann"
    with pytest.raises(SystemExit) as exc:
        main(["run", str(first_frames), "--pose-model", str(MODEL), "--sensor", "realsense", "--fps", "5",
              "--hold-time", "0.3", "--json", "--annotate", str(out)])  # fmt: skip
    assert exc.value.code == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [e["event"] for e in lines] == ["gesture"]
    g = lines[0]
    assert g["arm"] == "right" and g["decision"] in ("none", "unique", "ambiguous")
    assert {"onset", "end", "ray", "candidates", "question"} <= set(g)
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) == 16
    assert not list(tmp_path.glob(".*.tmp"))
    import cv2

    img = cv2.imread(str(pngs[8]))
    assert img is not None and img.shape == (480, 640, 3)
    assert not np.array_equal(img, cv2.imread(str(FRAMES / "color" / "00008.png")))


def test_missing_pose_model_is_one_clear_line(first_frames, tmp_path, capsys):
    from deixis.cli.app import main

    with pytest.raises(SystemExit) as exc:
        main(["run", str(first_frames), "--pose-model", str(tmp_path / "none.task")])
    assert exc.value.code == 1
    assert "no such pose model file" in capsys.readouterr().err


def test_run_pipeline_annotates_the_frames_asked_for_by_number(first_frames, tmp_path):
    pytest.importorskip("mediapipe")
    from deixis.gesture.recognizer import GestureConfig
    from deixis.model import load_model
    from deixis.perception.segment import preset
    from deixis.rgbd.run import run_pipeline
    from deixis.rgbd.sources import open_rgbd

    src = open_rgbd(first_frames, fps=5)
    seen = []
    out = tmp_path / "ann"
    summary = run_pipeline(
        src, load_model("NI-Elbow-Hand"), MODEL, gesture=GestureConfig(hold_time=0.3),
        segment=preset("realsense"), annotate=out, annotate_frames={"8", "00009", "99"},
        on_result=seen.append,
    )  # fmt: skip
    assert sorted(p.name for p in out.glob("*.png")) == ["00008.png", "00009.png"]
    assert [p.name for p in summary.annotated] == ["00008.png", "00009.png"]
    assert summary.not_annotated == ("99",)
    assert summary.n_frames == 16 and [r.name for r in seen if r.name != "end"] == [
        f"{i:05d}" for i in range(16)
    ]
    assert summary.n_gestures == sum(len(r.gestures) for r in seen) == 1
    assert set(summary.stage_ms) == {"pose", "scene", "total"} and summary.seconds > 0
    assert not list(tmp_path.glob(".*"))
