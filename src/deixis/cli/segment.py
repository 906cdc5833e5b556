"""``deixis segment``: a depth frame (and colour) -> the supporting plane and the objects on it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    @app.command("segment")
    def segment_cmd(
        depth: Annotated[
            Path, typer.Option("--depth", "-d", help="16-bit depth PNG in millimetres.", dir_okay=False)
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
            Path, typer.Option("--output", "-o", help="Scene file to write (.npz).", dir_okay=False)
        ],
        color: Annotated[
            Path | None, typer.Option("--color", "-c", help="Aligned colour image.", dir_okay=False)
        ] = None,
        overlay: Annotated[
            Path | None, typer.Option("--overlay", help="Write an overlay PNG of the plane and objects.")
        ] = None,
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
        result = segment_files(
            depth, intrinsics, output, color_path=color, overlay_path=overlay, config=config, rng=seed
        )
        summary = result.scene.to_dict()
        summary["output"] = str(result.output)
        summary["overlay"] = str(result.overlay) if result.overlay is not None else None
        if json_out:
            echo_json(summary)
            return
        from rich.console import Console
        from rich.table import Table

        console = Console()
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
