"""``deixis ros run / play / echo / request`` over a real in-process DDS transport.

The command under test runs in the main thread (CliRunner); its counterpart (a TF player, a node, a
publisher) in a background thread on the same random domain.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from deixis.cli.app import app, main
from deixis.gesture.synthetic import pointing_script, scripted_stream
from deixis.model import load_model
from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import ResolverConfig
from deixis.ros.node import NodeConfig, PointingNode
from deixis.ros.tools import StringWriter, TFPublisher, play_stream
from deixis.skeleton.readers import write_skeleton
from deixis.skeleton.stream import SkeletonStream

runner = CliRunner()
A = (2.0, 0.8, 0.8)
B = (2.0, -0.8, 0.8)
SHORT = {"before": 0.5, "move": 0.4, "hold": 1.0, "after": 0.3}


def _stream() -> SkeletonStream:
    stream, _ = scripted_stream(pointing_script(A, **SHORT), rate=30, noise=0.002, rng=0)
    return stream


@pytest.fixture
def targets(tmp_path: Path) -> Path:
    path = tmp_path / "targets.csv"
    path.write_text(f"id,x,y,z,label\na,{A[0]},{A[1]},{A[2]},red can\nb,{B[0]},{B[1]},{B[2]},blue can\n")
    return path


# Waits below are "until it happens" with generous limits: a loaded CI machine can take seconds to start
# a DDS participant, and a passing test never waits the whole limit.
@contextmanager
def _background(fn: Callable[[], object]) -> Iterator[None]:
    errors: list[BaseException] = []

    def run() -> None:
        try:
            fn()
        except BaseException as err:  # re-raised in the test's thread
            errors.append(err)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield
    finally:
        thread.join(60.0)
        assert not thread.is_alive()
        if errors:
            raise errors[0]


def test_run_prints_the_resolution(domain: int, targets: Path) -> None:
    def player() -> None:
        with TFPublisher(domain) as pub:
            assert pub.wait_for_subscribers(30.0)
            play_stream(_stream(), pub, speed=4.0)

    args = ["ros", "run", "--targets", str(targets), "--ray", "head-hand", "--no-correction"]
    args += ["--domain", str(domain), "--duration", "30", "--count", "1", "--json"]
    with _background(player):
        result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    (line,) = [json.loads(x) for x in result.output.splitlines() if x.startswith("{")]
    assert (line["person"], line["arm"], line["decision"], line["target"]) == ("1", "right", "unique", "a")
    assert line["fired"] == pytest.approx(time.time(), abs=30.0)  # restamped to now


def test_play_feeds_a_node(domain: int, tmp_path: Path) -> None:
    rec = tmp_path / "rec.csv"
    write_skeleton(_stream(), rec)
    cands = Candidates.from_points(["a", "b"], np.array([A, B]))
    node = PointingNode(
        load_model("NI-Head-Hand"),
        cands,
        config=NodeConfig(domain=domain),
        resolver=ResolverConfig(correction=False),
    )
    published: list[dict[str, object]] = []

    def spin() -> None:
        deadline = time.monotonic() + 30.0
        while not published and time.monotonic() < deadline:
            published.extend(node.spin_once(0.1))

    with node, _background(spin):
        result = runner.invoke(app, ["ros", "play", str(rec), "--domain", str(domain), "--speed", "4"])
    assert result.exit_code == 0, result.output
    assert [(p["person"], p["arm"], p["target"]) for p in published] == [("1", "right", "a")]
    assert node.stats["tf_messages"] > 0


def test_echo_prints_what_is_published(domain: int) -> None:
    payload = {"decision": "unique", "target": "a", "person": "1", "arm": "right", "fired": 12.5}

    def talker() -> None:
        with StringWriter(domain, "/deixis/resolution") as w:
            assert w.wait_for_subscribers(30.0)
            w.publish(payload)

    with _background(talker):
        result = runner.invoke(
            app, ["ros", "echo", "--domain", str(domain), "--count", "1", "--json", "--duration", "30"]
        )
    assert result.exit_code == 0, result.output
    assert json.loads(result.output) == payload


def test_request_reaches_the_node(domain: int) -> None:
    node = PointingNode(load_model("NI-Elbow-Hand"), config=NodeConfig(domain=domain))

    def spin() -> None:
        deadline = time.monotonic() + 30.0
        while not node.window_open and time.monotonic() < deadline:
            node.spin_once(0.1)

    with node, _background(spin):
        result = runner.invoke(
            app, ["ros", "request", "which one?", "--window", "5", "--domain", str(domain)]
        )
    assert result.exit_code == 0, result.output
    assert node.window_open and node.stats["requests"] == 1


def test_request_without_a_node_is_a_one_line_error(domain: int, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["ros", "request", "--domain", str(domain), "--wait", "0.2"])
    assert exc.value.code == 1
    assert "no node subscribes to /deixis/request" in capsys.readouterr().err


def test_run_refuses_two_candidate_sources(targets: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["ros", "run", "--targets", str(targets), "--objects", str(targets), "--duration", "0"])
    assert exc.value.code == 1
    assert "at most one of --targets and --objects" in capsys.readouterr().err


def test_run_prints_network_text_as_it_is_and_keeps_running(domain: int, targets: Path) -> None:
    # Rich markup in a rejected message and in a candidate id: printed literally, never interpreted
    # (an unmatched closing tag would make rich raise), and a 200k-character payload gives one short line.
    long_key = "[red]" * 40_000

    def talker() -> None:
        with StringWriter(domain, "/deixis/objects") as objects, TFPublisher(domain) as pub:
            assert objects.wait_for_subscribers(30.0) and pub.wait_for_subscribers(30.0)
            objects.publish("{" + f'"{long_key}": 1, "[/bold]": 2' + "}")
            objects.publish({"targets": [{"id": "[/bold]", "position": list(A)}]})
            # In-process delivery is immediate, and the node takes objects before TF in each round.
            play_stream(_stream(), pub, speed=4.0)

    args = ["ros", "run", "--targets", str(targets), "--ray", "head-hand", "--no-correction"]
    args += ["--domain", str(domain), "--duration", "30", "--count", "1"]
    with _background(talker):
        result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    (warning,) = [line for line in result.stderr.splitlines() if line.startswith("warning:")]
    assert "unknown key(s)" in warning and "'[/bold]'" in warning and "[red][red]" in warning
    assert len(warning) < 400
    (resolution,) = [line for line in result.stdout.splitlines() if "person 1" in line]
    assert resolution.endswith("unique -> [/bold]")
    assert "1 inputs rejected (objects: invalid 1)" in result.stderr


def test_run_has_no_short_option_for_objects(targets: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # -o is for outputs across deixis; --objects is an input.
    with pytest.raises(SystemExit) as exc:
        main(["ros", "run", "-o", str(targets), "--duration", "0"])
    assert exc.value.code == 2
    assert "-o" in capsys.readouterr().err


# -- parameters files, objects, answers, nodes ---------------------------------------------------------


def test_run_reads_a_params_file_and_the_command_line_wins(
    domain: int, targets: Path, tmp_path: Path
) -> None:
    params = tmp_path / "deixis.yaml"
    params.write_text(
        "/**:\n  ros__parameters:\n    trigger: final\n    target_frame: base_link\n"
        f"deixis:\n  ros__parameters:\n    targets: {targets}\n    ray: head-hand\n    on_request: true\n"
        "    window: 12.5\n"
    )
    args = ["ros", "run", "--params-file", str(params), "--trigger", "fired", "--domain", str(domain)]
    result = runner.invoke(app, [*args, "--duration", "0"])
    assert result.exit_code == 0, result.output
    banner = result.stderr.splitlines()[0]
    assert "trigger fired" in banner and "in base_link" in banner  # command line, then file
    assert "on request (T = 12.5 s)" in banner and "2 candidates" in banner and "head-hand" in banner


def test_run_with_a_bad_params_file_is_one_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    params = tmp_path / "deixis.yaml"
    params.write_text("deixis:\n  ros__parameters:\n    trigger: soon\n")
    with pytest.raises(SystemExit) as exc:
        main(["ros", "run", "--params-file", str(params), "--duration", "0"])
    assert exc.value.code == 1
    (line,) = capsys.readouterr().err.strip().splitlines()
    where = f"{params}: deixis.ros__parameters.trigger"
    assert line == f"deixis: error: {where}: expected one of fired, final, got 'soon'"
    params.write_text("deixis:\n  ros__parameters:\n    window: -3\n")
    with pytest.raises(SystemExit):
        main(["ros", "run", "--params-file", str(params), "--duration", "0"])
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"deixis: error: {params}: deixis.ros__parameters.window: ")


def test_every_run_option_is_a_parameter_under_its_own_name() -> None:
    import typer.main

    from deixis.cli.ros import _run_parameters

    group = typer.main.get_command(app)
    run = group.commands["ros"].commands["run"]  # type: ignore[attr-defined]
    names = {}
    for param in run.params:
        if param.name in ("ctx", "params_file", "node_name", "namespace"):
            continue
        long = next(o for o in param.opts if o.startswith("--"))
        names[long[2:].replace("-", "_")] = param.name
    assert {k: v for k, (v, _) in _run_parameters().items()} == names


def _spin_until(node: PointingNode, done: Callable[[], bool]) -> Callable[[], None]:
    def spin() -> None:
        deadline = time.monotonic() + 30.0
        while not done() and time.monotonic() < deadline:
            node.spin_once(0.1)

    return spin


def test_objects_sends_a_files_candidates_in_a_frame(domain: int, targets: Path) -> None:
    node = PointingNode(load_model("NI-Elbow-Hand"), config=NodeConfig(domain=domain))
    with node, _background(_spin_until(node, lambda: node.stats["objects_updates"] > 0)):
        result = runner.invoke(
            app, ["ros", "objects", str(targets), "--frame", "map", "--domain", str(domain)]
        )
    assert result.exit_code == 0, result.output
    assert node.candidates is not None and node.candidates.ids == ("a", "b")
    assert node.session.candidates_frame == "map" and node.candidates.labels == ("red can", "blue can")


def test_objects_checks_the_file_before_sending(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "objects.json"
    bad.write_text('{"targets": [{"id": "a", "position": [1, 2]}]}')
    with pytest.raises(SystemExit) as exc:
        main(["ros", "objects", str(bad), "--wait", "0"])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert "targets[0]" in err and len(err.strip().splitlines()) == 1
    other = tmp_path / "objects.txt"
    other.write_text("a,1,2,3\n")
    with pytest.raises(SystemExit):
        main(["ros", "objects", str(other), "--wait", "0"])
    assert "expected .json, .csv" in capsys.readouterr().err


def test_answer_reaches_the_node(domain: int) -> None:
    node = PointingNode(load_model("NI-Elbow-Hand"), config=NodeConfig(domain=domain))
    with node, _background(_spin_until(node, lambda: bool(node.rejected))):
        result = runner.invoke(app, ["ros", "answer", "a2", "--domain", str(domain)])
    assert result.exit_code == 0, result.output
    assert node.rejected == {"answer": {"no question": 1}}  # it arrived; there was nothing to answer
    assert "'a2'" in node.errors[-1]


def test_nodes_lists_the_node_with_its_topics(domain: int) -> None:
    with PointingNode(load_model("NI-Elbow-Hand"), config=NodeConfig(domain=domain, node_name="pointer")):
        result = runner.invoke(app, ["ros", "nodes", "--domain", str(domain), "--wait", "3", "--json"])
    assert result.exit_code == 0, result.output
    (node,) = [json.loads(line) for line in result.output.splitlines()]
    assert node["node"] == "/pointer"
    assert ["/deixis/result", "deixis_msgs/msg/PointingResult"] in [p[:2] for p in node["publishers"]]
    assert ["/tf_static", "tf2_msgs/msg/TFMessage"] in [s[:2] for s in node["subscriptions"]]


def test_static_tf_gives_a_node_the_transform(domain: int) -> None:
    from scipy.spatial.transform import Rotation

    node = PointingNode(
        load_model("NI-Elbow-Hand"), config=NodeConfig(domain=domain, target_frame="base_link")
    )
    args = ["ros", "static-tf", "--frame-id", "base_link", "--child-frame-id", "camera_link", "--z", "1.3"]
    args += ["--yaw", "0.5", "--pitch", "0.1", "--domain", str(domain), "--duration", "5"]
    with node, _background(_spin_until(node, lambda: node.stats["tree_transforms"] > 0)):
        result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    m = node.session.tf.lookup("base_link", "camera_link")
    np.testing.assert_allclose(m[:3, 3], [0.0, 0.0, 1.3])
    np.testing.assert_allclose(m[:3, :3], Rotation.from_euler("xyz", [0.0, 0.1, 0.5]).as_matrix(), atol=1e-12)


# -- recording, the player's log, the node's counters --------------------------------------------------


def test_play_logs_each_frame_and_starts_at_an_offset(domain: int, tmp_path: Path) -> None:
    rec = tmp_path / "rec.csv"
    stream = _stream()
    write_skeleton(stream, rec)
    args = ["ros", "play", str(rec), "--domain", str(domain), "--wait", "0", "--speed", "20", "--json"]
    result = runner.invoke(app, [*args, "--start-offset", "1.0"])
    assert result.exit_code == 0, result.output
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    times = [t for t in stream.tracks[0].time.tolist() if t >= stream.start + 1.0]
    assert [r["frame"] for r in rows] == list(range(len(times)))
    assert [r["time"] for r in rows] == pytest.approx(times)
    stamps = np.array([r["stamp"] for r in rows])
    assert np.diff(stamps) == pytest.approx(np.diff(times), abs=1e-6)  # restamped, spacing kept
    assert stamps[0] == pytest.approx(time.time(), abs=30.0)
    sent = np.array([r["sent"] for r in rows])
    assert np.all(np.diff(sent) >= 0) and all(r["messages"] == 1 for r in rows)


def test_play_refuses_an_offset_past_the_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rec = tmp_path / "rec.csv"
    write_skeleton(_stream(), rec)
    for offset, message in (("100", "past the recording's end"), ("-1", "--start-offset must be")):
        with pytest.raises(SystemExit) as exc:
            main(["ros", "play", str(rec), "--wait", "0", "--start-offset", offset])
        assert exc.value.code == 1
        assert message in capsys.readouterr().err


def test_run_writes_its_counters(domain: int, targets: Path, tmp_path: Path) -> None:
    stats = tmp_path / "stats.json"

    def player() -> None:
        with TFPublisher(domain) as pub:
            assert pub.wait_for_subscribers(30.0)
            play_stream(_stream(), pub, speed=4.0)

    args = ["ros", "run", "--targets", str(targets), "--ray", "head-hand", "--no-correction", "--json"]
    args += ["--domain", str(domain), "--duration", "30", "--count", "1", "--stats", str(stats)]
    with _background(player):
        result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    data = json.loads(stats.read_text())
    assert set(data) == {"stats", "rejected", "backlog_peak", "errors"}
    assert data["stats"]["resolutions"] == 1 and data["stats"]["tf_messages"] > 0
    assert data["rejected"] == {} and data["backlog_peak"] >= 1
    with pytest.raises(SystemExit) as exc:  # an output that would overwrite an input
        main(["ros", "run", "--targets", str(targets), "--stats", str(targets), "--duration", "0"])
    assert exc.value.code == 1


def test_record_writes_a_bag_of_what_was_published(domain: int, tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    out = tmp_path / "bag"
    payload = {"decision": "unique", "target": "a", "person": "1"}

    def talker() -> None:
        with StringWriter(domain, "/deixis/resolution") as w:
            assert w.wait_for_subscribers(30.0)
            w.publish(payload)
            w.wait_for_acknowledgments(5.0)

    args = ["ros", "record", str(out), "--topic", "/deixis/resolution", "--domain", str(domain)]
    with _background(talker):
        result = runner.invoke(app, [*args, "--count", "1", "--duration", "30"])
    assert result.exit_code == 0, result.output
    assert f"{out}: 1 messages (/deixis/resolution 1)" in result.stderr
    with AnyReader([out]) as reader:
        (got,) = [json.loads(reader.deserialize(raw, c.msgtype).data) for c, _, raw in reader.messages()]
    assert got == payload


def test_record_refuses_unknown_topics(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["ros", "record", str(tmp_path / "bag"), "--topic", "/chatter", "--duration", "0"])
    assert exc.value.code == 1
    assert "unknown topic '/chatter'; deixis records /deixis/result" in capsys.readouterr().err
    assert not (tmp_path / "bag").exists()


def test_run_camera_options_are_checked_before_starting(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DEIXIS_POSE_MODEL", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))  # no ~/.cache/deixis/pose_landmarker_full.task there
    for args, message in (
        (["--skeleton", "camera"], "--skeleton is for the camera: add --camera"),
        (["--pose-model", str(tmp_path / "x.task")], "--pose-model is for the camera"),
        (["--camera"], "no pose model: download Google's"),
        (["--camera", "--pose-model", str(tmp_path / "x.task")], "x.task: no such file"),
        (["--camera", "--skeleton", "both"], "expected camera or tf"),
        (["--color-topic", "/cam/rgb", "--slop", "5", "--skeleton", "tf"], "slop must be between 0 and 1 s"),
    ):
        with pytest.raises(SystemExit) as exc:
            main(["ros", "run", *args, "--duration", "0"])
        assert exc.value.code in (1, 2)
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, err


def test_play_rgbd_publishes_a_folder_at_its_rate(
    domain: int, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from deixis.perception.intrinsics import KINECT_V1
    from deixis.rgbd.record import record_folder
    from deixis.rgbd.sources import RGBDFrame
    from deixis.sim.render import render, robot_camera, tabletop_scene

    shot = render(tabletop_scene(0.3), robot_camera(), KINECT_V1, supersample=1, rng=0)
    folder = tmp_path / "frames"
    with record_folder(folder, KINECT_V1) as rec:
        for i in range(3):
            rec.add(RGBDFrame(i / 10, shot.color, shot.depth, f"{i:05d}"))
    args = ["ros", "play-rgbd", str(folder), "--domain", str(domain), "--wait", "0", "--lead", "0"]
    result = runner.invoke(app, [*args, "--speed", "4", "--json"])
    assert result.exit_code == 0, result.output
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    assert [r["index"] for r in rows] == [0, 1, 2]
    stamps = np.array([r["stamp"] for r in rows], dtype=np.int64)
    times = np.array([r["time"] for r in rows])
    assert np.diff(stamps) * 1e-9 == pytest.approx(np.diff(times), abs=1e-6)  # spacing kept, paced 4x
    assert stamps[0] * 1e-9 == pytest.approx(time.time(), abs=30.0)
    for bad, message in (
        (["--speed", "0"], "--speed must be positive"),
        (["--max-frames", "0"], "--max-frames must be at least 1"),
    ):
        with pytest.raises(SystemExit) as exc:
            main([*args, *bad])
        assert exc.value.code == 1
        assert message in capsys.readouterr().err


def test_run_takes_the_camera_from_a_params_file(domain: int, tmp_path: Path) -> None:
    params = tmp_path / "deixis.yaml"
    params.write_text(
        "deixis:\n  ros__parameters:\n    camera: true\n    skeleton: tf\n    slop: 0.05\n"
        "    color_topic: /cam/rgb\n    sensor: kinect\n    camera_reliable: true\n"
    )
    args = ["ros", "run", "--params-file", str(params), "--domain", str(domain), "--duration", "0"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert (
        "camera: /cam/rgb + /camera/aligned_depth_to_color/image_raw + /camera/color/camera_info"
        in result.stderr
    )
    assert "(slop 0.05 s); the person from TF" in result.stderr
    assert "camera: 0 frames processed, 0 dropped while the pipeline was busy" in result.stderr
    params.write_text("deixis:\n  ros__parameters:\n    camera: true\n    skeleton: kinect\n")
    bad = runner.invoke(app, args)
    assert bad.exit_code == 1 and "skeleton: expected one of camera, tf, got 'kinect'" in str(bad.exception)
