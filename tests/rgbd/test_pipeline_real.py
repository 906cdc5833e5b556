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


def _run(folder, *, threads=True, every_frame=True):
    from deixis.gesture.recognizer import GestureConfig
    from deixis.model import load_model
    from deixis.perception.segment import preset
    from deixis.rgbd.pipeline import RGBDPipeline
    from deixis.rgbd.sources import open_rgbd

    src = open_rgbd(folder, fps=5)
    model = load_model("NI-Elbow-Hand")
    with RGBDPipeline(
        src.intrinsics, model, str(MODEL), segment=preset("realsense"), every_frame=every_frame,
        gesture=GestureConfig(hold_time=0.3), threads=threads,
    ) as pipeline:  # fmt: skip
        return list(pipeline.run(src.frames))


def test_pipeline_finds_person_objects_and_answers_when_the_hold_completes(first_frames):
    pytest.importorskip("mediapipe")
    results = _run(first_frames)
    frames = [r for r in results if not r.end_of_stream]
    assert len(frames) == 16
    assert all(r.pose is not None for r in frames)
    # The floor is the plane, and "up" points away from it towards the camera (y down in the image).
    assert all(r.up is not None and r.up[1] < -0.5 for r in frames)
    # The four floor objects (laptop, bananas, cup, bowl) are seen in every frame.
    assert all(r.scene is not None and len(r.scene.objects) >= 4 for r in frames)
    events = [(r.name, g) for r in results for g in r.gestures]
    # One gesture, reported twice: the answer at the frame its hold (frames 6-8) reaches 0.3 s, the
    # final update once the hold has ended (the person is at rest again).
    assert [(name, g.arm, g.final) for name, g in events] == [
        ("00008", "right", False),
        ("00014", "right", True),
    ]
    answer, final = events[0][1], events[1][1]
    assert answer.onset == final.onset == pytest.approx(1.2)
    assert answer.gesture.fired == answer.end == pytest.approx(1.6)
    assert final.end == pytest.approx(1.8) and final.gesture.n_frames > answer.gesture.n_frames
    # The answer stays "held" while the hold lasts (its last good frame is 9; frame 10 is within
    # max_gap of it, so the hold could still go on), and only then.
    assert [r.name for r in frames if r.held] == ["00008", "00009", "00010"]
    assert all(r.held[0] is answer for r in frames if r.held)
    # Object ids stay the same from frame to frame.
    ids = [sorted(o.id for o in r.scene.objects) for r in frames]
    assert sum(i == ids[0] for i in ids) >= 12
    # The person is not an object: nothing as large as a body survives segmentation.
    assert all(max(o.extent) < 1.0 for r in frames for o in r.scene.objects)
    assert json.dumps(frames[8].to_dict())


def test_every_frame_decisions_at_rest_are_none_with_the_reasons(first_frames):
    pytest.importorskip("mediapipe")
    frames = [r for r in _run(first_frames) if not r.end_of_stream]
    # Frames 0-4 and 12-15: both hands on the thighs (the colour frames show it).
    for r in frames[:5] + frames[12:]:
        assert r.evidence is not None and r.evidence.arm is None, r.name
        assert r.instant is not None and r.instant.decision == "none" and r.instant.ray is None
        assert any("thigh" in reason for a in r.evidence.arms for reason in a.reasons)
    # Frames 6-8 hold the right arm out: the evidence names it and the decision is resolved with it.
    for r in frames[6:9]:
        assert r.evidence.arm == "right" and r.instant.arm == "right" and r.instant.ray is not None


def _same(a, b, where="result"):
    """Assert ``a`` and ``b`` equal field by field (arrays exactly, NaN equal to NaN), timings skipped."""
    import dataclasses
    import math

    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            if f.name != "timings":
                _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), where
    elif isinstance(a, dict):
        assert type(a) is type(b) and list(a) == list(b), where
        for k in a:
            _same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), where
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


@pytest.fixture(scope="module")
def sequential_all():
    """Every frame of the real sequence through the sequential pipeline (the reference)."""
    if not (FRAMES.is_dir() and MODEL.is_file()):
        pytest.skip("../shared/data/rgbd-pointing or the pose model not found")
    pytest.importorskip("mediapipe")
    return _run(FRAMES, threads=False)


def test_threads_give_the_sequential_results_on_every_real_frame(sequential_all):
    """The worker process, one frame ahead: every FrameResult field but the timings is the same."""
    threaded = _run(FRAMES, threads=True)
    assert len(threaded) == len(sequential_all) >= 76
    for mine, ref in zip(threaded, sequential_all, strict=True):
        _same(mine, ref, f"frame {ref.name}")
    # Not a comparison of nothing: people, objects, gestures and every-frame decisions are there.
    assert sum(r.pose is not None for r in threaded) >= 70
    assert sum(len(r.gestures) for r in threaded) >= 5
    assert {r.instant.decision for r in threaded if r.instant is not None} >= {"none", "unique"}


def test_run_pipeline_with_threads_gives_the_sequential_results(sequential_all):
    """``deixis run``'s loop (read ahead, frames submitted to the worker as read) against the same."""
    from deixis.gesture.recognizer import GestureConfig
    from deixis.model import load_model
    from deixis.perception.segment import preset
    from deixis.rgbd.run import run_pipeline
    from deixis.rgbd.sources import open_rgbd

    seen = []
    summary = run_pipeline(
        open_rgbd(FRAMES, fps=5), load_model("NI-Elbow-Hand"), MODEL, segment=preset("realsense"),
        every_frame=True, gesture=GestureConfig(hold_time=0.3), on_result=seen.append, threads=True,
    )  # fmt: skip
    assert summary.n_frames == 76
    _same(seen, sequential_all, "results")


def test_deixis_run_cli_json_and_annotations(first_frames, tmp_path, capsys):
    pytest.importorskip("mediapipe")
    from deixis.cli.app import main

    out = tmp_path / "ann"
    with pytest.raises(SystemExit) as exc:
        main(["run", str(first_frames), "--pose-model", str(MODEL), "--fps", "5",
              "--hold-time", "0.3", "--json", "--annotate", str(out)])  # fmt: skip
    assert exc.value.code == 0
    captured = capsys.readouterr()
    lines = [json.loads(line) for line in captured.out.splitlines()]
    assert [(e["event"], e["frame"], e["final"]) for e in lines] == [
        ("gesture", "00008", False), ("gesture", "00014", True)
    ]  # fmt: skip
    g = lines[0]
    # The right arm points out to the image's left, past the laptop (RGBD.md's frame 8): at nothing.
    assert [(e["arm"], e["decision"], e["target"]) for e in lines] == [("right", "none", None)] * 2
    assert all(c["probability"] < 0.05 for e in lines for c in e["candidates"])
    assert {"onset", "fired", "end", "ray", "candidates", "question", "end_of_stream"} <= set(g)
    # No --sensor and no times.csv: what was assumed is said.
    assert "no --sensor: the realsense segmentation preset" in captured.err
    assert "no times.csv: frames taken 0.2 s apart (--fps 5)" in captured.err
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) == 16
    assert not list(tmp_path.glob(".*.tmp"))
    import cv2

    img = cv2.imread(str(pngs[8]))
    assert img is not None and img.shape == (480, 640, 3)
    assert not np.array_equal(img, cv2.imread(str(FRAMES / "color" / "00008.png")))


def test_the_stream_ends_without_a_pseudo_frame(first_frames, capsys):
    pytest.importorskip("mediapipe")
    from deixis.cli.app import main

    # 9 frames: the hold of frames 6-8 is still on when the stream ends.
    for sub in ("color", "depth"):
        for i in range(9, 16):
            (first_frames / sub / f"{i:05d}.png").unlink()
    with pytest.raises(SystemExit) as exc:
        main(["run", str(first_frames), "--pose-model", str(MODEL), "--fps", "5", "--hold-time", "0.3",
              "--json", "--every-frame"])  # fmt: skip
    assert exc.value.code == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [e["frame"] for e in lines if e["event"] == "frame"] == [f"{i:05d}" for i in range(9)]
    last = lines[-1]
    assert (last["event"], last["frame"], last["final"], last["end_of_stream"]) == (
        "gesture",
        "00008",
        True,
        True,
    )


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
    assert summary.n_frames == 16 and [r.name for r in seen if not r.end_of_stream] == [
        f"{i:05d}" for i in range(16)
    ]
    assert summary.n_gestures == sum(len(r.updates) for r in seen) == 1
    assert set(summary.stage_ms) == {"read", "pose", "scene", "resolve", "annotate", "frame"}
    assert summary.seconds > 0
    assert not list(tmp_path.glob(".*"))
