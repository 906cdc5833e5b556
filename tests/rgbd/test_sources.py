import json

import numpy as np
import pytest

from deixis.errors import DataFormatError
from deixis.perception.cloud import write_color, write_depth
from deixis.perception.intrinsics import Intrinsics
from deixis.rgbd.sources import open_rgbd

K = {"fx": 100.0, "fy": 100.0, "cx": 16.0, "cy": 12.0, "width": 32, "height": 24}


def make_folder(tmp_path, n=3, times=None):
    (tmp_path / "color").mkdir()
    (tmp_path / "depth").mkdir()
    for i in range(n):
        write_color(tmp_path / "color" / f"{i:05d}.png", np.full((24, 32, 3), 10 * i, np.uint8))
        write_depth(tmp_path / "depth" / f"{i:05d}.png", np.full((24, 32), 1000 + i, np.uint16))
    (tmp_path / "camera.json").write_text(json.dumps(K))
    if times is not None:
        (tmp_path / "times.csv").write_text(
            "name,t\n" + "".join(f"{i:05d},{t}\n" for i, t in enumerate(times))
        )
    return tmp_path


def test_folder_frames_in_order_with_fps(tmp_path):
    src = open_rgbd(make_folder(tmp_path), fps=10)
    assert src.intrinsics == Intrinsics(**K) and src.n_frames == 3
    frames = list(src.frames)
    assert [f.name for f in frames] == ["00000", "00001", "00002"]
    assert np.allclose([f.time for f in frames], [0.0, 0.1, 0.2])
    assert frames[2].depth.dtype == np.uint16 and frames[2].depth[0, 0] == 1002
    assert frames[1].color.shape == (24, 32, 3)


def test_folder_times_csv(tmp_path):
    frames = list(open_rgbd(make_folder(tmp_path, times=[0.5, 0.7, 1.5])).frames)
    assert [f.time for f in frames] == [0.5, 0.7, 1.5]


def test_folder_bad_inputs(tmp_path):
    with pytest.raises(DataFormatError, match="no such file"):
        open_rgbd(tmp_path / "nope")
    with pytest.raises(DataFormatError, match="color/ and depth/"):
        open_rgbd(tmp_path)
    folder = make_folder(tmp_path / "a" if (tmp_path / "a").mkdir() is None else tmp_path)
    (folder / "depth" / "00001.png").unlink()
    with pytest.raises(DataFormatError, match="no depth image for colour frame '00001'"):
        open_rgbd(folder)


def test_folder_non_increasing_times(tmp_path):
    src = open_rgbd(make_folder(tmp_path, times=[0.5, 0.4, 1.0]))
    with pytest.raises(DataFormatError, match="not increasing"):
        list(src.frames)


def test_folder_needs_one_intrinsics_file(tmp_path):
    folder = make_folder(tmp_path)
    (folder / "other.json").write_text("{}")
    with pytest.raises(DataFormatError, match="exactly one intrinsics JSON"):
        open_rgbd(folder)


def write_rgbd_bag(path, storage="sqlite3", n=3, depth_encoding="16UC1"):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    t = store.types
    image_t, info_t, header_t, time_t = (
        t["sensor_msgs/msg/Image"],
        t["sensor_msgs/msg/CameraInfo"],
        t["std_msgs/msg/Header"],
        t["builtin_interfaces/msg/Time"],
    )
    roi_t = t["sensor_msgs/msg/RegionOfInterest"]
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    with Writer(path, version=8, storage_plugin=plugin) as w:
        c_img = w.add_connection("/camera/color/image_raw", "sensor_msgs/msg/Image", typestore=store)
        c_dep = w.add_connection(
            "/camera/aligned_depth_to_color/image_raw", "sensor_msgs/msg/Image", typestore=store
        )
        c_inf = w.add_connection("/camera/color/camera_info", "sensor_msgs/msg/CameraInfo", typestore=store)
        for i in range(n):
            ns = 1_000_000_000 + i * 100_000_000
            header = header_t(
                stamp=time_t(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="camera_color_optical_frame"
            )
            bgr = np.zeros((24, 32, 3), np.uint8)
            bgr[..., 2] = 200  # red in BGR order
            color = image_t(header=header, height=24, width=32, encoding="bgr8", is_bigendian=0, step=96,
                            data=bgr.reshape(-1))  # fmt: skip
            if depth_encoding == "16UC1":
                d = np.full((24, 32), 1500 + i, np.uint16)
                step = 64
            else:
                d = np.full((24, 32), 1.5 + i / 1000, np.float32)
                step = 128
            depth = image_t(header=header, height=24, width=32, encoding=depth_encoding, is_bigendian=0,
                            step=step, data=d.view(np.uint8).reshape(-1))  # fmt: skip
            k = np.array([100.0, 0, 16, 0, 100.0, 12, 0, 0, 1])
            info = info_t(header=header, height=24, width=32, distortion_model="plumb_bob", d=np.zeros(5),
                          k=k, r=np.eye(3).reshape(-1), p=np.zeros(12), binning_x=0, binning_y=0,
                          roi=roi_t(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))  # fmt: skip
            w.write(c_img, ns, store.serialize_cdr(color, "sensor_msgs/msg/Image"))
            w.write(c_dep, ns + 1_000_000, store.serialize_cdr(depth, "sensor_msgs/msg/Image"))
            w.write(c_inf, ns, store.serialize_cdr(info, "sensor_msgs/msg/CameraInfo"))


@pytest.mark.parametrize(("storage", "encoding"), [("sqlite3", "16UC1"), ("mcap", "32FC1")])
def test_ros2_bag_images(tmp_path, storage, encoding):
    bag = tmp_path / "rec"
    write_rgbd_bag(bag, storage=storage, depth_encoding=encoding)
    src = open_rgbd(bag)
    assert src.intrinsics.fx == 100.0 and src.intrinsics.shape == (24, 32)
    frames = list(src.frames)
    assert len(frames) == 3
    assert np.allclose([f.time for f in frames], [0.0, 0.1, 0.2], atol=2e-3)
    assert tuple(frames[0].color[0, 0]) == (200, 0, 0)  # converted to RGB
    if encoding == "16UC1":
        assert frames[1].depth.dtype == np.uint16 and frames[1].depth[0, 0] == 1501
    else:
        assert frames[1].depth.dtype == np.float32 and np.isclose(frames[1].depth[0, 0], 1.501)


def test_bag_topic_errors(tmp_path):
    bag = tmp_path / "rec"
    write_rgbd_bag(bag)
    with pytest.raises(DataFormatError, match="no Image topic '/nope'"):
        open_rgbd(bag, color_topic="/nope")
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(b"not a bag at all")
    with pytest.raises(DataFormatError, match="not a readable ROS bag"):
        open_rgbd(broken)


# -- hostile folders (issue 8) ------------------------------------------------------------------------------
def test_binary_or_folder_times_csv(tmp_path):
    # Before: UnicodeDecodeError and IsADirectoryError from inside open().
    folder = make_folder(tmp_path)
    (folder / "times.csv").write_bytes(b"name,t\n\xff\xfe\x00\x01")
    with pytest.raises(DataFormatError, match=r"times\.csv: not UTF-8 text"):
        open_rgbd(folder)
    (folder / "times.csv").unlink()
    (folder / "times.csv").mkdir()
    with pytest.raises(DataFormatError, match=r"times\.csv: is a folder"):
        open_rgbd(folder)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("name,t\n00000,0_5\n", "line 2: t is not a number: '0_5'"),
        ("name,t\n00000,1e400\n", "line 2: t is not a number"),
        ("name,t\n00000,nan\n", "line 2: t must be a finite number"),
        ("name,t\n00000,1\n00000,2\n", "line 3: frame '00000' appears twice"),
        ("name,t\n00000\n", "line 2: expected name,t"),
        ("\ufeffname,t\n00000,0.5\n00001,0.6\n00002,0.7\n", None),  # a byte-order mark is fine
    ],
)
def test_times_csv_cells(tmp_path, text, match):
    folder = make_folder(tmp_path)
    (folder / "times.csv").write_text(text, encoding="utf-8")
    if match is None:
        assert [f.time for f in open_rgbd(folder).frames] == [0.5, 0.6, 0.7]
        return
    with pytest.raises(DataFormatError, match=match):
        open_rgbd(folder)


def test_a_damaged_depth_png(tmp_path):
    folder = make_folder(tmp_path)
    png = folder / "depth" / "00001.png"
    data = bytearray(png.read_bytes())
    data[len(data) // 2] ^= 0x01  # inside the image data: its CRC no longer matches
    png.write_bytes(bytes(data))
    frames = open_rgbd(folder).frames
    next(frames)
    with pytest.raises(DataFormatError, match=r"00001\.png: damaged PNG \(chunk b'IDAT' .* fails its CRC\)"):
        next(frames)


def test_a_png_of_the_wrong_size_is_refused_before_decoding(tmp_path):
    folder = make_folder(tmp_path)
    write_depth(folder / "depth" / "00000.png", np.zeros((2, 3), np.uint16))
    with pytest.raises(DataFormatError, match="depth image is 3x2, expected 32x24"):
        list(open_rgbd(folder).frames)


def test_an_intrinsics_json_with_a_nan_size(tmp_path):
    folder = make_folder(tmp_path)
    (folder / "camera.json").write_text(json.dumps(K).replace("32", "NaN"))
    with pytest.raises(DataFormatError, match=r"camera\.json: intrinsics width must be a whole number"):
        open_rgbd(folder)


def test_mutated_folders_are_read_or_refused(tmp_path):
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from strategies import mutated, read_or_refuse

    folder = make_folder(tmp_path, n=2, times=[0.5, 0.6])
    files = [folder / "times.csv", folder / "camera.json", folder / "depth" / "00001.png"]
    originals = {f: f.read_bytes() for f in files}

    @settings(max_examples=60, deadline=None)
    @given(which=st.sampled_from(files), data=st.data())
    def check(which, data):
        for f, content in originals.items():
            f.write_bytes(content)
        which.write_bytes(data.draw(mutated(originals[which])))
        read_or_refuse(lambda p: list(open_rgbd(p).frames), folder)

    check()


def test_without_times_csv_times_follow_the_frame_numbers_and_the_rate_is_said(tmp_path):
    folder = make_folder(tmp_path, n=4)
    for sub in ("color", "depth"):
        (folder / sub / "00002.png").unlink()  # a frame lost: later times must not shift
    src = open_rgbd(folder, fps=5)
    assert [(f.name, f.time) for f in src.frames] == [("00000", 0.0), ("00001", 0.2), ("00003", 0.6)]
    assert any("no times.csv: frames taken 0.2 s apart (--fps 5)" in n for n in src.notes)
    assert any("1 frame number(s) missing" in n for n in src.notes)
    default = open_rgbd(folder)
    assert any("(the default, --fps 30)" in n for n in default.notes)
    (tmp_path / "t").mkdir()
    assert open_rgbd(make_folder(tmp_path / "t", times=[0.5, 0.7, 1.5])).notes == ()


def test_names_that_are_not_numbers_take_their_order(tmp_path):
    folder = make_folder(tmp_path, n=2)
    for sub in ("color", "depth"):
        (folder / sub / "00001.png").rename(folder / sub / "b.png")
        (folder / sub / "00000.png").rename(folder / sub / "a.png")
    src = open_rgbd(folder, fps=10)
    assert [(f.name, f.time) for f in src.frames] == [("a", 0.0), ("b", 0.1)]
    assert "by their order" in src.notes[0]


def test_bad_frames_are_skipped_and_counted_when_asked(tmp_path):
    folder = make_folder(tmp_path, n=4)
    (folder / "depth" / "00001.png").write_bytes(b"not a png")
    (folder / "depth" / "00003.png").unlink()
    with pytest.raises(DataFormatError, match="no depth image"):
        open_rgbd(folder)
    src = open_rgbd(folder, skip_bad=True)
    assert [f.name for f in src.frames] == ["00000", "00002"]
    assert len(src.skipped) == 2
    assert "00001.png: not a PNG file" in src.skipped[0] and "'00003'" in src.skipped[1]


@pytest.mark.parametrize(
    ("k", "sensor"),
    [
        (Intrinsics(525.0, 525.0, 319.5, 239.5, 640, 480), "kinect"),  # Kinect v1 colour
        (Intrinsics(580.0, 580.0, 320.0, 240.0, 640, 480), "kinect"),  # Kinect v1 depth
        (Intrinsics(262.5, 262.5, 160.0, 120.0, 320, 240), "kinect"),  # the same at half size
        (Intrinsics(617.25, 617.55, 317.4, 246.0, 640, 480), "realsense"),  # the real frames'
        (Intrinsics(910.0, 910.0, 640.0, 360.0, 1280, 720), "realsense"),
    ],
)
def test_the_sensor_preset_is_inferred_from_the_intrinsics(k, sensor):
    from deixis.rgbd.sources import infer_sensor

    name, why = infer_sensor(k)
    assert name == sensor and "focal length" in why
