r"""OpenCV's PNG decoder against libspng's (pyspng) on the real RGB-D frames.

Is a faster inflater worth a dependency?

PNG decoding is most of what ``deixis run`` spends beyond MediaPipe on recorded frames (docs/RGBD.md,
``scripts/profile_loop.py``). This decodes the same colour and depth PNGs with both, checks that they
give the same pixels, and prints each one's median milliseconds a PNG over rounds taken in turn.
pyspng is not a dependency of deixis; install it beside the environment to run this (docs/RGBD.md)::

    .tools/bin/uv pip install --quiet --no-deps --target /tmp/spng pyspng
    PYTHONPATH=/tmp/spng .venv/bin/python scripts/png_decoders.py [--data ../shared/data/rgbd-pointing]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

SHARED = Path(__file__).resolve().parents[1] / ".." / "shared"


def main() -> None:
    """Decode with both, check the pixels agree, print the medians."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=SHARED / "data" / "rgbd-pointing")
    parser.add_argument("--frames", type=int, default=20, help="colour and depth PNGs of each (default 20)")
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    try:
        import pyspng
    except ImportError:
        sys.exit("png_decoders: pyspng is not installed (see this script's docstring)")
    files = sorted((args.data / "color").glob("*.png"))[: args.frames]
    files += sorted((args.data / "depth").glob("*.png"))[: args.frames]
    if not files:
        sys.exit(f"png_decoders: no color/*.png or depth/*.png in {args.data}")
    blobs = [f.read_bytes() for f in files]
    cv2.setNumThreads(1)

    def opencv(blob: bytes) -> np.ndarray:
        return cv2.imdecode(np.frombuffer(blob, np.uint8), cv2.IMREAD_UNCHANGED)

    for path, blob in zip(files, blobs, strict=True):  # the same pixels (OpenCV's colour is BGR)
        a, s = opencv(blob), pyspng.load(blob)
        same = np.array_equal(a, s[..., 0]) if a.ndim == 2 else np.array_equal(a[..., ::-1], s)
        if not same:
            sys.exit(f"png_decoders: the decoders disagree on {path}")
    decoders: dict[str, Callable[[bytes], object]] = {"opencv": opencv, "pyspng": pyspng.load}
    times: dict[str, list[float]] = {name: [] for name in decoders}
    for _ in range(args.rounds):
        for name, decode in decoders.items():
            t0 = time.perf_counter()
            for blob in blobs:
                decode(blob)
            times[name].append((time.perf_counter() - t0) / len(blobs) * 1e3)
    cells = ", ".join(f"{name} {statistics.median(v):.2f}" for name, v in times.items())
    ratio = statistics.median(times["pyspng"]) / statistics.median(times["opencv"])
    what = f"ms a PNG, median of {args.rounds} rounds over {len(blobs)} PNGs"
    print(f"{what}: {cells} (pyspng/opencv {ratio:.2f})")


if __name__ == "__main__":
    main()
