"""Depth lifting: the vectorised window read against a plain loop, the person mask, the limb check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from deixis.errors import InputError
from deixis.pose.lift import MEDIAPIPE_LIMBS, lift, lift_landmarks
from deixis.pose.mediapipe import LANDMARK_NAMES

from strategies import SHARED

FX = FY = 600.0
CX, CY = 320.0, 240.0
FRAMES = SHARED / "data" / "rgbd-pointing"
MODEL = SHARED / "models" / "pose_landmarker_full.task"


def _loop_reference(px, conf, depth, window, percentile, surface_offset=0.02, max_depth=10.0):  # type: ignore[no-untyped-def]
    """The lift as it was written first: one landmark at a time, np.percentile on each window."""
    h, w = depth.shape
    out = np.full((px.shape[0], 3), np.nan)
    conf = np.array(conf, dtype=np.float64)
    for i, (u, v) in enumerate(px):
        if not (np.isfinite(u) and np.isfinite(v)) or not (0 <= u < w and 0 <= v < h):
            conf[i] = 0.0
            continue
        iu, iv = int(u), int(v)
        patch = depth[max(0, iv - window) : iv + window + 1, max(0, iu - window) : iu + window + 1]
        valid = patch[np.isfinite(patch) & (patch > 0) & (patch < max_depth)]
        if valid.size == 0:
            conf[i] = 0.0
            continue
        z = float(np.percentile(valid, percentile))
        ray = np.array([(u - CX) / FX, (v - CY) / FY, 1.0])
        out[i] = ray * z + surface_offset * ray / np.linalg.norm(ray)
    return out, conf


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    depth=hnp.arrays(
        np.float64,
        (24, 32),
        elements=st.one_of(st.floats(0.3, 6.0), st.just(0.0), st.just(np.nan), st.just(12.0)),
    ),
    px=hnp.arrays(np.float64, (7, 2), elements=st.floats(-4.0, 36.0)),
    window=st.integers(0, 4),
    percentile=st.floats(0.0, 100.0),
)
def test_vectorised_window_read_equals_the_loop(depth, px, window, percentile) -> None:  # type: ignore[no-untyped-def]
    conf = np.linspace(0.2, 1.0, 7)
    ref, ref_conf = _loop_reference(px, conf, depth, window, percentile)
    got, got_conf = lift_landmarks(px, conf, depth, FX, FY, CX, CY, window=window, percentile=percentile)
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    assert np.allclose(got[~np.isnan(got)], ref[~np.isnan(ref)], rtol=1e-12, atol=1e-12)
    assert np.array_equal(got_conf, ref_conf)


def test_lift_known_answer_on_a_flat_depth_image() -> None:
    depth = np.full((480, 640), 2.0)
    px = np.array([[320.0, 240.0], [620.0, 40.0]])
    xyz, conf = lift_landmarks(px, [1.0, 0.9], depth, FX, FY, CX, CY, surface_offset=0.0)
    assert np.allclose(xyz[0], [0.0, 0.0, 2.0])
    assert np.allclose(xyz[1], [(620 - CX) / FX * 2, (40 - CY) / FY * 2, 2.0])
    assert conf.tolist() == [1.0, 0.9]


def test_lift_prefers_the_foreground_and_pushes_behind_the_surface() -> None:
    depth = np.full((480, 640), 3.0)
    depth[235:246, 315:321] = 1.5  # an arm in front of a wall, covering part of the window
    xyz, _ = lift_landmarks([[320.0, 240.0]], [1.0], depth, FX, FY, CX, CY, surface_offset=0.02)
    assert np.isclose(xyz[0, 2], 1.52)


def test_lift_invalid_depth_or_outside_image_gives_zero_confidence() -> None:
    depth = np.zeros((480, 640))
    depth[:, 600:] = np.nan
    xyz, conf = lift_landmarks(
        [[100.0, 100.0], [700.0, 10.0], [620.0, 10.0]], [1, 1, 1], depth, FX, FY, CX, CY
    )
    assert conf.tolist() == [0.0, 0.0, 0.0]
    assert np.all(np.isnan(xyz))


def test_only_pixels_on_the_person_mask_are_read() -> None:
    depth = np.full((480, 640), 3.0)  # the wall behind
    depth[:, :320] = 1.5  # the person, left half
    mask = np.zeros((480, 640), dtype=np.float32)
    mask[:, :320] = 1.0
    px = [[320.0, 240.0]]  # on the silhouette's edge: most of the window is wall
    plain = lift(px, [1.0], depth, FX, FY, CX, CY, percentile=50.0, surface_offset=0.0)
    masked = lift(px, [1.0], depth, FX, FY, CX, CY, mask=mask, percentile=50.0, surface_offset=0.0)
    assert plain.window_depth[0] == 3.0 and masked.window_depth[0] == 1.5
    # A bool mask works the same; a mask of the wrong shape is an input error.
    assert lift(px, [1.0], depth, FX, FY, CX, CY, mask=mask > 0.5, percentile=50.0).window_depth[0] == 1.5
    with pytest.raises(InputError, match="mask"):
        lift(px, [1.0], depth, FX, FY, CX, CY, mask=mask[:10])


WRIST, INDEX, PINKY = 0, 1, 2
HAND_LIMBS = [(WRIST, INDEX, 0.14), (WRIST, PINKY, 0.14), (INDEX, PINKY, 0.12)]


def test_a_landmark_whose_depth_disagrees_with_its_limb_is_rejected_and_repaired() -> None:
    depth = np.full((480, 640), 2.0)
    depth[240:262, 327:346] = 2.16  # the pinky's window reads the sofa behind the hand
    px = np.array([[300.0, 240.0], [322.0, 252.0], [330.0, 252.0]])
    out = lift(px, np.ones(3), depth, FX, FY, CX, CY, limbs=HAND_LIMBS, surface_offset=0.0)
    assert out.rejected.tolist() == [False, False, True]
    assert out.repaired.tolist() == [False, False, True]
    assert out.window_depth[PINKY] == pytest.approx(2.16)
    assert out.positions[PINKY, 2] == pytest.approx(2.0)  # the wrist's and index's depth
    assert out.confidence.tolist() == [1.0, 1.0, 1.0]
    # Without repair it is dropped; without the check it keeps the sofa's depth.
    dropped = lift(px, np.ones(3), depth, FX, FY, CX, CY, limbs=HAND_LIMBS, repair=False)
    assert dropped.confidence[PINKY] == 0.0 and np.isnan(dropped.positions[PINKY]).all()
    unchecked = lift(px, np.ones(3), depth, FX, FY, CX, CY, limbs=None, surface_offset=0.0)
    assert unchecked.positions[PINKY, 2] == pytest.approx(2.16)


def test_a_plausible_limb_passes_and_ties_reject_the_farther_landmark() -> None:
    depth = np.full((480, 640), 2.0)
    depth[:, 310:] = 2.08  # a hand tilted away: 8 cm deeper over 7 cm across
    px = np.array([[300.0, 240.0], [320.0, 240.0]])
    out = lift(px, np.ones(2), depth, FX, FY, CX, CY, limbs=[(0, 1, 0.14)])
    assert not out.rejected.any()
    depth[:, 310:] = 2.3  # two landmarks, one pair, impossible: the farther one is background
    out = lift(px, np.ones(2), depth, FX, FY, CX, CY, limbs=[(0, 1, 0.14)])
    assert out.rejected.tolist() == [False, True]


def test_a_landmark_without_depth_on_the_mask_takes_its_neighbours() -> None:
    depth = np.full((480, 640), 2.0)
    mask = np.ones((480, 640), dtype=bool)
    mask[230:251, 320:341] = False  # the index finger lies off the (coarse) mask
    px = np.array([[300.0, 240.0], [330.0, 240.0]])
    out = lift(px, np.ones(2), depth, FX, FY, CX, CY, mask=mask, limbs=[(0, 1, 0.14)], surface_offset=0.0)
    assert np.isnan(out.window_depth[1]) and out.repaired[1] and not out.rejected[1]
    assert out.positions[1, 2] == pytest.approx(2.0)
    alone = lift(px, np.ones(2), depth, FX, FY, CX, CY, mask=mask, limbs=None)
    assert alone.confidence[1] == 0.0


def test_auto_limbs_are_mediapipes_for_33_landmarks() -> None:
    assert len(LANDMARK_NAMES) == 33
    names = {(LANDMARK_NAMES[a], LANDMARK_NAMES[b]) for a, b, _ in MEDIAPIPE_LIMBS}
    assert ("right_wrist", "right_pinky") in names and ("left_hip", "left_knee") in names
    depth = np.full((480, 640), 2.0)
    px = np.tile([[320.0, 240.0]], (33, 1))
    px[LANDMARK_NAMES.index("right_pinky")] = [100.0, 100.0]
    depth[90:111, 90:111] = 2.5
    auto = lift(px, np.ones(33), depth, FX, FY, CX, CY)
    assert np.flatnonzero(auto.rejected).tolist() == [LANDMARK_NAMES.index("right_pinky")]
    assert not lift(px[:5], np.ones(5), depth, FX, FY, CX, CY).rejected.any()  # no topology for 5


def test_lift_bad_shapes_and_parameters() -> None:
    with pytest.raises(InputError, match="pixels"):
        lift_landmarks([1.0, 2.0], [1.0], np.zeros((4, 4)), FX, FY, CX, CY)
    with pytest.raises(InputError, match="confidences"):
        lift_landmarks([[1.0, 2.0]], [1.0, 1.0], np.zeros((4, 4)), FX, FY, CX, CY)
    with pytest.raises(InputError, match="window"):
        lift_landmarks([[1.0, 2.0]], [1.0], np.zeros((4, 4)), FX, FY, CX, CY, window=-1)
    with pytest.raises(InputError, match="percentile"):
        lift_landmarks([[1.0, 2.0]], [1.0], np.zeros((4, 4)), FX, FY, CX, CY, percentile=101)
    with pytest.raises(InputError, match="limbs"):
        lift_landmarks([[1.0, 2.0]], [1.0], np.ones((4, 4)), FX, FY, CX, CY, limbs=[(0, 0, -1.0)])


def _real_frame(i: int):  # type: ignore[no-untyped-def]
    if not (FRAMES.is_dir() and MODEL.is_file()):
        pytest.skip("../shared/data/rgbd-pointing or ../shared/models/pose_landmarker_full.task not found")
    pytest.importorskip("mediapipe")
    cv2 = pytest.importorskip("cv2")
    from deixis.pose.mediapipe import MediaPipePose

    # As the RGB-D pipeline sees it: tracked (video mode) from the first frame, 5 frames a second.
    with MediaPipePose(MODEL, masks=True, video=True) as pose:
        for j in range(i + 1):
            image = cv2.imread(str(FRAMES / "color" / f"{j:05d}.png"))[:, :, ::-1].copy()
            (person,) = pose.detect(image, timestamp_ms=200 * j)
    depth = cv2.imread(str(FRAMES / "depth" / f"{i:05d}.png"), cv2.IMREAD_UNCHANGED) / 1000.0
    return person, depth


def test_real_frame_9_the_pinky_on_the_sofa_is_rejected() -> None:
    from deixis.perception.intrinsics import load_intrinsics

    k = load_intrinsics(FRAMES / "cam_params_realsense.json") if FRAMES.is_dir() else None
    person, depth = _real_frame(9)
    assert k is not None and person.mask is not None
    pinky, wrist = LANDMARK_NAMES.index("right_pinky"), LANDMARK_NAMES.index("right_wrist")
    index = LANDMARK_NAMES.index("right_index")
    plain = lift(person.pixels, person.confidence, depth, k.fx, k.fy, k.cx, k.cy, limbs=None)
    # The pinky's window reads the sofa, about 15 cm behind the wrist (2153 mm against 1995 mm).
    assert plain.window_depth[pinky] - plain.window_depth[wrist] > 0.10
    out = lift(person.pixels, person.confidence, depth, k.fx, k.fy, k.cx, k.cy, mask=person.mask)
    assert out.rejected[pinky] and not out.rejected[wrist] and not out.rejected[index]
    assert abs(out.positions[pinky, 2] - out.positions[wrist, 2]) < 0.03
    # The hand centre (mean of wrist, index and pinky) no longer jumps behind the wrist.
    hand_plain = plain.positions[[wrist, index, pinky], 2].mean()
    hand = out.positions[[wrist, index, pinky], 2].mean()
    assert hand_plain - out.positions[wrist, 2] > 0.04 and abs(hand - out.positions[wrist, 2]) < 0.02


def test_mediapipe_masks_outlive_their_result() -> None:
    """The masks are copies: MediaPipe frees the buffer numpy_view() points into with each result."""
    if not (FRAMES.is_dir() and MODEL.is_file()):
        pytest.skip("../shared/data/rgbd-pointing or ../shared/models/pose_landmarker_full.task not found")
    pytest.importorskip("mediapipe")
    cv2 = pytest.importorskip("cv2")
    from deixis.pose.mediapipe import MediaPipePose

    masks = []
    with MediaPipePose(MODEL, masks=True, video=True) as pose:
        for i in range(12):
            image = cv2.imread(str(FRAMES / "color" / f"{i:05d}.png"))[:, :, ::-1].copy()
            masks.append(pose.detect(image, timestamp_ms=200 * i)[0].mask)
    for m in masks:
        assert m is not None and m.dtype == np.float32
        assert np.isfinite(m).all() and float(m.min()) >= 0.0 and float(m.max()) <= 1.0
