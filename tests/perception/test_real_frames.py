"""The 76 real RGB-D frames (MIT, ../shared/data/rgbd-pointing): floor and the four objects on it.

Skipped when the shared data is absent. The four objects (laptop, bananas, cup, bowl) sit in fixed
image regions (the camera and the objects do not move; the person on the sofa does); an object is
found when a segment's pixel box centre falls in its region.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from deixis.perception.cloud import read_depth
from deixis.perception.intrinsics import load_intrinsics
from deixis.perception.segment import SceneSegmenter, preset

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "rgbd-pointing"

#: Pixel regions (u0, v0, u1, v1) of the objects, read off frame 0's colour image.
REGIONS = {
    "laptop": (100, 347, 236, 474),
    "bananas": (305, 413, 382, 471),
    "cup": (435, 378, 467, 425),
    "bowl": (463, 308, 548, 365),
}
#: Plausible sizes: (smallest, largest) of the larger in-plane side and of the height, metres.
SIZES = {
    "laptop": ((0.25, 0.65), (0.12, 0.35)),
    "bananas": ((0.12, 0.35), (0.04, 0.12)),
    "cup": ((0.06, 0.25), (0.06, 0.15)),
    "bowl": ((0.2, 0.45), (0.07, 0.16)),
}


def _match(bbox: tuple[int, int, int, int]) -> str | None:
    cu, cv = (bbox[0] + bbox[2]) / 2, (bbox[1] + bbox[3]) / 2
    for name, (u0, v0, u1, v1) in REGIONS.items():
        if u0 - 10 <= cu <= u1 + 10 and v0 - 10 <= cv <= v1 + 10:
            return name
    return None


@pytest.mark.shared
def test_floor_and_four_objects_in_every_frame() -> None:
    if not (DATA / "depth").is_dir():
        pytest.skip(f"../shared/data/rgbd-pointing not found: {DATA}")
    intrinsics = load_intrinsics(DATA / "cam_params_realsense.json")
    segmenter = SceneSegmenter(intrinsics, preset("realsense"), rng=0)
    frames = sorted((DATA / "depth").glob("*.png"))
    assert len(frames) == 76
    exact = 0
    for path in frames:
        scene = segmenter.segment(read_depth(path))
        # The floor: roughly level in the camera frame (which is pitched down), 1 m below the camera.
        assert scene.plane is not None
        assert scene.plane.normal @ np.array([0.0, -1.0, 0.0]) > np.cos(np.deg2rad(30)), path.name
        assert 0.8 < scene.plane.offset < 1.2, path.name
        found: dict[str, int] = {}
        for obj in scene.objects:
            assert obj.bbox is not None
            name = _match(obj.bbox)
            if name is None:
                continue
            found[name] = found.get(name, 0) + 1
            (w_lo, w_hi), (h_lo, h_hi) = SIZES[name]
            assert w_lo <= max(obj.extent[:2]) <= w_hi, (path.name, name, obj.extent)
            assert h_lo <= obj.height <= h_hi, (path.name, name, obj.height)
        assert set(found) == set(REGIONS), (path.name, found)
        # The seated person (merged with the sofa) is rejected, never an object.
        assert any("too" in r.reason for r in scene.rejected), path.name
        exact += all(v == 1 for v in found.values()) and len(scene) <= 5
    assert exact >= 0.9 * len(frames)


@pytest.mark.shared
def test_the_block_refit_gives_the_full_sweeps_plane_and_objects(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every real frame's fresh plane: its second refit sweeps only the blocks near the hypothesis.

    Against the same frames with that refit forced over the whole cloud: the same objects, point for
    point, and planes within 1e-11 (the sums come in another order); and the blocks skipped are a real
    share of each frame (docs/PERCEPTION.md, Plane search).
    """
    if not (DATA / "depth").is_dir():
        pytest.skip(f"../shared/data/rgbd-pointing not found: {DATA}")
    from deixis.perception import kernels, planes

    intrinsics = load_intrinsics(DATA / "cam_params_realsense.json")
    frames = sorted((DATA / "depth").glob("*.png"))
    swept: list[float] = []
    blocks_refit = kernels.plane_moments_blocks

    def spy(*args: object) -> int:
        swept.append(float(np.mean(args[-1])))  # the share of blocks marked near
        return int(blocks_refit(*args))

    def scenes() -> list:
        return [
            SceneSegmenter(intrinsics, preset("realsense"), track=False, rng=0).segment(read_depth(p))
            for p in frames
        ]

    with monkeypatch.context() as m:
        m.setattr(kernels, "plane_moments_blocks", spy)
        by_blocks = scenes()
    assert len(swept) == len(frames)  # every frame's refit stayed within the band
    monkeypatch.setattr(planes, "_BAND_OFFSET", -1.0)  # no plane is within reach: the full sweep
    for path, a, b in zip(frames, by_blocks, scenes(), strict=True):
        assert a.plane is not None and b.plane is not None
        assert abs(a.plane.offset - b.plane.offset) <= 1e-11, path.name
        assert np.max(np.abs(a.plane.normal - b.plane.normal)) <= 1e-11, path.name
        assert np.array_equal(a.points, b.points) and np.array_equal(a.offsets, b.offsets), path.name
        assert np.array_equal(a.centroids, b.centroids), path.name
    assert max(swept) < 0.75, max(swept)
    print(f"blocks swept by the second refit: {min(swept):.0%}-{max(swept):.0%} of a frame")
