import json
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from deixis.cli.app import app, main

JOINTS = {
    "head": [2.0, 0.0, 1.64],
    "right_shoulder": [2.0, 0.23, 1.43],
    "right_elbow": [1.79, -0.075, 1.336],
    "right_hand": [1.572, -0.0125, 1.217],
    "up": [0, 0, 1],
}
TARGETS = "id,x,y,z,label\n1,1.0,0.10,0.75,cup\n2,1.0,-0.05,0.75,bowl\n3,1.0,0.4,0.75,laptop\n"


@pytest.fixture
def scene(tmp_path):
    j = tmp_path / "joints.json"
    j.write_text(json.dumps(JOINTS))
    t = tmp_path / "targets.csv"
    t.write_text(TARGETS)
    return j, t


def run_main(args, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    out = capsys.readouterr()
    return exc.value.code, out.out, out.err


def test_resolve_json(scene):
    j, t = scene
    result = CliRunner().invoke(app, ["resolve", "--joints", str(j), "--targets", str(t), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    # The corrected ray passes between the cup (y = 0.10) and the bowl (y = -0.05), 15 cm apart: their D
    # (0.99, 0.81) are too close for the ratio test (0.81 / 0.99 > 0.5), so the robot must ask about
    # those two; the laptop, 35 cm further, is beyond D_thresh.
    assert data["decision"] == "ambiguous" and data["target"] is None
    assert set(data["ambiguous"]) == {"1", "2"}
    assert data["question"] == "Did you mean the bowl on the left or the cup on the right?"
    distance = {c["id"]: c["distance"] for c in data["candidates"]}
    assert distance["2"] < distance["1"] < 2.0 < distance["3"]
    assert distance["2"] / distance["1"] > 0.5
    assert {"decision", "target", "candidates", "question"} <= set(data)
    assert {c["id"] for c in data["candidates"]} == {"1", "2", "3"}
    assert all({"id", "distance", "probability"} <= set(c) for c in data["candidates"])


def test_resolve_table_and_options(scene):
    j, t = scene
    args = ["resolve", "-j", str(j), "-t", str(t), "--ray", "head-hand", "--model", "MS-Head-Hand/T2"]
    result = CliRunner().invoke(app, [*args, "--no-correction", "--paper-metric", "--rule", "threshold"])
    assert result.exit_code == 0, result.output
    assert "probability" in result.stdout and "none of these" in result.stdout


def test_resolve_objects_npz(tmp_path, scene):
    j, _ = scene
    rng = np.random.default_rng(0)
    pts = np.concatenate(
        [rng.normal([1.0, 0.1, 0.8], 0.02, (200, 3)), rng.normal([1.0, -0.3, 0.8], 0.02, (200, 3))]
    )
    ids = np.repeat([1, 2], 200)
    cloud = tmp_path / "objects.npz"
    np.savez(cloud, points=pts, ids=ids, names=np.array(["can", "cup"]), name_ids=np.array(["1", "2"]))
    result = CliRunner().invoke(app, ["resolve", "-j", str(j), "--objects", str(cloud), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert {c["label"] for c in data["candidates"]} == {"can", "cup"}


@pytest.mark.parametrize(
    ("joints", "targets", "message"),
    [
        ({"right_hand": [0, 0, 1]}, TARGETS, "joint 'right_elbow' is missing"),
        ({"right_elbow": [0, 0, 1], "right_hand": [0, 0, 1]}, TARGETS, "zero length"),
        ({"right_elbow": [0, 0, None], "right_hand": [0, 0, 1]}, TARGETS, "NaN"),
        ({"right_wrist_x": [0, 0, 1]}, TARGETS, "unknown joint"),
        ({"right_elbow": [3, 0, 1], "right_hand": [3.3, 0, 1]}, TARGETS, "behind the pointing hand"),
        (JOINTS, "id,x,y\n1,0,0\n", "missing column"),
        (JOINTS, "id,x,y,z\n1,0,zero,0\n", "row 2, column 'y'"),
        (JOINTS, "id,x,y,z\n", "no targets"),
    ],
)
def test_bad_input_is_one_clear_line(tmp_path, capsys, joints, targets, message):
    j = tmp_path / "joints.json"
    j.write_text(json.dumps(joints))
    t = tmp_path / "targets.csv"
    t.write_text(targets)
    code, _, err = run_main(["resolve", "-j", str(j), "-t", str(t)], capsys)
    assert code == 1
    assert message in err
    assert err.startswith("deixis: error:") and err.count("\n") == 1
    assert "Traceback" not in err


def test_malformed_files_and_options(tmp_path, capsys, scene):
    j, t = scene
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    code, _, err = run_main(["resolve", "-j", str(bad), "-t", str(t)], capsys)
    assert code == 1 and "invalid JSON" in err
    code, _, err = run_main(["resolve", "-j", str(j), "-t", str(t), "--up", "0,0"], capsys)
    assert code == 2 and "Invalid value for '--up'" in err
    code, _, err = run_main(["resolve", "-j", str(j), "-t", str(t), "--model", "nope"], capsys)
    assert code == 1 and "unknown model" in err
    code, _, err = run_main(["resolve", "-j", str(j)], capsys)
    assert code == 1 and "--targets" in err
    empty = tmp_path / "empty.npz"
    np.savez(empty, points=np.zeros((3, 3)), ids=np.array([-1, -1, -1]))
    code, _, err = run_main(["resolve", "-j", str(j), "--objects", str(empty)], capsys)
    assert code == 1 and "no labelled object points" in err


def test_presets_command():
    result = CliRunner().invoke(app, ["presets", "--json"])
    assert result.exit_code == 0
    rows = json.loads(result.stdout)
    assert len(rows) == 32


def test_python_dash_m_runs_the_cli():
    out = subprocess.run(
        [sys.executable, "-m", "deixis", "--help"], capture_output=True, text=True, check=True
    )
    assert "resolve" in out.stdout


@pytest.mark.parametrize("suffix", [".ply", ".pcd"])
def test_resolve_objects_ply_and_pcd(tmp_path, scene, suffix):
    from deixis.perception.io import write_cloud

    j, _ = scene
    rng = np.random.default_rng(1)
    pts = np.concatenate(
        [rng.normal([1.0, 0.1, 0.8], 0.02, (100, 3)), rng.normal([1.0, -0.3, 0.8], 0.02, (100, 3))]
    )
    cloud = tmp_path / f"objects{suffix}"
    write_cloud(cloud, pts, fields={"object": np.repeat([3, 7], 100)})
    result = CliRunner().invoke(app, ["resolve", "-j", str(j), "--objects", str(cloud), "--json"])
    assert result.exit_code == 0, result.output
    assert {c["id"] for c in json.loads(result.stdout)["candidates"]} == {"3", "7"}


def test_resolve_ply_without_object_ids_is_a_clear_error(tmp_path, scene, capsys):
    from deixis.perception.io import write_cloud

    j, _ = scene
    cloud = tmp_path / "plain.ply"
    write_cloud(cloud, np.zeros((5, 3)))
    code, _, err = run_main(["resolve", "-j", str(j), "--objects", str(cloud)], capsys)
    assert code == 1 and "no per-point object id" in err


def test_resolve_skeleton_recording_one_line_per_gesture(tmp_path):
    from deixis.gesture.synthetic import pointing_script, scripted_stream
    from deixis.skeleton.readers import write_skeleton

    stream, holds = scripted_stream(pointing_script((2.0, 0.3, 0.8)), rng=0)
    rec = tmp_path / "rec.csv"
    write_skeleton(stream, rec)
    targets = tmp_path / "t.csv"
    targets.write_text("id,x,y,z,label\na,2.0,0.3,0.8,cup\nb,2.0,-0.9,0.8,bowl\n")
    args = ["resolve", "--skeleton", str(rec), "-t", str(targets), "--ray", "head-hand"]
    result = CliRunner().invoke(app, [*args, "--model", "NI-Head-Hand", "--no-correction", "--json"])
    assert result.exit_code == 0, result.output
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(lines) == len(holds) == 1
    g = lines[0]
    assert {"person", "arm", "onset", "end", "ray", "decision", "target", "candidates", "question"} <= set(g)
    assert g["target"] == "a" and g["arm"] == "right"
    # --fired: each gesture also as it fired (what deixis ros run --trigger fired answers), before its final.
    result = CliRunner().invoke(
        app, [*args, "--model", "NI-Head-Hand", "--no-correction", "--fired", "--json"]
    )
    fired, final = [json.loads(line) for line in result.stdout.splitlines()]
    assert (fired["final"], final["final"]) == (False, True) and final == g
    assert fired["end"] == fired["fired"] == g["fired"] and fired["onset"] == g["onset"]


@pytest.mark.parametrize(
    ("args", "code"),
    [
        (["evaluate", "/no/such/dataset"], 2),  # Typer checks that the argument exists: usage
        (["resolve", "--joints", "/no/such.json", "--targets", "/no/such.csv"], 1),  # the reader's error
        (["resolve", "--bogus-option"], 2),
        (["segment"], 2),
    ],
)
def test_usage_errors_are_messages_not_tracebacks(args, code, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    err = capsys.readouterr().err
    assert exc.value.code == code
    assert err.startswith("deixis: error: ") and err.count("\n") == 1 and "Traceback" not in err
