"""The node's camera input over DDS, in-process: a rendered table seen by a camera, skeletons from TF.

The camera gives the objects (``skeleton="tf"``: the RGB-D pipeline without a pose model), in its
optical frame; a static transform places the camera in the skeletons' frame; a synthetic person
points at one of the cans as TF. Malformed camera messages are rejected and counted, and the node
goes on.
"""

from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds", reason="cyclonedds (the 'ros' extra) is not installed")

import math
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from deixis.gesture.synthetic import pointing_script, scripted_stream
from deixis.model import load_model
from deixis.perception.intrinsics import KINECT_V1
from deixis.resolve.decide import ResolverConfig
from deixis.ros.camera import CameraConfig, encode_camera_info, encode_image
from deixis.ros.node import NodeConfig, PointingNode
from deixis.ros.tools import CameraPublisher, StaticTFPublisher, TFPublisher
from deixis.sim.people import SyntheticPerson
from deixis.sim.render import render, robot_camera, tabletop_scene

OPTICAL = "camera_color_optical_frame"
SCENE = tabletop_scene(0.3)
CAMERA2WORLD = robot_camera()


@pytest.fixture(scope="module")
def frame() -> Any:
    return render(SCENE, CAMERA2WORLD, KINECT_V1, supersample=1, rng=0)


def _node(domain: int, warnings: list[str] | None = None) -> PointingNode:
    def on_publish(role: str, payload: Any) -> None:
        if role == "error" and warnings is not None:
            warnings.append(payload)

    return PointingNode(
        load_model("NI-Head-Hand"),
        config=NodeConfig(domain=domain, tracker="deixis"),
        resolver=ResolverConfig(correction=False),
        camera=CameraConfig(skeleton="tf", sensor="kinect"),
        on_publish=on_publish,
    )


def _until(node: PointingNode, done: Callable[[], bool], limit: float = 60.0) -> list[dict[str, Any]]:
    published: list[dict[str, Any]] = []
    deadline = time.monotonic() + limit
    while not done() and time.monotonic() < deadline:
        published += node.spin_once(0.1)
    assert done(), (node.stats, node.rejected, list(node.errors))
    return published


def _play(node: PointingNode, pub: TFPublisher, stream: Any) -> Iterator[list[dict[str, Any]]]:
    for f in stream.frames():
        pub.publish(f.time, f.people, stream.frame)
        yield node.spin_once(0.02)


def test_the_cameras_objects_are_what_a_tf_skeleton_points_at(domain: int, frame: Any) -> None:
    can_b = SCENE.objects[1].center  # on the person's left
    stream, _ = scripted_stream(
        pointing_script(can_b, arm="left", before=0.5, move=0.4, hold=1.0, after=0.3),
        person=SyntheticPerson(position=(-0.6, 0.0, 0.0)),
        rate=30,
        start=time.time(),
        noise=0.002,
        rng=0,
    )
    q = Rotation.from_matrix(CAMERA2WORLD[:3, :3]).as_quat()
    with (
        _node(domain) as node,
        CameraPublisher(domain, frame_id=OPTICAL) as camera,
        StaticTFPublisher(domain) as static,
        TFPublisher(domain, names="deixis") as pub,
    ):
        assert camera.wait_for_subscribers(15.0) and static.wait_for_subscribers(15.0)
        assert pub.wait_for_subscribers(15.0)
        static.publish("world", OPTICAL, CAMERA2WORLD[:3, 3], q)
        _until(node, lambda: node.camera_ready and node.stats["tf_static_messages"] >= 1)
        camera.publish(time.time_ns(), frame.color, frame.depth, KINECT_V1)
        _until(node, lambda: node.stats["objects_updates"] == 1)
        assert node.session.candidates_frame == OPTICAL and node.candidates is not None
        published = [p for ps in _play(node, pub, stream) for p in ps]
    assert node.stats["camera_frames"] == 1 and node.stats["camera_dropped"] == 0
    (payload,) = published
    assert (payload["arm"], payload["decision"]) == ("left", "unique")
    best = next(c for c in payload["candidates"] if c["id"] == payload["target"])
    # The object's point, from the camera's optical frame into the skeletons' frame, lies on can B.
    assert np.linalg.norm(np.asarray(best["position"])[:2] - np.asarray(can_b)[:2]) < 0.06
    assert node.stats["bad_messages"] == 0


def _image(stamp: int, frame_id: str, encoding: str, h: int, w: int, step: int, data: bytes) -> bytes:
    """An Image as rosbags serialises it, with whatever fields are given (consistent CDR, any values)."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    t = store.types
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id=frame_id
    )
    msg = t["sensor_msgs/msg/Image"](
        header=header, height=h, width=w, encoding=encoding, is_bigendian=0, step=step,
        data=np.frombuffer(data, dtype=np.uint8),
    )  # fmt: skip
    return bytes(store.serialize_cdr(msg, "sensor_msgs/msg/Image"))


def test_no_camera_message_stops_the_node(domain: int, frame: Any) -> None:
    warnings: list[str] = []
    k = KINECT_V1
    t = time.time_ns()
    h, w = k.height, k.width
    rgb, depth = frame.color.tobytes(), frame.depth.tobytes()
    with _node(domain, warnings) as node, CameraPublisher(domain, frame_id=OPTICAL) as camera:
        assert camera.wait_for_subscribers(15.0)
        _until(node, lambda: node.camera_ready)
        # CameraInfo: a NaN in k (the first of its 9 doubles, after the 5 of d); a frame id not UTF-8.
        info = bytearray(encode_camera_info(t, OPTICAL, k))
        at = bytes(info).index(np.float64(k.fx).tobytes())
        info[at : at + 8] = np.float64(math.nan).tobytes()
        camera.write("info", bytes(info))
        camera.write(
            "info", encode_camera_info(t, OPTICAL, k).replace(b"camera_color", b"camera\xff\xfeolor")
        )
        _until(node, lambda: node.stats["camera_infos"] == 2)
        assert node.rejected["camera"] == {"invalid": 1, "undecodable": 1}
        # Images before any good camera info: paired, not processed.
        camera.write("color", encode_image(t, OPTICAL, "rgb8", frame.color))
        camera.write("depth", encode_image(t, OPTICAL, "16UC1", frame.depth))
        _until(node, lambda: node.stats["camera_no_info"] == 1)
        camera.publish_info(t, k)
        _until(node, lambda: node.stats["camera_infos"] == 3)
        # Bad images, each with a good partner of the same stamp.
        bad = [
            ("color", lambda s: _image(s, OPTICAL, "yuv422", h, w, 3 * w, rgb)),
            (
                "color",
                lambda s: _image(s, OPTICAL, "rgb8", h, w // 2, 3 * w // 2, rgb),
            ),  # not the camera's size
            ("depth", lambda s: _image(s, "camera_depth_frame", "16UC1", h, w, 2 * w, depth)),  # not aligned
            ("depth", lambda s: _image(s, OPTICAL, "16UC1", h, w, 4 * w, depth)),  # data < height x step
            ("color", lambda s: _image(s, OPTICAL, "rgb8", h, w, w, rgb)),  # step < a row
            ("color", lambda s: _image(s, OPTICAL, "rgb8", 100_000, 100_000, 300_000, rgb)),  # huge
        ]
        for i, (role, make) in enumerate(bad):
            stamp = t + (i + 1) * 10**9
            camera.write(role, make(stamp))  # type: ignore[arg-type]
            if role == "color":
                camera.write("depth", _image(stamp, OPTICAL, "16UC1", h, w, 2 * w, depth))
            else:
                camera.write("color", _image(stamp, OPTICAL, "rgb8", h, w, 3 * w, rgb))
            # One at a time: the readers keep the last 5 samples, as ROS 2's sensor data QoS does.
            _until(node, lambda i=i: sum(node.rejected["camera"].values()) == 2 + i + 1)
        # And a good pair: the objects come.
        camera.publish(t + 10 * 10**9, frame.color, frame.depth, k)
        _until(node, lambda: node.stats["objects_updates"] == 1)
    assert node.rejected["camera"] == {"invalid": 1 + len(bad), "undecodable": 1}
    assert node.stats["bad_messages"] == 2 + len(bad) and node.stats["camera_frames"] == 1
    text = "\n".join(node.errors)
    for needle in ("9 finite numbers", "not UTF-8", "not one of rgb8", "must be one size", "aligned",
                   "shorter than height x step", "shorter than a row", "more than 67108864"):  # fmt: skip
        assert needle in text, needle
    assert warnings and all(len(w) <= 400 and "\n" not in w for w in warnings)


def test_an_organised_cloud_gives_the_objects_the_images_give(domain: int, frame: Any) -> None:
    found = {}
    for kind in ("images", "cloud"):
        cloud = "/camera/depth/color/points" if kind == "cloud" else None
        node = PointingNode(
            load_model("NI-Head-Hand"),
            config=NodeConfig(domain=domain, tracker="deixis"),
            camera=CameraConfig(skeleton="tf", sensor="kinect", cloud_topic=cloud),
        )
        with node, CameraPublisher(domain, frame_id=OPTICAL, cloud_topic=cloud) as camera:
            assert camera.wait_for_subscribers(15.0)
            _until(node, lambda node=node: node.camera_ready)
            camera.publish(time.time_ns(), frame.color, frame.depth, KINECT_V1)
            _until(node, lambda node=node: node.stats["objects_updates"] == 1)
            cands = node.candidates
            assert cands is not None and node.session.candidates_frame == OPTICAL
            found[kind] = {i: cands.object_points(n).mean(axis=0) for n, i in enumerate(cands.ids)}
            assert node.stats["bad_messages"] == 0
    assert found["images"].keys() == found["cloud"].keys() and len(found["cloud"]) == 2
    for i, centroid in found["images"].items():
        np.testing.assert_allclose(found["cloud"][i], centroid, atol=2e-3)


def test_a_bad_cloud_is_rejected_and_counted(domain: int, frame: Any) -> None:
    from deixis.ros.camera import encode_point_cloud

    topic = "/camera/depth/color/points"
    node = PointingNode(
        load_model("NI-Head-Hand"),
        config=NodeConfig(domain=domain, tracker="deixis"),
        camera=CameraConfig(skeleton="tf", sensor="kinect", cloud_topic=topic),
    )
    flat = np.zeros((4, 5, 3))  # z = 0 everywhere: no point has a depth
    with node, CameraPublisher(domain, frame_id=OPTICAL, cloud_topic=topic) as camera:
        assert camera.wait_for_subscribers(15.0)
        _until(node, lambda: node.camera_ready)
        camera.write("cloud", encode_point_cloud(time.time_ns(), OPTICAL, flat))
        _until(node, lambda: sum(node.rejected.get("camera", {}).values()) == 1)  # one at a time: keep-latest
        camera.write(
            "cloud", encode_point_cloud(time.time_ns(), OPTICAL, flat).replace(b"z\x00", b"w\x00", 1)
        )
        _until(node, lambda: sum(node.rejected.get("camera", {}).values()) == 2)
        camera.publish(time.time_ns(), frame.color, frame.depth, KINECT_V1)
        _until(node, lambda: node.stats["objects_updates"] == 1)
    assert node.rejected["camera"] == {"invalid": 2} and node.stats["camera_frames"] == 1
    assert any("too few" in e for e in node.errors) and any("fields x, y and z" in e for e in node.errors)
