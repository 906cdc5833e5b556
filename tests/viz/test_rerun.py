import numpy as np
import pytest

from deixis.model import AngularErrorModel
from deixis.perception.intrinsics import Intrinsics
from deixis.perception.segment import segment_depth
from deixis.resolve import resolve
from deixis.rgbd.pipeline import FrameResult
from deixis.sim.people import SyntheticPerson
from deixis.sim.render import render, robot_camera, tabletop_scene

pytest.importorskip("rerun")


def frame_result():
    frame = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    scene = segment_depth(frame.depth, frame.intrinsics, rng=0)
    w2c = frame.world2camera
    pose = SyntheticPerson(position=(1.7, 0.0, 0.0), facing=(-1.0, 0.0, 0.0)).point_at(frame.objects[0].base)
    pose = pose.transformed(w2c[:3, :3], w2c[:3, 3])
    res = resolve(AngularErrorModel.from_preset("NI-Elbow-Hand/T2"), pose, scene.to_candidates(), arm="right")
    return frame, FrameResult(0.1, "00000", scene, pose, None, instant=res, up=scene.plane.normal)


def test_rerun_recording_is_written_whole(tmp_path):
    from deixis.viz.rerun import RerunLogger

    frame, result = frame_result()
    path = tmp_path / "out" / "run.rrd"
    with RerunLogger(path, frame.intrinsics) as log:
        log.log(result, frame.color, frame.depth)
        log.log(FrameResult(0.2, "00001", None, None, None))
    assert path.stat().st_size > 10_000
    assert not list(path.parent.glob(".*.tmp"))


def test_rerun_recording_is_not_left_half_written_on_error(tmp_path):
    from deixis.viz.rerun import RerunLogger

    path = tmp_path / "run.rrd"
    k = Intrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)
    with pytest.raises(RuntimeError), RerunLogger(path, k) as log:
        log.log(FrameResult(0.0, "a", None, None, np.zeros((0, 2))))
        raise RuntimeError("boom")
    assert not path.exists()
    assert not list(tmp_path.glob(".*.tmp"))
