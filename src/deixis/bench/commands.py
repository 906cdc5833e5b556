"""One-shot commands, warm: how long a user waits for ``deixis resolve`` and ``deixis segment``.

Each command runs as a fresh process (``python -m deixis ...``) on small inputs written to a temporary
folder: a joints file, four point targets, a segmented scene of the rendered tabletop (about 3,500
object points) and its 16-bit depth PNG. One untimed run first (Python's bytecode and numba's cache
are then warm, as after ``deixis warmup``), then the median of the timed runs. The anchor is ``deixis
--version``: the interpreter, numpy and the CLI starting, which every command pays.

The child processes run without ``PYTHONDONTWRITEBYTECODE`` (an installed package has its bytecode):
with it set, every process compiles some 650 modules from source first (about 1.3 s on this machine).
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from deixis.bench import BenchContext, BenchResult

__all__ = ["BENCHMARKS"]

START_UP = "deixis --version (the interpreter, numpy and the CLI starting)"
_inputs: dict[str, Path] = {}


def _files() -> dict[str, Path]:
    """The commands' inputs, written once per process into a temporary folder (removed at exit)."""
    if _inputs:
        return _inputs
    from deixis.perception.cloud import write_depth
    from deixis.perception.segment import segment_depth
    from deixis.sim.people import SyntheticPerson
    from deixis.sim.render import render, robot_camera, tabletop_scene

    folder = Path(tempfile.mkdtemp(prefix="deixis-bench-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    frame = render(tabletop_scene(0.05), robot_camera(), supersample=1, rng=0)
    scene = segment_depth(frame.depth, frame.intrinsics, rng=0)
    scene.save(folder / "scene.npz")
    write_depth(folder / "depth.png", frame.depth)
    k = frame.intrinsics
    (folder / "intrinsics.json").write_text(
        json.dumps({"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width, "height": k.height})
    )
    pose = SyntheticPerson(position=(2.0, 0.0, 0.0), facing=(-1.0, 0.0, 0.0)).point_at([1.0, 0.0, 0.8])
    joints: dict[str, list[float]] = {j.value: [float(v) for v in xyz] for j, xyz in pose.joints.items()}
    joints["up"] = [float(v) for v in pose.up]
    (folder / "joints.json").write_text(json.dumps(joints))
    rows = ["id,x,y,z", "cup,1.0,-0.02,0.8", "bowl,1.0,0.07,0.8", "can,1.2,0.3,0.8", "box,0.9,-0.4,0.8"]
    (folder / "targets.csv").write_text("\n".join(rows) + "\n")
    _inputs.update({p.stem: p for p in folder.iterdir()})
    _inputs["folder"] = folder
    return _inputs


def _run(cmd: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[3:])} failed: {done.stderr.strip()[-300:]}")
    return time.perf_counter() - t0


def _timed(args: list[str], runs: int) -> tuple[tuple[float, float, float], float]:
    """Wall times of ``python -m deixis ARGS``: (median, smallest, largest), and the anchor's median.

    ``runs`` runs (+1 untimed), each right after a run of ``deixis --version``. Taking turns, the
    command and its anchor see the same load (this machine's swings it many times over).
    """
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    cmd = [sys.executable, "-m", "deixis", *args]
    anchor = [sys.executable, "-m", "deixis", "--version"]
    times, base = [], []
    for i in range(runs + 1):
        t_anchor = _run(anchor, env)
        t = _run(cmd, env)
        if i:
            times.append(t)
            base.append(t_anchor)
    times.sort()
    base.sort()
    return (times[len(times) // 2], times[0], times[-1]), base[len(base) // 2]


def _command(name: str, what: str, args: list[str], ctx: BenchContext) -> BenchResult:
    runs = 2 if ctx.quick else 5
    (t, lo, hi), base = _timed(args, runs)
    shown = " ".join(a if "/" not in a else Path(a).name for a in args)
    extra: dict[str, float | str] = {"command": f"deixis {shown}"}
    return BenchResult(
        name, what, t, anchor=START_UP, anchor_seconds=base, seconds_range=(lo, hi), extra=extra
    )


def resolve_targets(ctx: BenchContext) -> BenchResult:
    """``deixis resolve --joints --targets``: one posture, four point targets."""
    f = _files()
    args = ["resolve", "-j", str(f["joints"]), "-t", str(f["targets"])]
    return _command("command.resolve_targets", "deixis resolve, one posture, 4 point targets", args, ctx)


def resolve_objects(ctx: BenchContext) -> BenchResult:
    """``deixis resolve --joints --objects scene.npz``: one posture, a segmented scene."""
    f = _files()
    n = int(np.load(f["scene"])["points"].shape[0])
    args = ["resolve", "-j", str(f["joints"]), "--objects", str(f["scene"])]
    what = f"deixis resolve, one posture, a scene of {n:,} points"
    return _command("command.resolve_objects", what, args, ctx)


def segment(ctx: BenchContext) -> BenchResult:
    """``deixis segment``: one 640x480 depth PNG to a scene file (the numpy front end, its default)."""
    f = _files()
    out = f["folder"] / "out.npz"
    args = ["segment", "-d", str(f["depth"]), "-k", str(f["intrinsics"]), "-o", str(out)]
    return _command("command.segment", "deixis segment, one 640x480 depth PNG", args, ctx)


def segment_numba(ctx: BenchContext) -> BenchResult:
    """``deixis segment --backend numba``: the same frame through the numba kernels (their start-up)."""
    f = _files()
    out = f["folder"] / "out-numba.npz"
    args = [
        "segment",
        "-d",
        str(f["depth"]),
        "-k",
        str(f["intrinsics"]),
        "-o",
        str(out),
        "--backend",
        "numba",
    ]
    what = "deixis segment --backend numba, the same PNG"
    return _command("command.segment_numba", what, args, ctx)


BENCHMARKS: dict[str, Any] = {
    "command.resolve_targets": resolve_targets,
    "command.resolve_objects": resolve_objects,
    "command.segment": segment,
    "command.segment_numba": segment_numba,
}
