"""Make the sample skeleton recordings in ``examples/`` with the project's own simulator.

One person stands at the origin facing +x (z up, metres), in the scene of ``examples/targets.csv``, and
points with the right arm at the cup, then the laptop, then the bananas (left arm), resting in between:
three gestures in about 13 s at 30 Hz with 3 mm joint noise. Each pointing carries the typical errors of
the paper's OpenNI trackers (the ALL-targets means of Tables 1-2: elbow-hand theta -11.2°, psi 9.6°;
head-hand -2.4°, -5.3°), so the paper's corrected models find the targets. Written as

- ``examples/pointing.csv`` — deixis skeleton CSV (``deixis gestures``, ``deixis resolve --skeleton``);
- ``examples/pointing_bag/`` — the same as a ROS 2 bag of ``/tf`` (MCAP storage) as ``openni_tracker``
  would record it (``deixis gestures examples/pointing_bag``, ``deixis ros play``).

Seeded, so running it again writes the same recordings::

    .venv/bin/python scripts/make_examples.py
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _targets() -> dict[str, tuple[float, float, float]]:
    with (EXAMPLES / "targets.csv").open(newline="", encoding="utf-8") as fh:
        return {
            row["label"]: (float(row["x"]), float(row["y"]), float(row["z"])) for row in csv.DictReader(fh)
        }


def main(argv: list[str] | None = None) -> int:
    """Write the sample recordings into ``--out`` (default ``examples/``) and print the true holds."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--out", type=Path, default=EXAMPLES, help="folder to write into (default: examples/)"
    )
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args(argv)

    import numpy as np

    from deixis.gesture.synthetic import Segment, scripted_stream
    from deixis.outputs import staged_directory
    from deixis.skeleton.readers import write_skeleton
    from deixis.skeleton.readers.rosbag import write_tf_bag

    where = _targets()
    # The paper's ALL-targets means (OpenNI) as the person's errors: what a corrected model expects.
    errors = {
        "elbow-hand": (float(np.deg2rad(-11.2)), float(np.deg2rad(9.6))),
        "head-hand": (float(np.deg2rad(-2.4)), float(np.deg2rad(-5.3))),
    }
    script = [
        Segment("rest", 1.5, posture="standing"),
        Segment("move", 0.6),
        Segment("point", 1.5, target=where["cup"], arm="right", errors=errors),
        Segment("move", 0.6),
        Segment("rest", 1.2, posture="standing"),
        Segment("move", 0.6),
        Segment("point", 1.5, target=where["laptop"], arm="right", errors=errors),
        Segment("move", 0.6),
        Segment("rest", 1.2, posture="standing"),
        Segment("move", 0.6),
        Segment("point", 1.5, target=where["bananas"], arm="left", errors=errors),
        Segment("move", 0.6),
        Segment("rest", 1.0, posture="standing"),
    ]
    stream, holds = scripted_stream(script, rate=30.0, noise=0.003, rng=args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    write_skeleton(stream, args.out / "pointing.csv")
    with staged_directory(args.out / "pointing_bag", names=lambda name: True) as tmp:
        # rosbags writes a bag into a folder that must not exist yet: give it one inside the staged folder,
        # then lift its files up.
        write_tf_bag(stream, tmp / "bag", storage="mcap")
        for item in (tmp / "bag").iterdir():
            item.rename(tmp / item.name)
        (tmp / "bag").rmdir()
    for hold in holds:
        print(f"true hold: {hold.arm} arm {hold.onset:.2f}-{hold.end:.2f} s")
    print(f"wrote {args.out / 'pointing.csv'} and {args.out / 'pointing_bag'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
