"""Safe outputs: every file and folder deixis writes appears whole or not at all.

One helper for the whole package, so every writer behaves the same:

- :func:`atomic_file` (and :func:`write_text`, :func:`write_bytes`, :func:`write_json`) writes into a
  hidden temporary file beside the target (``.NAME.XXXX.tmp``) and renames it onto the target only when
  the writing finished; on any exception, ``KeyboardInterrupt`` and the CLI's SIGTERM included, the
  temporary file is removed. Files get the usual ``0o666 & ~umask`` permissions (``mkstemp`` alone makes
  0600 files).
- :func:`staged_directory` does the same for a multi-file output: its files are written into a hidden
  temporary sibling folder, which replaces the target folder as a whole once every file is there. An
  existing target folder is replaced only when every entry in it is one deixis wrote there (listed in
  the :data:`MARKER` file every staged folder gets) or one of the new output's: deixis never deletes a
  file it did not write, such as notes a user added to an output folder.
- :func:`check_output` checks an output path before any long computation: that it can be written, that
  it is of the right kind (file or folder), and that it would not overwrite one of the command's inputs.

Errors are :class:`~deixis.errors.OutputError` (an :class:`~deixis.errors.InputError`: the path is the
user's), naming the path and what is wrong with it.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any, Literal, overload

from deixis.errors import OutputError

__all__ = [
    "MARKER",
    "atomic_file",
    "check_output",
    "staged_directory",
    "write_bytes",
    "write_json",
    "write_text",
]

#: The file every folder written through :func:`staged_directory` holds: it lists the entries deixis wrote,
#: so that a later run may replace the folder as a whole while it holds nothing else.
MARKER = ".deixis-output"
_MARKER_HEADER = "# written by deixis; a later run replaces this folder when it holds nothing but these:\n"

_umask_lock = threading.Lock()


def _umask() -> int:
    with _umask_lock:
        mask = os.umask(0)
        os.umask(mask)
    return mask


def _file_mode() -> int:
    """``0o666 & ~umask``: the mode ``open()`` would give a new file."""
    return 0o666 & ~_umask()


def _describe(err: OSError) -> str:
    return err.strerror or type(err).__name__


def _prepare_parent(target: Path) -> None:
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"{target}: cannot create its folder {target.parent}: {_describe(err)}") from err
    if target.is_dir():
        raise OutputError(f"{target}: is a folder, expected a file name")


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while a few renames run, so an interruption cannot split them."""
    can_block = hasattr(signal, "pthread_sigmask") and threading.current_thread() is threading.main_thread()
    if not can_block:
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@overload
def atomic_file(
    path: str | os.PathLike[str], mode: Literal["w"] = "w", *, newline: str | None = ""
) -> contextlib.AbstractContextManager[IO[str]]: ...
@overload
def atomic_file(
    path: str | os.PathLike[str], mode: Literal["wb"], *, newline: str | None = ""
) -> contextlib.AbstractContextManager[IO[bytes]]: ...
def atomic_file(
    path: str | os.PathLike[str], mode: Literal["w", "wb"] = "w", *, newline: str | None = ""
) -> contextlib.AbstractContextManager[IO[Any]]:
    """Open a temporary file beside ``path`` for writing; rename it onto ``path`` when the block ends.

    Text mode writes UTF-8 with ``newline`` as given (``""``: exactly what is written). The folder is
    created when missing. On any exception the temporary file is removed and ``path`` is untouched.
    """
    return _atomic_file(Path(path), mode, newline)


@contextlib.contextmanager
def _atomic_file(target: Path, mode: str, newline: str | None) -> Iterator[IO[Any]]:
    _prepare_parent(target)
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as err:
        raise OutputError(f"{target}: cannot write in {target.parent}: {_describe(err)}") from err
    tmp = Path(tmp_name)
    try:
        if mode == "wb":
            fh: IO[Any] = os.fdopen(fd, "wb")
        else:
            fh = os.fdopen(fd, "w", encoding="utf-8", newline=newline)
        with fh:
            yield fh
        tmp.chmod(_file_mode())
        try:
            tmp.replace(target)
        except OSError as err:
            raise OutputError(f"{target}: cannot write: {_describe(err)}") from err
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` atomically; return the path."""
    with atomic_file(path, "w") as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: str | os.PathLike[str], data: bytes | Iterable[bytes]) -> Path:
    """Write ``data`` (bytes, or an iterable of chunks) to ``path`` atomically; return the path."""
    with atomic_file(path, "wb") as fh:
        if isinstance(data, bytes | bytearray | memoryview):
            fh.write(data)
        else:
            for chunk in data:
                fh.write(chunk)
    return Path(path)


def write_json(path: str | os.PathLike[str], data: Any, *, indent: int | None = 2) -> Path:
    """Write ``data`` as strict JSON (no NaN or infinity) plus a newline to ``path`` atomically."""
    try:
        text = json.dumps(data, indent=indent, allow_nan=False)
    except ValueError as err:  # a NaN or infinity: json cannot write it, and we will not write invalid JSON
        raise OutputError(f"{path}: cannot write as JSON: {err}") from err
    return write_text(path, text + "\n")


# -- folders -------------------------------------------------------------------------------------------
def _entries(folder: Path) -> list[str]:
    try:
        return sorted(p.name for p in folder.iterdir())
    except OSError as err:
        raise OutputError(f"{folder}: cannot read the existing folder: {_describe(err)}") from err


def _written_before(folder: Path) -> set[str]:
    """The entries the :data:`MARKER` of ``folder`` says deixis wrote there (after its header line)."""
    try:
        lines = (folder / MARKER).read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return set()
    return {line for line in lines[1:] if line and "/" not in line}


def _replaceable(folder: Path, names: Callable[[str], bool] | None) -> list[str]:
    """The entries of an existing ``folder`` that forbid replacing it (empty: it may be replaced).

    Those that are neither listed in its :data:`MARKER` (deixis wrote them) nor accepted by ``names``.
    """
    entries = [name for name in _entries(folder) if name != MARKER]
    ours = _written_before(folder)
    return [name for name in entries if name not in ours and (names is None or not names(name))]


def _refuse_folder(folder: Path, foreign: Sequence[str]) -> OutputError:
    shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
    return OutputError(
        f"{folder}: the folder exists and holds files deixis did not write ({shown}); "
        "choose a new or empty folder"
    )


@contextlib.contextmanager
def staged_directory(
    path: str | os.PathLike[str], *, names: Iterable[str] | Callable[[str], bool] | None = None
) -> Iterator[Path]:
    """Yield a hidden temporary folder beside ``path``; move it onto ``path`` as a whole on success.

    ``names`` says which file names the output may hold (a collection, or a predicate): an existing
    ``path`` is replaced only if each of its entries is listed in its :data:`MARKER` or accepted by
    ``names`` (or, at the commit, is one of the new output's). On any
    exception the temporary folder is removed and ``path`` is untouched.
    """
    target = Path(path)
    accept = _name_predicate(names)
    if target.exists() and not target.is_dir():
        raise OutputError(f"{target}: exists and is not a folder")
    if target.is_dir() and (foreign := _replaceable(target, accept)):
        raise _refuse_folder(target, foreign)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    except OSError as err:
        raise OutputError(f"{target}: cannot create a folder in {target.parent}: {_describe(err)}") from err
    try:
        tmp.chmod(0o777 & ~_umask())  # mkdtemp makes 0700 folders
        yield tmp
        written = "".join(f"{name}\n" for name in _entries(tmp) if name != MARKER)
        (tmp / MARKER).write_text(_MARKER_HEADER + written, encoding="utf-8")
        _commit_folder(tmp, target, accept)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _name_predicate(names: Iterable[str] | Callable[[str], bool] | None) -> Callable[[str], bool] | None:
    if names is None or callable(names):
        return names
    allowed = frozenset(names) | {MARKER}
    return allowed.__contains__


def _commit_folder(tmp: Path, target: Path, accept: Callable[[str], bool] | None) -> None:
    new_names = set(_entries(tmp))

    def ours(name: str) -> bool:
        return name in new_names or (accept is not None and accept(name))

    with _signals_deferred():
        if target.is_dir():
            if foreign := _replaceable(target, ours):
                raise _refuse_folder(target, foreign)
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old.tmp", dir=target.parent))
            try:
                target.replace(old / target.name)
                tmp.replace(target)
            except OSError as err:
                if not target.exists() and (old / target.name).exists():
                    (old / target.name).replace(target)  # put the old output back
                shutil.rmtree(old, ignore_errors=True)
                raise OutputError(f"{target}: cannot replace the folder: {_describe(err)}") from err
            shutil.rmtree(old, ignore_errors=True)
        else:
            try:
                tmp.replace(target)
            except OSError as err:
                raise OutputError(f"{target}: cannot create the folder: {_describe(err)}") from err


# -- checks before the work ------------------------------------------------------------------------------
def _same_path(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return a.samefile(b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


def _inside(inner: Path, outer: Path) -> bool:
    try:
        inner.resolve().relative_to(outer.resolve())
    except ValueError:
        return False
    return True


def check_output(
    path: str | os.PathLike[str],
    *,
    kind: Literal["file", "folder"] = "file",
    inputs: Iterable[str | os.PathLike[str]] = (),
    option: str = "--output",
    names: Iterable[str] | Callable[[str], bool] | None = None,
) -> Path:
    """Check, before any long computation, that ``path`` can be written as a ``kind``; return it.

    Refuses (with :class:`~deixis.errors.OutputError` naming ``option`` and the path): a file output that
    is an existing folder, or a folder output that is an existing file; a path under a file; a folder that
    cannot be written; a file output that is one of ``inputs``; a folder output that is, or holds, one of
    ``inputs`` (replacing it would delete them); a folder output :func:`staged_directory` would refuse.
    Nothing is created.
    """
    target = Path(path)
    label = f"{option} {target}"
    if str(path) == "":
        raise OutputError(f"{option}: an empty path")
    if kind == "file" and target.is_dir():
        raise OutputError(f"{label}: is a folder, expected a file name")
    if kind == "folder" and target.exists() and not target.is_dir():
        raise OutputError(f"{label}: exists and is not a folder")
    # The nearest existing ancestor must be a folder we may write in.
    ancestor = target.parent if kind == "file" or not target.exists() else target
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"{label}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputError(f"{label}: cannot write in {ancestor} (permission denied)")
    if kind == "file" and target.exists() and not os.access(target, os.W_OK):
        # os.replace needs only the folder, but a read-only file is the user saying "keep this".
        raise OutputError(f"{label}: the file is read-only")
    for item in inputs:
        source = Path(item)
        if kind == "file" and _same_path(target, source):
            raise OutputError(f"{label}: would overwrite the input {source}")
        if kind == "folder" and (_same_path(target, source) or _inside(source, target)):
            raise OutputError(f"{label}: would replace the folder holding the input {source}")
    # Without names, the commit decides once the new file names are known.
    foreign = _replaceable(target, _name_predicate(names)) if kind == "folder" and target.is_dir() else []
    if foreign and names is not None:
        raise _refuse_folder(target, foreign)
    return target
