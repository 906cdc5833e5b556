"""The recogniser on the real RGB-D pointing frames, through MediaPipe and the depth lift (skipped when
../shared is absent): when the first gesture is answered, no gesture at rest, per-frame evidence."""

from __future__ import annotations

import numpy as np
import pytest

from strategies import SHARED

FRAMES = SHARED / "data" / "rgbd-pointing"
MODEL = SHARED / "models" / "pose_landmarker_full.task"
FPS = 5.0  # the frames have no stamps; docs/RGBD.md assumes 5 a second

pytestmark = pytest.mark.skipif(
    not (FRAMES.is_dir() and MODEL.is_file()),
    reason="../shared/data/rgbd-pointing or ../shared/models/pose_landmarker_full.task not found",
)


@pytest.fixture(scope="module")
def poses():  # type: ignore[no-untyped-def]
    """The person's pose in each of the 76 frames, as the RGB-D pipeline builds it (up: the floor)."""
    pytest.importorskip("mediapipe")
    cv2 = pytest.importorskip("cv2")
    from deixis.perception.intrinsics import load_intrinsics
    from deixis.perception.planes import fit_plane_ransac
    from deixis.pose.derived import derive_joints
    from deixis.pose.lift import lift_landmarks
    from deixis.pose.mediapipe import MediaPipePose
    from deixis.skeleton.pose import Pose
    from deixis.skeleton.trackers import get_tracker

    k = load_intrinsics(FRAMES / "cam_params_realsense.json")
    tracker = get_tracker("mediapipe")
    out = []
    with MediaPipePose(MODEL, masks=True, video=True) as mp:
        for i in range(76):
            color = cv2.imread(str(FRAMES / "color" / f"{i:05d}.png"))[:, :, ::-1].copy()
            depth = cv2.imread(str(FRAMES / "depth" / f"{i:05d}.png"), cv2.IMREAD_UNCHANGED) / 1000.0
            (person,) = mp.detect(color, timestamp_ms=int(1000 * i / FPS))
            xyz, conf = lift_landmarks(
                person.pixels, person.confidence, depth, k.fx, k.fy, k.cx, k.cy, mask=person.mask
            )
            joints = {
                tracker.get(n): p
                for n, p, c in zip(person.names, xyz, conf, strict=True)
                if tracker.get(n) is not None and c >= 0.3
            }
            v, u = np.mgrid[300:480:4, 0:640:4]  # the floor fills the lower image
            z = depth[v, u]
            ok = z > 0
            cloud = np.stack([(u[ok] - k.cx) / k.fx * z[ok], (v[ok] - k.cy) / k.fy * z[ok], z[ok]], axis=1)
            normal = fit_plane_ransac(cloud, rng=0).plane.normal
            up = normal if normal[1] < 0 else -normal  # towards the camera, above the floor
            out.append(Pose(derive_joints(joints), up=up))
    return out


def test_the_first_gesture_is_answered_when_its_hold_completes(poses) -> None:  # type: ignore[no-untyped-def]
    from deixis.gesture.recognizer import GestureConfig, OnlineRecognizer

    cfg = GestureConfig(hold_time=0.3)
    rec = OnlineRecognizer(cfg, up=poses[0].up)
    events = []
    for i, pose in enumerate(poses):
        events += [(i, g) for g in rec.update_frame_events(i / FPS, {"0": pose})]
    events += [(len(poses), g) for g in rec.flush()]
    fired = [(i, g) for i, g in events if not g.final]
    final = [(i, g) for i, g in events if g.final]
    # The right arm's hold of frames 6-8 fires at frame 8, the frame it reaches Delta t_g (it was
    # reported at frame 15 before, 1.4 s after the hold ended, when the arm was already down).
    i, g = fired[0]
    assert g.arm == "right" and g.onset == pytest.approx(1.2) and i == 8
    assert 0 <= g.fired - (g.onset + cfg.hold_time) <= 1 / FPS + 1e-9
    # Its final update comes sooner than before and covers frame 9 too (the pinky's depth no
    # longer swings the forearm there).
    i, g = final[0]
    assert g.arm == "right" and g.onset == pytest.approx(1.2) and g.end >= 1.8 - 1e-9 and i < 15
    # The gestures: the arm out at frames 6-9, at 33-36 and both arms out at the end; none while
    # the person sits with the hands on the thighs (frames 0-4, 12-31, 52-62).
    assert [(g.arm, round(g.onset, 1)) for _, g in final] == [("right", 1.2), ("right", 6.6), ("left", 14.6)]
    assert len(fired) == len(final)


def test_per_frame_evidence_says_not_pointing_at_rest(poses) -> None:  # type: ignore[no-untyped-def]
    from deixis.gesture.conditions import pointing_evidence
    from deixis.gesture.recognizer import GestureConfig

    arms = [pointing_evidence(p, GestureConfig(hold_time=0.3)).arm for p in poses]
    # Hands on the thighs (the frames `deixis run --every-frame` called `unique` for the cup).
    assert all(arms[i] is None for i in (*range(0, 5), *range(53, 62))), arms
    assert all(arms[i] == "right" for i in range(6, 10)), arms
    rest = [*range(0, 5), *range(12, 32), *range(53, 63)]
    assert sum(arms[i] is not None for i in rest) <= 3, arms  # two frames with a hand across the lap
