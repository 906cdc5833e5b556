"""``deixis gestures REC``: list the pointing gestures in a skeleton recording, without resolving them."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from deixis.cli.options import HoldTime, Json, Up, choice, number

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add ``deixis gestures`` to ``app``."""

    @app.command("gestures")
    def gestures_cmd(
        recording: Annotated[
            Path,
            typer.Argument(
                help="Skeleton recording: deixis CSV/JSONL, ROS 1 .bag, ROS 2 bag (folder, .db3, .mcap), "
                "Azure Kinect JSON, ATHCC trajectory.",
                exists=True,
            ),
        ],
        fmt: Annotated[
            str | None,
            typer.Option("--format", help="csv, jsonl, rosbag, azure or athcc (default: from the file)."),
        ] = None,
        up: Up = None,
        tracker: Annotated[
            str | None,
            typer.Option(
                help="Joint names of this tracker (openni, kinect_v1, kinect_v2, azure_kinect, mediapipe)."
            ),
        ] = None,
        mirrored: Annotated[
            bool | None,
            typer.Option(
                "--mirrored/--no-mirrored",
                help="Swap left and right (NITE's naming; default: the tracker's, openni mirrored).",
            ),
        ] = None,
        topic: Annotated[
            str | None, typer.Option(help="TF topic in a bag (default: /tf and /tf_static).")
        ] = None,
        at: Annotated[
            float | None,
            typer.Option(
                parser=number(),
                help="Request mode: the first gesture within --window seconds after this time (s).",
            ),
        ] = None,
        window: Annotated[
            float, typer.Option(parser=number(gt=0), help="T: the request window (s, > 0).")
        ] = 30.0,
        phi_g_deg: Annotated[
            float,
            typer.Option(
                "--phi-g-deg",
                parser=number(gt=0, lt=90),
                help="phi_g: least forearm angle from the vertical (deg, 0-90).",
            ),
        ] = 45.0,
        hold_time: HoldTime = 0.5,
        hold_radius: Annotated[
            float,
            typer.Option(
                "--hold-radius",
                parser=number(gt=0),
                help="How still: elbow and hand within this of their median (m, > 0).",
            ),
        ] = 0.05,
        min_elbow_angle_deg: Annotated[
            float,
            typer.Option(
                "--min-elbow-angle-deg",
                parser=number(ge=0, le=180),
                help="Extra: least elbow extension (deg, 0-180).",
            ),
        ] = 100.0,
        min_hand_offset: Annotated[
            float,
            typer.Option(
                "--min-hand-offset",
                parser=number(ge=0),
                help="Extra: least hand distance from the body axis (arm lengths, >= 0).",
            ),
        ] = 0.45,
        max_hand_drop: Annotated[
            float,
            typer.Option(
                "--max-hand-drop",
                parser=number(),
                help="Extra: most the hand may be below the shoulder (arm lengths).",
            ),
        ] = 0.55,
        no_elbow: Annotated[bool, typer.Option("--no-elbow", help="Switch the elbow condition off.")] = False,
        no_offset: Annotated[
            bool, typer.Option("--no-offset", help="Switch the hand-offset condition off.")
        ] = False,
        no_drop: Annotated[
            bool, typer.Option("--no-drop", help="Switch the hand-drop condition off.")
        ] = False,
        paper: Annotated[
            bool, typer.Option("--paper", help="The paper's two conditions only (all extra conditions off).")
        ] = False,
        min_confidence: Annotated[
            float,
            typer.Option(
                "--min-confidence",
                parser=number(ge=0, le=1),
                help="Joints below this confidence (0-1) count as missing.",
            ),
        ] = 0.3,
        fusion: Annotated[
            str,
            typer.Option(
                parser=choice("median", "mean", "first", "last"),
                help="Fuse the hold by: median (default), mean, first, last.",
            ),
        ] = "median",
        json_out: Json = False,
    ) -> None:
        """List the pointing gestures (paper Sec. 3.2) in a recording: person, arm, onset, end, ray.

        --json prints one JSON object per gesture, one per line.
        """
        import numpy as np

        from deixis.cli.common import echo_json, esc
        from deixis.gesture.pipeline import detect_recording
        from deixis.gesture.recognizer import GestureConfig

        config = GestureConfig(
            window=window,
            phi_g=float(np.deg2rad(phi_g_deg)),
            hold_time=hold_time,
            hold_radius=hold_radius,
            extend_radius=max(hold_radius, GestureConfig().extend_radius),
            min_elbow_angle=None if (paper or no_elbow) else float(np.deg2rad(min_elbow_angle_deg)),
            min_hand_offset=None if (paper or no_offset) else min_hand_offset,
            min_straight_offset=None if (paper or no_offset) else GestureConfig().min_straight_offset,
            max_hand_drop=None if (paper or no_drop) else max_hand_drop,
            min_thigh_distance=None if paper else GestureConfig().min_thigh_distance,
            phi_steep=None if paper else GestureConfig().phi_steep,
            min_confidence=min_confidence,
            fusion=fusion,  # type: ignore[arg-type]
        )
        options: dict[str, object] = {
            "up": up,
            "tracker": tracker,
            "mirrored": mirrored,
            "topic": topic,
        }
        stream, gestures = detect_recording(recording, fmt, config=config, start=at, **options)
        if json_out:
            for g in gestures:
                echo_json(g.to_dict())
            return
        from rich.console import Console
        from rich.table import Table

        console = Console()
        console = Console(width=max(console.width, 100))  # the table needs 100 columns
        summary = stream.describe()
        people, frames, duration = len(summary["people"]), summary["frames"], summary["duration"]
        console.print(
            f"[bold]{esc(recording.name)}[/bold]: {people} people, {frames} frames, {duration:.2f} s, "
            f"frame {esc(summary['frame'])}, up {np.round(stream.up, 3).tolist()}"
        )
        if not gestures:
            console.print("no pointing gesture detected")
            return
        table = Table(
            show_header=True, header_style="bold", caption="times in s; forearm angle from vertical"
        )
        columns = ("#", "person", "arm", "onset", "fired", "end", "hold", "frames", "forearm°", "direction")
        for col in columns:
            left = col in ("person", "arm", "direction")
            table.add_column(col, justify="left" if left else "right", no_wrap=True)
        for k, g in enumerate(gestures, start=1):
            d = g.to_dict()
            direction = "" if d["ray"] is None else " ".join(f"{v:+.2f}" for v in d["ray"]["direction"])
            table.add_row(
                str(k),
                esc(g.person),
                g.arm,
                f"{g.onset:.2f}",
                f"{g.fired:.2f}",
                f"{g.end:.2f}",
                f"{g.duration:.2f}",
                str(g.n_frames),
                f"{d['forearm_angle_deg']:.1f}",
                direction,
            )
        console.print(table)
