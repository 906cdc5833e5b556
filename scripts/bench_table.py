r"""The speed table of README.md and docs/PERCEPTION.md, from the JSON of several ``deixis bench`` runs.

Every row is the median over the runs of each run's median (``seconds``), with the range over the
runs, and its anchor's time and ratio the same way (the anchor was timed interleaved with it, in the
same process: :mod:`deixis.bench`). Runs made with ``--anchor open3d`` add the Open3D columns of the
perception rows. Usage (the commands the documents print)::

    for i in 1 2 3 4 5; do deixis bench resolve perception command --repeat 50 --json > bench-$i.json; done
    for i in 1 2 3; do .venv-anchors/bin/deixis bench perception --anchor open3d --repeat 50 --json \\
        > o3d-$i.json; done
    for i in 1 2 3 4 5; do deixis bench rgbd.loop --repeat 3 --json > rgbd-$i.json; done
    .venv/bin/python scripts/bench_table.py bench-*.json o3d-*.json rgbd-*.json
"""

from __future__ import annotations

import argparse
import json
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

#: Rows in the order printed, and how each is shown.
ROWS = (
    "resolve.cloud_300k",
    "resolve.scaling",
    "resolve.threads",
    "resolve.points_27",
    "perception.real_reestimated",
    "perception.real_tracked",
    "perception.reestimated",
    "perception.tracked",
    "perception.cloud",
    "command.resolve_objects",
    "command.resolve_targets",
    "command.segment",
    "command.segment_numba",
    "rgbd.loop",
)


def _ms(values: list[float]) -> str:
    """``median (low-high)`` of seconds, in milliseconds."""
    med = statistics.median(values) * 1e3
    lo, hi = min(values) * 1e3, max(values) * 1e3
    digits = 0 if med >= 100 else 1 if med >= 10 else 2
    return f"{med:.{digits}f} ({lo:.{digits}f}-{hi:.{digits}f})"


def _x(values: list[float], digits: int = 1) -> str:
    """``median x (low-high)`` of ratios."""
    med, lo, hi = statistics.median(values), min(values), max(values)
    d = digits if med < 100 else 0
    return f"{med:.{d}f}x ({lo:.{d}f}-{hi:.{d}f})"


def _inverse(values: list[float]) -> str:
    """``1/median (low-high)`` of speed-ups: the time as a fraction of the anchor's."""
    return f"1/{statistics.median(values):.0f} ({min(values):.0f}-{max(values):.0f})"


def _row(*cells: str) -> None:
    print("| " + " | ".join(cells) + " |")


def main() -> None:
    """Print the markdown table of the runs given."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("runs", nargs="+", type=Path, help="JSON files of deixis bench --json")
    args = parser.parse_args()
    results: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for path in args.runs:
        for r in json.loads(path.read_text(encoding="utf-8")):
            if r["description"].startswith("skipped"):
                continue
            results[r["name"]].append(r)
    print("| benchmark | what | time, ms | anchor | anchor, ms | time / anchor |")
    print("|---|---|---|---|---|---|")
    for name in ROWS:
        runs = [r for r in results.get(name, []) if "open3d_ms" not in r]
        o3d = [r for r in results.get(name, []) if "open3d_ms" in r]
        if not runs and not o3d:
            continue
        base = runs or o3d
        what = base[0]["description"]
        secs = [r["seconds"] for r in base]
        if name == "resolve.scaling":
            slope = [r["ns_per_point_3000k_20obj"] for r in base]
            spread = [r["largest_over_smallest"] for r in base]
            what = (
                "the kernel: ns a point at 3M points (20 objects); last column, the slowest case over the "
                "fastest (30k-3M points, 1-2000 objects)"
            )
            slope_ns = f"{statistics.median(slope):.2f} ns/point"
            _row(f"`{name}`", what, slope_ns, "", "", f"{statistics.median(spread):.2f}")
            continue
        anchor = base[0].get("anchor") or ""
        if base[0].get("anchor_seconds"):
            a_secs = [r["anchor_seconds"] for r in base]
            ratio = [r["seconds"] / r["anchor_seconds"] for r in base]
            _row(
                f"`{name}`", what, _ms(secs), anchor, _ms(a_secs), _x(ratio, 2 if name == "rgbd.loop" else 1)
            )
        else:
            _row(f"`{name}`", what, _ms(secs), "", "", "")
        if name == "resolve.cloud_300k":
            kern = [r["kernel_ms"] / 1e3 for r in base]
            kx = [r["kernel_x_memory_pass"] for r in base]
            mem = [r["memory_pass_ms"] / 1e3 for r in base]
            what = "D of every point, each object's minimum"
            _row("(its kernel)", what, _ms(kern), anchor, _ms(mem), _x(kx))
        if name == "rgbd.loop":
            seq = [r["sequential_loop_ms"] / 1e3 for r in base]
            seq_x = [r["sequential_ratio"] for r in base]
            what = "the same loop without threads (one thread, in order)"
            _row("", what, _ms(seq), anchor, _ms(a_secs), _x(seq_x, 2))
            dec = [r for r in base if "decoded_loop_ms" in r]
            if dec:
                what = "the same loop on frames decoded beforehand (as a live camera's come)"
                dec_s = [r["decoded_loop_ms"] / 1e3 for r in dec]
                dec_a = [r["anchor_seconds"] for r in dec]
                _row("", what, _ms(dec_s), anchor, _ms(dec_a), _x([r["decoded_ratio"] for r in dec], 2))
            cpu = [r["sequential_cpu_ms"] / 1e3 for r in base]
            mp_cpu = [r["mediapipe_cpu_ms"] / 1e3 for r in base]
            floor = [r["cpu_floor"] for r in base]
            what = "CPU time a frame, sequential loop: the ratio's floor when no second core is free"
            _row("", what, _ms(cpu), "MediaPipe alone, CPU time", _ms(mp_cpu), _x(floor, 2))
        if o3d:
            full = [r["open3d_ms"] / 1e3 for r in o3d]
            vox = [r["open3d_voxel_ms"] / 1e3 for r in o3d]
            f_x = [r["open3d_speedup"] for r in o3d]
            v_x = [r["open3d_voxel_speedup"] for r in o3d]
            mine = _ms([r["seconds"] for r in o3d])
            full_name = "Open3D 0.20, full resolution"
            _row("", "(the same, in the Open3D runs)", mine, full_name, _ms(full), _inverse(f_x))
            _row("", "", "", "Open3D 0.20, 1 cm voxels, 100 iterations", _ms(vox), _inverse(v_x))


if __name__ == "__main__":
    main()
