"""``deixis segment``: a depth frame (and colour) -> the supporting plane and the objects on it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    @app.command("segment")
    def segment_cmd(
        depth: Annotated[
            Path,
            typer.Option(
                "--depth",
                "-d",
                help="16-bit depth PNG in millimetres, or a directory of them (a sequence: plane tracked).",
            ),
        ],
        intrinsics: Annotated[
            Path,
            typer.Option(
                "--intrinsics",
                "-k",
                help="Intrinsics JSON: {fx, fy, cx, cy, width, height} or Open3D/RealSense form.",
                dir_okay=False,
            ),
        ],
        output: Annotated[
            Path,
            typer.Option("--output", "-o", help="Scene file to write (.npz); a directory for a sequence."),
        ],
        color: Annotated[
            Path | None,
            typer.Option("--color", "-c", help="Aligned colour image (a directory for a sequence)."),
        ] = None,
        overlay: Annotated[
            Path | None, typer.Option("--overlay", help="Write an overlay PNG of the plane and objects.")
        ] = None,
        overlay_scale: Annotated[
            float, typer.Option("--overlay-scale", help="Resize the overlay by this factor.")
        ] = 1.0,
        preset: Annotated[
            str, typer.Option(help="Sensor settings: kinect (default) or realsense.")
        ] = "kinect",
        plane_threshold: Annotated[
            float | None, typer.Option("--plane-threshold", help="Plane inlier band in metres.")
        ] = None,
        min_points: Annotated[
            int | None, typer.Option("--min-points", help="Smallest object, in points.")
        ] = None,
        any_plane: Annotated[
            bool,
            typer.Option(
                "--any-plane", help="Take the largest plane of any orientation (default: roughly level)."
            ),
        ] = False,
        seed: Annotated[int, typer.Option(help="RANSAC seed.")] = 0,
        json_out: Annotated[bool, typer.Option("--json", help="Print the scene summary as JSON.")] = False,
    ) -> None:
        """Find the dominant (roughly level) plane and the objects standing on it in one depth frame."""
        from dataclasses import replace

        from deixis.cli.common import echo_json
        from deixis.perception.segment import preset as get_preset
        from deixis.perception.segment import segment_files

        config = get_preset(preset)
        plane_cfg = config.plane
        if plane_threshold is not None:
            plane_cfg = replace(plane_cfg, threshold=plane_threshold)
        if any_plane:
            plane_cfg = replace(plane_cfg, up_hint=None)
        config = replace(config, plane=plane_cfg)
        if min_points is not None:
            config = replace(config, min_points=min_points)
        results = segment_files(
            depth,
            intrinsics,
            output,
            color_path=color,
            overlay_path=overlay,
            overlay_scale=overlay_scale,
            config=config,
            rng=seed,
        )
        if json_out:
            for r in results:
                summary = r.scene.to_dict()
                summary["output"] = str(r.output)
                summary["overlay"] = str(r.overlay) if r.overlay is not None else None
                echo_json(summary)
            return
        from rich.console import Console

        console = Console()
        if len(results) > 1 or depth.is_dir():
            _print_sequence(console, results)
        else:
            _print_frame(console, results[0])


def _print_frame(console: Any, result: Any) -> None:
    from rich.table import Table

    plane = result.scene.plane
    if plane is not None:
        n = plane.normal
        console.print(
            f"plane: normal ({n[0]:+.3f}, {n[1]:+.3f}, {n[2]:+.3f}), camera {plane.offset:.3f} m "
            f"above it, {result.scene.meta.get('plane_inliers')} inliers"
        )
    table = Table(show_header=True, header_style="bold")
    for col in ("id", "points", "centroid (m)", "size w x d x h (cm)", "pixel box"):
        table.add_column(col)
    for o in result.scene.objects:
        c = o.centroid
        table.add_row(
            o.id,
            str(o.n_points),
            f"({c[0]:+.3f}, {c[1]:+.3f}, {c[2]:+.3f})",
            f"{o.extent[0] * 100:.0f} x {o.extent[1] * 100:.0f} x {o.height * 100:.0f}",
            "" if o.bbox is None else f"{o.bbox[0]},{o.bbox[1]}-{o.bbox[2]},{o.bbox[3]}",
        )
    console.print(table)
    for r in result.scene.rejected:
        console.print(f"[dim]rejected: {r.n_points} points, {r.reason}[/dim]")
    console.print(f"wrote {result.output}" + (f" and {result.overlay}" if result.overlay else ""))


def _print_sequence(console: Any, results: list[Any]) -> None:
    from collections import Counter

    from rich.table import Table

    table = Table(show_header=True, header_style="bold")
    for col in ("frame", "plane", "objects", "sizes w x h (cm)", "rejected"):
        table.add_column(col)
    counts: Counter[int] = Counter()
    for r in results:
        s = r.scene
        counts[len(s)] += 1
        tracked = "tracked" if str(s.meta.get("plane_tracked")) == "1" else "RANSAC"
        sizes = " ".join(f"{max(o.extent[:2]) * 100:.0f}x{o.height * 100:.0f}" for o in s.objects)
        table.add_row(r.output.stem, tracked, str(len(s)), sizes, str(len(s.rejected)))
    console.print(table)
    summary = ", ".join(f"{n} object(s): {c} frame(s)" for n, c in sorted(counts.items()))
    console.print(f"{len(results)} frames; {summary}")
