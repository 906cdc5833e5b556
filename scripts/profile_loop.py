r"""Where the CPU time of one ``deixis run`` frame goes, stage by stage, on the real RGB-D frames.

Each stage runs alone, in one thread, over the frames (after one untimed), and its median CPU time a
frame is printed (``time.thread_time``; for MediaPipe, whose graph runs on threads of its own, the
process's CPU time, its wall time and each of its threads' share). ``deixis bench rgbd.loop`` gives the
loop itself against MediaPipe alone; this says what the loop's CPU is made of, hence the ratio's floor
when no second core is free. Usage (docs/RGBD.md prints its output)::

    .venv/bin/python scripts/profile_loop.py [--data ../shared/data/rgbd-pointing] [--frames 30]
"""

from __future__ import annotations

import argparse
import itertools
import os
import time
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared"


def _idat(data: bytes) -> bytes:
    """The zlib stream of a PNG: its IDAT chunks joined."""
    pos, out = 8, []
    while pos < len(data):
        length = int.from_bytes(data[pos : pos + 4], "big")
        if data[pos + 4 : pos + 8] == b"IDAT":
            out.append(data[pos + 8 : pos + 8 + length])
        pos += 12 + length
    return b"".join(out)


def _cpu_ms(fn: Callable[[int], object], n: int) -> float:
    """Median thread CPU milliseconds of ``fn(i)`` for i in 1..n-1 (``fn(0)`` untimed)."""
    fn(0)
    times = []
    for i in range(1, n):
        t0 = time.thread_time()
        fn(i)
        times.append(time.thread_time() - t0)
    return 1000 * float(np.median(times))


def _thread_cpu() -> dict[str, float]:
    """CPU seconds of each thread of this process so far, by ``id name``."""
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for task in Path("/proc/self/task").iterdir():
        stat = (task / "stat").read_text()
        fields = stat.rsplit(")", 1)[1].split()
        out[f"{task.name} {stat[stat.index('(') + 1 : stat.rindex(')')]}"] = (
            int(fields[11]) + int(fields[12])
        ) / tick
    return out


def main() -> None:
    """Print the CPU milliseconds a frame of each stage."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--data", type=Path, default=SHARED / "data" / "rgbd-pointing")
    parser.add_argument("--model", type=Path, default=SHARED / "models" / "pose_landmarker_full.task")
    parser.add_argument("--frames", type=int, default=30)
    args = parser.parse_args()

    from deixis.perception.cloud import read_color, read_depth
    from deixis.perception.segment import SceneSegmenter, preset
    from deixis.pose.lift import lift_landmarks
    from deixis.pose.mediapipe import MediaPipePose
    from deixis.rgbd.sources import open_rgbd

    src = open_rgbd(args.data, fps=5)
    frames = list(itertools.islice(src.frames, args.frames))
    n = len(frames)
    names = [f.name for f in frames]
    color_png = [(args.data / "color" / f"{x}.png").read_bytes() for x in names]
    depth_png = [(args.data / "depth" / f"{x}.png").read_bytes() for x in names]

    def color(i: int) -> object:
        return read_color(args.data / "color" / f"{names[i]}.png")

    def depth(i: int) -> object:
        return read_depth(args.data / "depth" / f"{names[i]}.png")

    rows: list[tuple[str, float]] = [
        ("read: colour PNG (read_color: checks, OpenCV decode, BGR to RGB)", _cpu_ms(color, n)),
        ("read: depth PNG (read_depth)", _cpu_ms(depth, n)),
        ("  of which zlib's inflate, colour", _cpu_ms(lambda i: zlib.decompress(_idat(color_png[i])), n)),
        ("  of which zlib's inflate, depth", _cpu_ms(lambda i: zlib.decompress(_idat(depth_png[i])), n)),
    ]
    k = src.intrinsics
    with MediaPipePose(args.model, masks=True, video=True) as pose:
        people = [pose.detect(frames[0].color, timestamp_ms=0)]
        before, c0, t0 = _thread_cpu(), time.process_time(), time.perf_counter()
        for i in range(1, n):
            people.append(pose.detect(frames[i].color, timestamp_ms=200 * i))
        wall, cpu, after = time.perf_counter() - t0, time.process_time() - c0, _thread_cpu()
    rows.append(("MediaPipe detect, process CPU (its graph's threads included)", 1000 * cpu / (n - 1)))
    rows.append(("MediaPipe detect, wall", 1000 * wall / (n - 1)))
    for name, seconds in sorted(after.items()):
        share = seconds - before.get(name, 0.0)
        if share > 0.1 / 1000 * (n - 1):
            rows.append((f"  thread {name.split(' ', 1)[1]!r}", 1000 * share / (n - 1)))
    segmenter = SceneSegmenter(k, preset("realsense"), track=True, rng=0)
    rows.append(
        (
            "scene: segmentation (plane tracked)",
            _cpu_ms(lambda i: segmenter.segment(frames[i].depth, frames[i].color), n),
        )
    )

    def lift(i: int) -> object:
        if not people[i]:
            return None
        p = people[i][0]
        depth_m = np.asarray(frames[i].depth, dtype=np.float64) / 1000.0
        return lift_landmarks(p.pixels, p.confidence, depth_m, k.fx, k.fy, k.cx, k.cy, mask=p.mask)

    rows.append(("pose: the depth lift (depth in metres, 33 windows)", _cpu_ms(lift, n)))
    mask = np.zeros(k.shape, np.float32)
    copies = _cpu_ms(lambda i: (frames[i].color.copy(), mask.copy()), n)
    rows.append(("copies through the worker's shared memory (image in, mask out)", copies))
    print(f"CPU ms a frame, median over {n - 1} real frames ({args.data}), load {os.getloadavg()[0]:.2f}:")
    width = max(len(r[0]) for r in rows)
    for what, ms in rows:
        print(f"  {what:<{width}}  {ms:6.2f}")


if __name__ == "__main__":
    main()
