"""Issue 8's hand-made bad inputs, one test each: every one ends in one line and the right exit code.

Exit codes: 1 for bad data or an output that cannot be written, 2 for a bad command line (an option
value that is not a number, out of range, or not one of the choices), never a traceback. Outputs are
checked before the work: the heavy function is replaced by one that fails the test if it is called.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from data.synthetic_trials import constant_errors, make_dataset
from deixis.cli.app import main
from deixis.data.trials import write_trials
from deixis.gesture.synthetic import pointing_script, scripted_stream
from deixis.perception.cloud import write_color, write_depth
from deixis.perception.intrinsics import KINECT_V1, save_intrinsics
from deixis.skeleton.readers import write_skeleton

JOINTS = {
    "head": [2.0, 0.0, 1.64],
    "right_shoulder": [2.0, 0.23, 1.43],
    "right_elbow": [1.79, -0.075, 1.336],
    "right_hand": [1.572, -0.0125, 1.217],
    "up": [0, 0, 1],
}
TARGETS = "id,x,y,z,label\n1,1.0,0.10,0.75,cup\n2,1.0,-0.05,0.75,bowl\n3,1.0,0.4,0.75,laptop\n"


def run_main(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(args)
    out = capsys.readouterr()
    code = exc.value.code
    return (code if isinstance(code, int) else 0), out.out, out.err


def assert_one_line(err: str, *needles: str) -> None:
    assert err.startswith("deixis: error: "), err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err


def no_temporary_files(root: Path) -> bool:
    return not [p for p in root.rglob(".*") if p.name.endswith(".tmp")]


def never(*args: object, **kwargs: object) -> None:
    raise AssertionError("the long computation ran before its outputs were checked")


@pytest.fixture
def scene(tmp_path: Path) -> tuple[Path, Path]:
    j = tmp_path / "joints.json"
    j.write_text(json.dumps(JOINTS))
    t = tmp_path / "targets.csv"
    t.write_text(TARGETS)
    return j, t


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    ds = make_dataset(constant_errors(), n_subjects=2, reps=1)
    return write_trials(ds, tmp_path_factory.mktemp("bad") / "ds")


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    stream, _ = scripted_stream(pointing_script((2.0, 0.6, 0.9)), rate=30, noise=0.002, rng=0)
    path = tmp_path_factory.mktemp("rec") / "rec.csv"
    write_skeleton(stream, path)
    return path


@pytest.fixture(scope="module")
def frame(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    from deixis.sim.render import render, robot_camera, tabletop_scene

    d = tmp_path_factory.mktemp("frame")
    rendered = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    write_depth(d / "depth.png", rendered.depth)
    write_color(d / "color.png", rendered.color)
    save_intrinsics(d / "k.json", KINECT_V1)
    return d / "depth.png", d / "color.png", d / "k.json"


# -- numeric and choice options: a usage error naming the option -----------------------------------------
@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--d-thresh", "nan"),
        ("--d-thresh", "-1"),
        ("--d-thresh", "0"),
        ("--d-thresh", "inf"),
        ("--d-thresh", "1e400"),
        ("--ratio", "0"),
        ("--ratio", "1.5"),
        ("--hold-time", "nan"),
        ("--rule", "bogus"),
        ("--arm", "middle"),
        ("--frame", "literal"),
        ("--up", "0,0,0"),
        ("--up", "0_1,0,1"),
        ("--up", "nan,0,1"),
        ("--up", "0,0,1,0"),
    ],
)
def test_resolve_option_values(scene, capsys, option, value):
    j, t = scene
    code, out, err = run_main(["resolve", "-j", str(j), "-t", str(t), option, value], capsys)
    assert code == 2 and out == ""
    assert_one_line(err, f"Invalid value for '{option}'", repr(value))


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--max-hand-drop", "nan"),  # used to detect nothing, silently
        ("--at", "nan"),
        ("--at", "inf"),
        ("--window", "0"),
        ("--phi-g-deg", "90"),
        ("--hold-radius", "-0.05"),
        ("--min-elbow-angle-deg", "200"),
        ("--min-hand-offset", "-1"),
        ("--min-confidence", "1.5"),
        ("--hold-time", "0_5"),  # not 5 seconds
        ("--fusion", "mode"),
    ],
)
def test_gestures_option_values(recording, capsys, option, value):
    code, _, err = run_main(["gestures", str(recording), option, value], capsys)
    assert code == 2
    assert_one_line(err, f"Invalid value for '{option}'")


def test_a_number_with_an_underscore_is_not_read_as_another_number(scene, capsys):
    j, t = scene
    # 0_277414 used to be 277414 m: now refused, in a vector and in a number alike.
    code, _, err = run_main(["resolve", "-j", str(j), "-t", str(t), "--up", "0,0_277414,1"], capsys)
    assert code == 2 and "0_277414" in err


@pytest.mark.parametrize(
    "args",
    [
        ["separation", "--seed", "-1"],
        ["separation", "--separations", "0"],
        ["separation", "--separations", "2,,x"],
        ["separation", "--separations", "1_0"],
        ["separation", "--separations", "500"],
        ["separation", "--gestures", "0"],
        ["separation", "--gestures", "99999999999999999999999"],  # used to run for ever
        ["separation", "--seed", "4294967296"],
        ["separation", "--d-thresh", "nan"],
        ["demo", "--seed", "-1"],
        ["demo", "--gestures", "0"],
        ["demo", "--gestures", "1.5"],
    ],
)
def test_simulation_option_values(tmp_path, capsys, monkeypatch, args):
    monkeypatch.setattr("deixis.analysis.separation.run_separation", never)
    code, _, err = run_main([*args, "-o", str(tmp_path / "out")], capsys)
    assert code == 2
    assert_one_line(err, f"Invalid value for '{args[1]}'")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--repeat", "0"),  # used to report "median of 0"
        ("--repeat", "-3"),
        ("--threads", "0"),
        ("--threads", "two"),
    ],
)
def test_bench_option_values(capsys, option, value):
    code, _, err = run_main(["bench", "resolve.points", option, value], capsys)
    assert code == 2
    assert_one_line(err, f"Invalid value for '{option}'")


def test_bench_unknown_benchmark(capsys):
    code, _, err = run_main(["bench", "nothing-like-this", "--list"], capsys)
    assert code == 1
    assert_one_line(err, "no benchmark matches nothing-like-this")


def test_bench_context_refuses_what_the_cli_refuses():
    from deixis.bench import BenchContext
    from deixis.errors import InputError

    with pytest.raises(InputError, match="repeat"):
        BenchContext(repeat=0)
    with pytest.raises(InputError, match="seed"):
        BenchContext(seed=-1)


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("--overlay-scale", "0"),
        ("--overlay-scale", "nan"),
        ("--overlay-scale", "10"),
        ("--min-points", "0"),
        ("--min-points", "99999999999999999999999"),  # used to be an OverflowError
        ("--plane-threshold", "-0.01"),
        ("--seed", "-1"),
    ],
)
def test_segment_option_values(frame, tmp_path, capsys, option, value):
    depth, _, k = frame
    code, _, err = run_main(
        ["segment", "-d", str(depth), "-k", str(k), "-o", str(tmp_path / "s.npz"), option, value], capsys
    )
    assert code == 2
    assert_one_line(err, f"Invalid value for '{option}'")


@pytest.mark.parametrize(
    ("option", "value"),
    [("--hold", "0"), ("--hold", "nan"), ("--subject", "-1"), ("--target-radius", "0")],
)
def test_convert_option_values(tmp_path, capsys, option, value):
    code, _, err = run_main(["convert", "athcc", str(tmp_path), str(tmp_path / "out"), option, value], capsys)
    assert code == 2
    assert_one_line(err, f"Invalid value for '{option}'")


def test_analyze_block_must_be_positive(dataset, tmp_path, capsys):
    code, _, err = run_main(["analyze", str(dataset), "-o", str(tmp_path / "r"), "--block", "0"], capsys)
    assert code == 2
    assert_one_line(err, "Invalid value for '--block'")


# -- outputs: checked before the work; never over an input --------------------------------------------------
def test_segment_refuses_to_overwrite_its_depth_input(frame, tmp_path, capsys):
    depth, _, k = frame
    copy = tmp_path / "d.png"
    copy.write_bytes(depth.read_bytes())
    code, _, err = run_main(["segment", "-d", str(copy), "-k", str(k), "-o", str(copy)], capsys)
    assert code == 1
    assert_one_line(err, f"--output {copy}: would overwrite the input {copy}")
    assert copy.read_bytes() == depth.read_bytes()


def test_segment_output_paths(frame, tmp_path, capsys):
    depth, color, k = frame
    base = ["segment", "-d", str(depth), "-k", str(k)]
    (tmp_path / "folder").mkdir()
    code, _, err = run_main([*base, "-o", str(tmp_path / "folder")], capsys)
    assert code == 1
    assert_one_line(err, "is a folder, expected a file name")
    (tmp_path / "file").write_text("x")
    code, _, err = run_main([*base, "-o", str(tmp_path / "file" / "s.npz")], capsys)
    assert code == 1
    assert_one_line(err, "is a file, not a folder")
    code, _, err = run_main(
        [*base, "-o", str(tmp_path / "s.npz"), "--overlay", str(tmp_path / "s.npz")], capsys
    )
    assert code == 1
    assert_one_line(err, "--overlay", "the same path as --output")
    code, _, err = run_main(
        [*base, "-c", str(color), "-o", str(tmp_path / "s.npz"), "--overlay", str(color)], capsys
    )
    assert code == 1
    assert_one_line(err, "would overwrite the input")
    assert not (tmp_path / "s.npz").exists()


def test_segment_sequence_with_a_bad_frame_leaves_no_outputs(frame, tmp_path, capsys):
    depth, _, k = frame
    seq = tmp_path / "depth"
    seq.mkdir()
    for i in range(3):
        (seq / f"{i:05d}.png").write_bytes(depth.read_bytes())
    write_depth(seq / "00003.png", np.zeros((480, 640), np.uint16))  # the 4th frame has no depth at all
    args = ["segment", "-d", str(seq), "-k", str(k), "-o", str(tmp_path / "scenes")]
    code, _, err = run_main([*args, "--overlay", str(tmp_path / "ov")], capsys)
    assert code == 1
    assert_one_line(err, "00003.png", "no valid depth readings")
    assert not (tmp_path / "scenes").exists() and not (tmp_path / "ov").exists()
    assert no_temporary_files(tmp_path)


def test_segment_sequence_output_must_not_hold_the_inputs(frame, tmp_path, capsys):
    depth, _, k = frame
    seq = tmp_path / "depth"
    seq.mkdir()
    (seq / "00000.png").write_bytes(depth.read_bytes())
    code, _, err = run_main(["segment", "-d", str(seq), "-k", str(k), "-o", str(tmp_path)], capsys)
    assert code == 1
    assert_one_line(err, "would replace the folder holding the input")
    assert (seq / "00000.png").exists()


@pytest.mark.parametrize("command", ["separation", "demo"])
def test_simulation_outputs_are_checked_before_the_simulation(tmp_path, capsys, monkeypatch, command):
    monkeypatch.setattr("deixis.analysis.separation.run_separation", never)
    (tmp_path / "a-file").write_text("x")
    code, _, err = run_main([command, "-o", str(tmp_path / "a-file")], capsys)
    assert code == 2  # Typer's own check of a folder option
    assert_one_line(err, "Invalid value for '--output'", "is a file")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    code, _, err = run_main([command, "-o", str(mine)], capsys)
    assert code == 1
    assert_one_line(err, "holds files deixis did not write (notes.txt)")
    assert (mine / "notes.txt").read_text() == "keep me"


def test_analyze_refuses_to_replace_its_dataset(dataset, capsys, monkeypatch):
    monkeypatch.setattr("deixis.analysis.tables.analyze", never)
    code, _, err = run_main(["analyze", str(dataset), "-o", str(dataset)], capsys)
    assert code == 1
    assert_one_line(err, "would replace the folder holding the input")
    assert (dataset / "trials.csv").exists()


def test_convert_refuses_to_replace_its_source(tmp_path, capsys):
    (tmp_path / "endpoints").mkdir()
    code, _, err = run_main(["convert", "athcc", str(tmp_path), str(tmp_path)], capsys)
    assert code == 1
    assert_one_line(err, "OUT", "would replace the folder holding the input")


def test_run_validates_everything_before_creating_anything(tmp_path, capsys):
    src = tmp_path / "frames"
    (src / "color").mkdir(parents=True)
    model = tmp_path / "pose.task"
    model.write_bytes(b"")
    ann = tmp_path / "ann"
    # --annotate-scale 10 used to create the folder, then refuse the scale.
    args = ["run", str(src), "--pose-model", str(model), "--annotate", str(ann)]
    code, _, err = run_main([*args, "--annotate-scale", "10"], capsys)
    assert code == 2
    assert_one_line(err, "Invalid value for '--annotate-scale'")
    code, _, err = run_main([*args, "--annotate-frames", "3,,4"], capsys)
    assert code == 2
    assert_one_line(err, "Invalid value for '--annotate-frames'")
    code, _, err = run_main(["run", str(src), "--pose-model", str(model), "--annotate", str(src)], capsys)
    assert code == 1
    assert_one_line(err, "--annotate", "would replace the folder holding the input")
    (tmp_path / "rec.rrd").mkdir()
    code, _, err = run_main(
        ["run", str(src), "--pose-model", str(model), "--rerun", str(tmp_path / "rec.rrd")], capsys
    )
    assert code == 2  # Typer's own check of a file option
    assert_one_line(err, "Invalid value for '--rerun'", "is a directory")
    assert not ann.exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere: permissions cannot be tested")
def test_an_unwritable_output_folder_is_refused_before_the_work(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("deixis.analysis.separation.run_separation", never)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        code, _, err = run_main(["separation", "-o", str(locked / "out")], capsys)
    finally:
        locked.chmod(0o755)
    assert code == 1
    assert_one_line(err, "permission denied")


def test_resolve_objects_has_no_short_option_any_more(scene, tmp_path, capsys):
    j, _ = scene
    code, _, err = run_main(["resolve", "-j", str(j), "-o", str(tmp_path / "cloud.npz")], capsys)
    assert code == 2
    assert_one_line(err, "No such option: -o")
