"""The layers stay as drawn: the code's imports against the table of docs/ARCHITECTURE.md.

The table's ``imports`` column lists, per room, the rooms it may import; the rule (written under the
table) also allows the room itself, everything the listed rooms may import in turn, and the ground floor.
Every import counts, those inside functions included, since a lazy import ties two rooms as firmly.
"""

from __future__ import annotations

import ast
import re
from collections import defaultdict
from pathlib import Path

from strategies import REPO

SRC = REPO / "src" / "deixis"
TABLE = REPO / "docs" / "ARCHITECTURE.md"

#: Imports against the table that another branch removes (the readers engineer's). The integrator
#: empties this set when that branch is merged; the test fails while an entry here no longer exists.
KNOWN_VIOLATIONS: set[tuple[str, str]] = set()

#: Third-party names the imports column may mention (they are not rooms).
LIBRARIES = {"numpy", "numba", "opencv", "scipy", "matplotlib", "rosbags", "mediapipe", "cyclonedds", "rerun"}


def _room_of(path: Path) -> str:
    rel = path.relative_to(SRC)
    return f"{rel.parts[0]}/" if len(rel.parts) > 1 else rel.name


def _module_of(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def read_table() -> tuple[dict[str, set[str]], set[str]]:
    """``(room -> rooms its row lists, the ground floor)`` from docs/ARCHITECTURE.md."""
    lines = TABLE.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.replace(" ", "") == "|room|paper|holds|imports|")
    rows: dict[str, set[str]] = {}
    ground: set[str] = set()
    words_seen: dict[str, set[str]] = {}
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        names = re.findall(r"`([^`]+)`", cells[0])
        words = {w.strip("` ") for w in cells[3].split(",") if w.strip("` ") not in ("", "—")}
        for name in names:
            rows[name] = set()
            words_seen[name] = words
        if cells[3] == "—" and "ground floor" in cells[2]:
            ground.update(names)
    for name, words in words_seen.items():
        unknown = words - set(rows) - {w.rstrip("/") for w in rows} - LIBRARIES
        assert not unknown, f"{TABLE.name}: row {name}: {sorted(unknown)} name no room and no known library"
        rows[name] = {w if w in rows else f"{w}/" for w in words if w not in LIBRARIES}
    return rows, ground


def allowed(rows: dict[str, set[str]], ground: set[str]) -> dict[str, set[str]]:
    """Per room: itself, its listed rooms and what they may import in turn, and the ground floor."""
    out = {}
    for room in rows:
        seen, todo = {room}, list(rows[room])
        while todo:
            r = todo.pop()
            if r not in seen:
                seen.add(r)
                todo.extend(rows[r])
        out[room] = seen | ground
    return out


def code_imports() -> dict[str, set[str]]:
    """Per module of src/deixis: the deixis modules it imports (anywhere in the file)."""
    modules = {_module_of(p): p for p in SRC.rglob("*.py")}
    graph: dict[str, set[str]] = defaultdict(set)
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets = [
                    f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules else node.module
                    for a in node.names
                ]
            else:
                continue
            graph[name].update(t for t in targets if t in modules)
    return {m: graph[m] for m in modules}


def room_of_module(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "__init__.py"
    path = SRC.joinpath(*parts[1:])
    return f"{parts[1]}/" if path.is_dir() or len(parts) > 2 else f"{parts[1]}.py"


def test_the_table_names_every_room_and_no_other():
    rows, ground = read_table()
    rooms = {_room_of(p) for p in SRC.rglob("*.py")} - {"py.typed"}
    assert set(rows) == rooms
    assert ground == {"errors.py", "outputs.py", "parsing.py"}


def test_the_table_has_no_circle():
    rows, ground = read_table()
    for room, reach in allowed(rows, ground).items():
        for other in rows[room]:
            assert room not in allowed(rows, set())[other], f"{room} and {other} may import each other"
        assert reach


def test_rooms_import_only_what_the_table_allows():
    rows, ground = read_table()
    may = allowed(rows, ground)
    found = set()
    for module, targets in code_imports().items():
        room = room_of_module(module)
        for target in targets:
            other = room_of_module(target)
            if other not in may[room]:
                found.add((module, other.rstrip("/").removesuffix(".py")))
    new = found - KNOWN_VIOLATIONS
    gone = KNOWN_VIOLATIONS - found
    assert not new, (
        f"imports the table does not allow (fix the code, or the table and its reason): {sorted(new)}"
    )
    assert not gone, f"these known violations are fixed: remove them from KNOWN_VIOLATIONS: {sorted(gone)}"


def test_no_two_modules_import_each_other():
    graph = code_imports()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles = []
    counter = 0
    for root in graph:  # Tarjan's strongly connected components, iteratively
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        top = stack.pop()
                        on_stack.discard(top)
                        comp.append(top)
                        if top == node:
                            break
                    if len(comp) > 1:
                        circles.append(sorted(comp))
            elif child not in index:
                index[child] = low[child] = counter
                counter += 1
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(graph[child]))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    assert not circles, f"modules that import each other: {circles}"
