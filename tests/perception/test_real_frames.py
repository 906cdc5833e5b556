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
