"""ROS 2 parameters files: which sections apply, conversion, and one clear error for every bad file."""

from __future__ import annotations

from pathlib import Path

import pytest

from deixis.errors import DataFormatError
from deixis.ros.params import Param, read_params_file


def _positive(value: float) -> None:
    if not value > 0:
        raise ValueError(f"must be positive, got {value!r}")


def _choice(value: str) -> None:
    if value not in ("fired", "final"):
        raise ValueError(f"expected one of fired, final, got {value!r}")


SPEC = {
    "hold_time": Param("float", _positive),
    "count": Param("int"),
    "trigger": Param("str", _choice),
    "mirrored": Param("bool"),
    "up": Param("vector"),
    "targets": Param("path"),
}


def _file(tmp_path: Path, text: str, name: str = "params.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_the_node_section_is_read_and_converted(tmp_path: Path) -> None:
    path = _file(
        tmp_path,
        "deixis:\n  ros__parameters:\n    hold_time: 1\n    count: 3\n    trigger: final\n"
        "    mirrored: yes\n    up: [0, 0, 1]\n    targets: t.csv\n"
        "other_node:\n  ros__parameters:\n    x: 1\n",
    )
    assert read_params_file(path, SPEC) == {
        "hold_time": 1.0,
        "count": 3,
        "trigger": "final",
        "mirrored": True,
        "up": "0.0,0.0,1.0",
        "targets": "t.csv",
    }
    assert isinstance(read_params_file(path, SPEC)["hold_time"], float)


@pytest.mark.parametrize(
    ("key", "node", "namespace", "applies"),
    [
        ("deixis", "deixis", "/", True),
        ("/deixis", "deixis", "/", True),
        ("/robot1/deixis", "deixis", "/robot1", True),
        ("/robot1/deixis", "deixis", "/", False),
        ("deixis", "deixis", "/robot1", False),
        ("/**", "deixis", "/robot1", True),
        ("/**/deixis", "deixis", "/a/b", True),
        ("/**/deixis", "deixis", "/", True),
        ("/robot1/*", "deixis", "/robot1", True),
        ("/*", "deixis", "/robot1", False),
        ("/dei*", "deixis", "/", True),
    ],
)
def test_node_name_keys_and_wildcards(
    tmp_path: Path, key: str, node: str, namespace: str, applies: bool
) -> None:
    path = _file(tmp_path, f"{key}:\n  ros__parameters:\n    count: 7\n")
    if applies:
        assert read_params_file(path, SPEC, node_name=node, namespace=namespace) == {"count": 7}
    else:
        with pytest.raises(DataFormatError, match="no parameters for node"):
            read_params_file(path, SPEC, node_name=node, namespace=namespace)


def test_sections_apply_in_file_order(tmp_path: Path) -> None:
    path = _file(
        tmp_path,
        "/**:\n  ros__parameters:\n    count: 1\n    hold_time: 0.2\n"
        "deixis:\n  ros__parameters:\n    count: 2\n"
        "empty_for_us:\n  ros__parameters:\n",
    )
    assert read_params_file(path, SPEC) == {"count": 2, "hold_time": 0.2}


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("deixis:\n  ros__parameters:\n    count: [1, 2\n", r"line 4, column 1: not a YAML parameters file"),
        ("deixis:\n  ros__parameters:\n    count: 1\n    count: 2\n", "duplicate key"),
        ("- deixis\n", "expected a ROS 2 parameters file .* got a list"),
        ("", "got an empty file"),
        ("deixis:\n  count: 1\n", r"deixis: expected ros__parameters:, got 'count'"),
        ("deixis:\n  ros__parameters: {}\n  extra: 1\n", "unknown key 'extra'"),
        ("deixis:\n  ros__parameters: [1]\n", "expected name: value pairs"),
        (
            "deixis:\n  ros__parameters:\n    hold_tme: 1\n",
            r"deixis.ros__parameters.hold_tme: unknown parameter",
        ),
        ("deixis:\n  ros__parameters:\n    hold_time: soon\n", r"hold_time: expected a number, got 'soon'"),
        ("deixis:\n  ros__parameters:\n    hold_time: .inf\n", "hold_time: expected a number, got inf"),
        ("deixis:\n  ros__parameters:\n    hold_time: 1e400\n", "hold_time: expected a number"),
        ("deixis:\n  ros__parameters:\n    hold_time: true\n", "hold_time: expected a number, got True"),
        ("deixis:\n  ros__parameters:\n    hold_time: -1\n", r"hold_time: must be positive, got -1.0"),
        ("deixis:\n  ros__parameters:\n    count: 2.5\n", "count: expected a whole number"),
        (
            "deixis:\n  ros__parameters:\n    trigger: soon\n",
            "trigger: expected one of fired, final, got 'soon'",
        ),
        ("deixis:\n  ros__parameters:\n    trigger: 5\n", "trigger: expected a string, got 5"),
        ("deixis:\n  ros__parameters:\n    mirrored: maybe\n", "mirrored: expected true or false"),
        ("deixis:\n  ros__parameters:\n    up: [0, 1]\n", "up: expected three numbers"),
        ("deixis:\n  ros__parameters:\n    up: [0, 1, x]\n", "up: expected three numbers"),
        ("deixis:\n  ros__parameters:\n    up: '0,0,nan'\n", "up: expected three numbers"),
        ("deixis:\n  ros__parameters:\n    nested:\n      count: 1\n", r"unknown parameter 'nested.count'"),
        (
            "other:\n  ros__parameters:\n    count: 1\n",
            r"no parameters for node '/deixis'; the file has sections 'other'",
        ),
        ("deixis:\n  ros__parameters:\n    " + "[" * 5000 + "\n", "params.yaml"),
        ("deixis:\n  ros__parameters: &p\n    loop: *p\n", "nested deeper than 8"),
        (
            "x: &a {k0: 1, k1: 1}\ny: &b {k0: *a, k1: *a}\nz: &c {k0: *b, k1: *b}\nw: &d {k0: *c, k1: *c}\n"
            "v: &e {k0: *d, k1: *d}\nu: &f {k0: *e, k1: *e}\n"
            "deixis:\n  ros__parameters: {a: *f, b: *f, c: *f, d: *f, e: *f, f: *f, g: *f, h: *f,"
            " i: *f, j: *f, k: *f, l: *f, m: *f, n: *f, o: *f, p: *f, q: *f}\n",
            "more than 1000 parameters",
        ),
    ],
)
def test_bad_files_are_one_error_naming_the_file_and_key(tmp_path: Path, text: str, match: str) -> None:
    path = _file(tmp_path, text)
    with pytest.raises(DataFormatError, match=match) as err:
        read_params_file(path, SPEC)
    message = str(err.value)
    assert message.startswith(str(path)) and "\n" not in message and len(message) < 600


def test_files_that_are_not_text(tmp_path: Path) -> None:
    with pytest.raises(DataFormatError, match="not found"):
        read_params_file(tmp_path / "missing.yaml", SPEC)
    with pytest.raises(DataFormatError, match="is a folder"):
        read_params_file(tmp_path, SPEC)
    raw = tmp_path / "raw.yaml"
    raw.write_bytes(b"deixis:\n  ros__parameters:\n    trigger: \xff\n")
    with pytest.raises(DataFormatError, match="not UTF-8"):
        read_params_file(raw, SPEC)
    big = tmp_path / "big.yaml"
    big.write_text("# " + "x" * (1 << 20) + "\n")
    with pytest.raises(DataFormatError, match="more than"):
        read_params_file(big, SPEC)
    bom = tmp_path / "bom.yaml"
    bom.write_text("\ufeffdeixis:\n  ros__parameters:\n    count: 4\n", encoding="utf-8")
    assert read_params_file(bom, SPEC) == {"count": 4}


def test_the_nodes_own_parameters_refuse_an_up_whose_norm_would_overflow(tmp_path: Path) -> None:
    """Found by `make fuzz`: ``up: [1e200, 0, 1]`` passed the reader and overflowed in numpy's norm."""
    from deixis.cli.ros import _run_parameters

    spec = {k: param for k, (_, param) in _run_parameters().items()}
    path = _file(tmp_path, "deixis:\n  ros__parameters:\n    up: [1e200, 0, 1]\n")
    with pytest.raises(DataFormatError, match=r"ros__parameters.up: up must be .* within \+-1e6"):
        read_params_file(path, spec)
