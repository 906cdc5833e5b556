"""deixis.outputs: files and folders appear whole or not at all, with normal modes, never over inputs."""

from __future__ import annotations

import math
import os
import stat

import pytest

from deixis.errors import InputError, OutputError
from deixis.outputs import (
    MARKER,
    atomic_file,
    check_output,
    staged_directory,
    write_bytes,
    write_json,
    write_text,
)


def _hidden(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


def test_files_get_the_mode_open_would_give(tmp_path):
    mask = os.umask(0o022)
    try:
        write_text(tmp_path / "a.txt", "x")
        write_bytes(tmp_path / "b.bin", [b"1", b"2"])
        write_json(tmp_path / "c.json", {"a": 1})
    finally:
        os.umask(mask)
    for name in ("a.txt", "b.bin", "c.json"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o644
    assert (tmp_path / "b.bin").read_bytes() == b"12"
    assert (tmp_path / "c.json").read_text() == '{\n  "a": 1\n}\n'


def test_an_exception_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    for exc in (RuntimeError, KeyboardInterrupt):
        with pytest.raises(exc), atomic_file(target) as fh:
            fh.write("new, half")
            raise exc
    assert target.read_text() == "old"
    assert _hidden(tmp_path) == []


def test_json_refuses_nan_instead_of_writing_invalid_json(tmp_path):
    with pytest.raises(OutputError, match="JSON"):
        write_json(tmp_path / "x.json", {"v": math.nan})
    assert list(tmp_path.iterdir()) == []


def test_a_folder_where_the_file_goes_is_one_clear_error(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(OutputError, match="is a folder"):
        write_text(tmp_path / "d", "x")
    (tmp_path / "f").write_text("")
    with pytest.raises(OutputError, match="cannot create its folder"):
        write_text(tmp_path / "f" / "x.txt", "x")
    assert issubclass(OutputError, InputError)


def test_staged_folder_appears_whole(tmp_path):
    target = tmp_path / "out"
    with staged_directory(target) as tmp:
        (tmp / "a.csv").write_text("1")
        assert not target.exists()
        (tmp / "b.png").write_bytes(b"2")
    assert sorted(p.name for p in target.iterdir()) == sorted(["a.csv", "b.png", MARKER])
    assert _hidden(tmp_path) == []


def test_staged_folder_is_removed_on_interrupt_and_the_old_output_kept(tmp_path):
    target = tmp_path / "out"
    with staged_directory(target) as tmp:
        (tmp / "a.csv").write_text("first")
    with pytest.raises(KeyboardInterrupt), staged_directory(target) as tmp:
        (tmp / "a.csv").write_text("second")
        raise KeyboardInterrupt
    assert (target / "a.csv").read_text() == "first"
    assert _hidden(tmp_path) == []


def test_staged_folder_replaces_its_own_output_but_never_foreign_files(tmp_path):
    ours = tmp_path / "ours"
    with staged_directory(ours) as tmp:
        (tmp / "old.csv").write_text("1")
    with staged_directory(ours) as tmp:
        (tmp / "new.csv").write_text("2")
    assert not (ours / "old.csv").exists()  # the marker says deixis wrote it
    (ours / "notes.txt").write_text("the user's, added later")
    with pytest.raises(OutputError, match=r"notes\.txt"), staged_directory(ours) as tmp:
        (tmp / "new.csv").write_text("3")
    assert (ours / "notes.txt").exists() and (ours / "new.csv").read_text() == "2"
    (ours / "notes.txt").unlink()
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "a.csv").write_text("same name as the new output")
    with staged_directory(plain, names={"a.csv"}) as tmp:
        (tmp / "a.csv").write_text("new")
    assert (plain / "a.csv").read_text() == "new"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    with pytest.raises(OutputError, match=r"thesis\.tex"), staged_directory(mine) as tmp:
        (tmp / "a.csv").write_text("x")
    assert (mine / "thesis.tex").read_text() == "precious"
    assert _hidden(tmp_path) == []


def test_check_output_refuses_before_the_work(tmp_path):
    source = tmp_path / "in.png"
    source.write_bytes(b"")
    with pytest.raises(OutputError, match="would overwrite the input"):
        check_output(source, inputs=[source], option="-o")
    with pytest.raises(OutputError, match="would replace the folder"):
        check_output(tmp_path, kind="folder", inputs=[source])
    with pytest.raises(OutputError, match="is a folder"):
        check_output(tmp_path, kind="file")
    with pytest.raises(OutputError, match="not a folder"):
        check_output(source, kind="folder")
    with pytest.raises(OutputError, match="is a file"):
        check_output(source / "deeper" / "x.csv")
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("")
    with pytest.raises(OutputError, match="did not write"):
        check_output(foreign, kind="folder", names={"figure7.png"})
    assert check_output(tmp_path / "new" / "x.csv") == tmp_path / "new" / "x.csv"
    assert not (tmp_path / "new").exists()  # nothing is created


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_check_output_refuses_a_folder_without_write_permission(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        with pytest.raises(OutputError, match="permission denied"):
            check_output(locked / "x.csv")
    finally:
        locked.chmod(0o755)
