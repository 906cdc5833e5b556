import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from data.synthetic_trials import constant_errors, make_dataset
from deixis.data.trials import TrialsDataset, TrialsMeta, read_trials, write_trials
from deixis.errors import DataFormatError, InputError
from deixis.skeleton.joints import Joint


@pytest.fixture(scope="module")
def dataset():
    return make_dataset(constant_errors(), n_subjects=2, reps=1)


@pytest.fixture
def folder(tmp_path, dataset):
    return write_trials(dataset, tmp_path / "ds")


def test_round_trip(folder, dataset):
    back = read_trials(folder)
    assert back.n_rows == dataset.n_rows
    assert back.subjects == dataset.subjects
    assert back.target_ids == dataset.target_ids
    for j, p in dataset.joints.items():
        assert np.allclose(back.joints[j], p, atol=1e-6)
    assert np.array_equal(back.target, dataset.target)
    assert back.meta.subjects == ("s0", "s1")
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["format"] == "deixis.trials" and meta["units"] == "m" and meta["up"] == [0.0, 0.0, 1.0]
    assert (folder / "trials.csv").read_text().splitlines()[0].startswith("subject,trial,t,target,head_x")


def test_write_is_readable_by_others(folder):
    assert (folder / "trials.csv").stat().st_mode & 0o044 == 0o044
    assert not list(folder.glob(".*.tmp"))


def test_radius_round_trip(tmp_path):
    ds = make_dataset(constant_errors(), n_subjects=1, reps=1, radius=0.065)
    back = read_trials(write_trials(ds, tmp_path / "r"))
    assert back.radius is not None and set(back.radius.values()) == {0.065}


def test_endpoints_aggregate_frames(dataset):
    # Three frames per trial: the mean is the middle one, "last" the last one.
    rows = np.repeat(np.arange(dataset.n_rows), 3)
    offsets = np.tile([-0.01, 0.0, 0.01], dataset.n_rows)
    frames = TrialsDataset(
        dataset.subject[rows],
        dataset.trial[rows],
        dataset.t[rows] * 10 + np.tile([0.0, 0.02, 0.04], dataset.n_rows),
        dataset.target[rows],
        {j: p[rows] + offsets[:, None] for j, p in dataset.joints.items()},
        dataset.targets,
    )
    assert frames.n_trials == dataset.n_rows and not frames.is_endpoints
    mean = frames.endpoints("mean")
    assert mean.is_endpoints
    assert np.allclose(mean.joints[Joint.RIGHT_HAND], dataset.joints[Joint.RIGHT_HAND])
    last = frames.endpoints("last")
    assert np.allclose(last.joints[Joint.RIGHT_HAND], dataset.joints[Joint.RIGHT_HAND] + 0.01)
    with pytest.raises(InputError, match="aggregation"):
        frames.endpoints("max")  # type: ignore[arg-type]


def test_joint_lookup_and_rays(dataset):
    assert np.array_equal(dataset.joint("hand"), dataset.joints[Joint.RIGHT_HAND])
    _o, d, ok = dataset.ray_arrays("elbow-hand")
    assert ok.all() and np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert dataset.has_ray("head-index") and not dataset.has_ray("eye-index")
    with pytest.raises(InputError, match="right_eye"):
        dataset.joint("right_eye")


def _rewrite(path, transform):
    lines = path.read_text().splitlines()
    path.write_text("\n".join(transform(lines)) + "\n")


def _set_cell(path, row, column, value):
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[row].split(",")
    cells[header.index(column)] = value
    lines[row] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


def test_missing_column(folder):
    def drop_target(lines):
        out = []
        for line in lines:
            cells = line.split(",")
            out.append(",".join(cells[:3] + cells[4:]))
        return out

    _rewrite(folder / "trials.csv", drop_target)
    with pytest.raises(DataFormatError, match=r"trials\.csv: missing column 'target'"):
        read_trials(folder)


def test_unknown_target_id(folder):
    _set_cell(folder / "trials.csv", 1, "target", "X1")
    with pytest.raises(DataFormatError, match=r"trials\.csv: line 2, column 'target': unknown target id 'X"):
        read_trials(folder)


def test_subject_without_trials(folder):
    meta = json.loads((folder / "meta.json").read_text())
    meta["subjects"].append("s9")
    (folder / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(DataFormatError, match="subject 's9' has no trials"):
        read_trials(folder)


def test_nan_joint_error_or_drop(folder):
    _set_cell(folder / "trials.csv", 1, "head_x", "nan")
    with pytest.raises(DataFormatError, match=r"line 2: joint 'head' has a NaN"):
        read_trials(folder)
    dropped = read_trials(folder, on_nan="drop")
    assert dropped.n_rows == len((folder / "trials.csv").read_text().splitlines()) - 2


def test_unknown_joint_and_bad_number(folder):
    _rewrite(folder / "trials.csv", lambda lines: [lines[0].replace("head_x", "noggin_x"), *lines[1:]])
    with pytest.raises(DataFormatError, match="unknown joint 'noggin'"):
        read_trials(folder)


def test_not_a_number(folder):
    _set_cell(folder / "trials.csv", 1, "head_y", "abc")
    with pytest.raises(DataFormatError, match=r"line 2, column 'head_y': not a number: 'abc'"):
        read_trials(folder)


def test_non_contiguous_trial(folder):
    _rewrite(folder / "trials.csv", lambda lines: [lines[0], lines[1], lines[2], lines[1], *lines[3:]])
    with pytest.raises(DataFormatError, match="not contiguous"):
        read_trials(folder)


def test_missing_files(tmp_path, folder):
    with pytest.raises(DataFormatError, match="not a folder"):
        read_trials(tmp_path / "nope")
    (folder / "meta.json").unlink()
    with pytest.raises(DataFormatError, match=r"meta\.json: no such file"):
        read_trials(folder)


def test_duplicate_and_bad_targets(folder):
    _rewrite(folder / "targets.csv", lambda lines: [*lines, lines[1]])
    with pytest.raises(DataFormatError, match="appears twice"):
        read_trials(folder)


def test_constructor_validation(dataset):
    with pytest.raises(InputError, match="no rows"):
        TrialsDataset(np.array([]), np.array([]), np.array([]), np.array([]), {}, dataset.targets)
    with pytest.raises(InputError, match="units"):
        TrialsMeta(units="mm")
    bad = dict(dataset.joints)
    bad[Joint.HEAD] = bad[Joint.HEAD].copy()
    bad[Joint.HEAD][3, 1] = np.nan
    with pytest.raises(InputError, match="row 3: joint 'head'"):
        TrialsDataset(dataset.subject, dataset.trial, dataset.t, dataset.target, bad, dataset.targets)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-100, 100, allow_nan=False, allow_infinity=False), min_size=3, max_size=3))
def test_coordinates_survive_the_round_trip(tmp_path_factory, xyz):
    folder = tmp_path_factory.mktemp("rt")
    ds = TrialsDataset(
        np.array(["a"]),
        np.array(["1"]),
        np.array([0.0]),
        np.array(["t"]),
        {Joint.RIGHT_HAND: np.array([xyz])},
        {"t": np.array([1.0, 2.0, 3.0])},
    )
    back = read_trials(write_trials(ds, folder))
    assert np.allclose(back.joints[Joint.RIGHT_HAND], [xyz], atol=1e-6)


# -- hostile files (issue 8) and the staged write ---------------------------------------------------------
def test_files_with_a_byte_order_mark_are_read(folder, dataset):
    for name in ("trials.csv", "targets.csv", "meta.json"):
        path = folder / name
        path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert read_trials(folder).n_rows == dataset.n_rows


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('{"up": [1' + "0" * 400 + ", 0, 1]}", "out of range"),
        ('{"up": ' + "[" * 200 + "]" * 200 + "}", "nested deeper"),
        ('{"up": [0, 0]}', "'up' must be three numbers"),
        ('{"up": [1e200, 1e200, 0]}', "'up' must be three numbers"),
        ('{"up": [true, 0, 1]}', "'up' must be three numbers"),
        ('{"subjects": "s0"}', "'subjects' must be a list of texts"),
        ('{"frame": {"a": 1}}', "'frame' must be a text"),
        ("[1, 2]", "expected a JSON object"),
    ],
)
def test_bad_meta_json(folder, text, match):
    (folder / "meta.json").write_text(text)
    with pytest.raises(DataFormatError, match=match) as err:
        read_trials(folder)
    assert str(err.value).startswith(str(folder / "meta.json"))


def test_a_number_with_an_underscore_is_refused(folder):
    _set_cell(folder / "trials.csv", 1, "head_x", "0_277414")
    with pytest.raises(DataFormatError, match=r"line 2, column 'head_x': not a number: '0_277414'"):
        read_trials(folder)


def test_an_absurd_coordinate_names_line_and_column(folder):
    _set_cell(folder / "trials.csv", 3, "right_hand_z", "1e200")
    with pytest.raises(DataFormatError, match=r"line 4, column 'right_hand_z': 1e\+200 m is not a position"):
        read_trials(folder)
    _rewrite(folder / "targets.csv", lambda lines: [lines[0], lines[1].replace(",", ",-2e6,", 1)] + lines[2:])
    with pytest.raises(DataFormatError, match=r"targets\.csv: line 2"):
        read_trials(folder)


def test_a_repeated_column_is_refused(folder):
    # Before, a second right_hand_x column was silently ignored.
    _rewrite(folder / "trials.csv", lambda lines: [line + "," + line.split(",")[4] for line in lines])
    with pytest.raises(DataFormatError, match=r"column \d+ 'head_x' appears twice"):
        read_trials(folder)


def test_a_binary_or_folder_file(folder):
    (folder / "targets.csv").write_bytes(b"target,x\n\xff\xfe\x00")
    with pytest.raises(DataFormatError, match=r"targets\.csv: not UTF-8"):
        read_trials(folder)
    (folder / "targets.csv").unlink()
    (folder / "targets.csv").mkdir()
    with pytest.raises(DataFormatError, match=r"targets\.csv: is a folder"):
        read_trials(folder)


def test_the_dataset_appears_as_a_set(tmp_path, dataset, monkeypatch):
    # An interruption after trials.csv is written leaves no half dataset: the old one stays whole.
    import deixis.data.trials as trials_io

    out = write_trials(dataset, tmp_path / "ds")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    smaller = dataset.select(np.arange(3))

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(trials_io, "write_json", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_trials(smaller, out)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert read_trials(out).n_rows == dataset.n_rows


def test_write_refuses_a_folder_of_other_files(tmp_path, dataset):
    from deixis.errors import OutputError

    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    with pytest.raises(OutputError, match=r"notes\.txt"):
        write_trials(dataset, tmp_path / "mine")
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"


def _at(values, row, value):
    out = np.array(values, dtype=object if isinstance(value, str) else None)
    out[row] = value
    return out


@pytest.mark.parametrize(
    ("field", "make", "match"),
    [
        ("t", lambda ds: _at(ds.t, 2, 1e300), "row 2: t is not a finite"),
        ("subject", lambda ds: _at(ds.subject, 1, " "), "row 1: empty subject"),
        ("target", lambda ds: _at(ds.target, 0, "X"), "row 0: unknown target id 'X'"),
        ("arm", lambda ds: np.full(ds.n_rows, "both"), "row 0: arm must be 'right' or 'left'"),
        ("targets", lambda ds: {**ds.targets, "far": [1e7, 0, 0]}, "target 'far': expected 3 finite"),
        ("radius", lambda ds: {"nope": 1.0}, "radius given for unknown target"),
    ],
)
def test_each_named_check_says_its_rule(dataset, field, make, match):
    kw = {
        "subject": dataset.subject,
        "trial": dataset.trial,
        "t": dataset.t,
        "target": dataset.target,
        "joints": dict(dataset.joints),
        "targets": dict(dataset.targets),
    }
    kw[field] = make(dataset)
    with pytest.raises(InputError, match=match):
        TrialsDataset(**kw, meta=TrialsMeta())


def test_a_row_error_becomes_the_files_line(folder):
    # Line 3 made a second sample of line 2's trial, at the same time: t does not increase.
    lines = (folder / "trials.csv").read_text().splitlines()
    first, second = lines[1].split(","), lines[2].split(",")
    second[:4] = first[:4]  # subject, trial, t, target
    lines[2] = ",".join(second)
    (folder / "trials.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=r"trials\.csv: line 3: t does not increase"):
        read_trials(folder)


def test_mutated_datasets_are_read_or_refused(tmp_path, dataset):
    from strategies import mutated, read_or_refuse

    folder = write_trials(dataset.select(np.arange(4)), tmp_path / "seed")
    originals = {p: p.read_bytes() for p in folder.iterdir() if not p.name.startswith(".")}
    names = sorted(p.name for p in originals)

    @settings(max_examples=60, deadline=None)
    @given(which=st.sampled_from(names), data=st.data())
    def check(which, data):
        for path, content in originals.items():
            path.write_bytes(content)
        target = folder / which
        target.write_bytes(data.draw(mutated(originals[target])))
        read_or_refuse(read_trials, folder)

    check()
