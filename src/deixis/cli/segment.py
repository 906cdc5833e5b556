"""``deixis segment``: a depth frame (and colour) -> the supporting plane and the objects on it."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated, Any, Literal

import typer

from deixis.cli.options import Json, Seed, choice, integer, number
from deixis.errors import InputError
from deixis.outputs import check_output

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add ``deixis segment`` to ``app``."""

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
            typer.Option(
                "--output",
                "-o",
                help="Scene file to write (.npz); a folder for a sequence (it appears whole, once every "
                "frame is written).",
            ),
        ],
        color: Annotated[
            Path | None,
            typer.Option("--color", "-c", help="Aligned colour image (a directory for a sequence)."),
        ] = None,
        overlay: Annotated[
            Path | None,
            typer.Option(
                "--overlay", help="Write an overlay PNG of the plane and objects (a folder for a sequence)."
            ),
        ] = None,
        overlay_scale: Annotated[
            float,
            typer.Option(
                "--overlay-scale", parser=number(gt=0, le=4), help="Resize the overlay by this factor (0-4]."
            ),
        ] = 1.0,
        preset: Annotated[
            str, typer.Option(help="Sensor settings: kinect (default) or realsense.")
        ] = "kinect",
        plane_threshold: Annotated[
            float | None,
            typer.Option("--plane-threshold", parser=number(gt=0), help="Plane inlier band in metres (> 0)."),
        ] = None,
        min_points: Annotated[
            int | None,
            typer.Option(
                "--min-points", parser=integer(ge=1, le=10**8), help="Smallest object, in points (>= 1)."
            ),
        ] = None,
        any_plane: Annotated[
            bool,
            typer.Option(
                "--any-plane", help="Take the largest plane of any orientation (default: roughly level)."
            ),
        ] = False,
        backend: Annotated[
            str,
            typer.Option(
                parser=choice("auto", "numpy", "numba"),
                help="Kernels: numpy (no start-up, one frame), numba (fast per frame, a sequence) or auto "
                "(numpy for one PNG up to 3840x2160, numba for a folder or a larger image). The objects "
                "are the same.",
            ),
        ] = "auto",
        seed: Seed = 0,
        json_out: Json = False,
    ) -> None:
        """Find the dominant (roughly level) plane and the objects standing on it in one depth frame.

        --json prints the scene summary, one JSON object per frame and line.
        """
        from dataclasses import replace

        from deixis.cli.common import echo_json
        from deixis.perception.segment import preset as get_preset

        sequence = depth.is_dir()
        kind: Literal["file", "folder"] = "folder" if sequence else "file"
        inputs = [p for p in (depth, color, intrinsics) if p is not None]
        check_output(output, kind=kind, inputs=inputs, names=_is_scene)
        if overlay is not None:
            if _same(overlay, output):
                raise InputError(f"--overlay {overlay}: the same path as --output")
            check_output(overlay, kind=kind, inputs=[*inputs, output], option="--overlay", names=_is_png)

        config = get_preset(preset)
        plane_cfg = config.plane
        if plane_threshold is not None:
            plane_cfg = replace(plane_cfg, threshold=plane_threshold)
        if any_plane:
            plane_cfg = replace(plane_cfg, up_hint=None)
        config = replace(config, plane=plane_cfg)
        if min_points is not None:
            config = replace(config, min_points=min_points)
        chosen = None if backend == "auto" else backend
        results = _segment(depth, intrinsics, output, color, overlay, overlay_scale, config, seed, chosen)
        if json_out:
            for r in results:
                summary = r.scene.to_dict()
                summary["output"] = str(r.output)
                summary["overlay"] = str(r.overlay) if r.overlay is not None else None
                echo_json(summary)
            return
        from rich.console import Console

        console = Console()
        if len(results) > 1 or sequence:
            _print_sequence(console, results)
        else:
            _print_frame(console, results[0])


def _is_scene(name: str) -> bool:
    return name.endswith(".npz")


def _is_png(name: str) -> bool:
    return name.endswith(".png")


def _same(a: Path, b: Path) -> bool:
    return a.resolve() == b.resolve()


def _segment(
    depth: Path,
    intrinsics: Path,
    output: Path,
    color: Path | None,
    overlay: Path | None,
    overlay_scale: float,
    config: Any,
    seed: int,
    backend: Any,
) -> list[Any]:
    """:func:`deixis.perception.segment.segment_files`, with a sequence's folders staged.

    Staged, they appear whole (a bad 4th frame leaves no 3 outputs behind) and replace an earlier run's as a
    whole.
    """
    from dataclasses import replace

    from deixis.outputs import staged_directory
    from deixis.perception.segment import segment_files

    if not depth.is_dir():
        return segment_files(
            depth, intrinsics, output, color_path=color, overlay_path=overlay, overlay_scale=overlay_scale,
            config=config, rng=seed, backend=backend,
        )  # fmt: skip
    with contextlib.ExitStack() as stack:
        scenes = stack.enter_context(staged_directory(output, names=_is_scene))
        overlays = None if overlay is None else stack.enter_context(staged_directory(overlay, names=_is_png))
        results = segment_files(
            depth, intrinsics, scenes, color_path=color, overlay_path=overlays, overlay_scale=overlay_scale,
            config=config, rng=seed, backend=backend,
        )  # fmt: skip
    return [
        replace(
            r,
            output=output / r.output.name,
            overlay=None if overlay is None or r.overlay is None else overlay / r.overlay.name,
        )
        for r in results
    ]


def _print_frame(console: Any, result: Any) -> None:
    from rich.table import Table

    from deixis.cli.common import esc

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
            esc(o.id),
            str(o.n_points),
            f"({c[0]:+.3f}, {c[1]:+.3f}, {c[2]:+.3f})",
            f"{o.extent[0] * 100:.0f} x {o.extent[1] * 100:.0f} x {o.height * 100:.0f}",
            "" if o.bbox is None else f"{o.bbox[0]},{o.bbox[1]}-{o.bbox[2]},{o.bbox[3]}",
        )
    console.print(table)
    for r in result.scene.rejected:
        console.print(f"[dim]rejected: {r.n_points} points, {esc(r.reason)}[/dim]")
    console.print(f"wrote {esc(result.output)}" + (f" and {esc(result.overlay)}" if result.overlay else ""))


def _print_sequence(console: Any, results: list[Any]) -> None:
    from collections import Counter

    from rich.table import Table

    from deixis.cli.common import esc

    table = Table(show_header=True, header_style="bold")
    for col in ("frame", "plane", "objects", "sizes w x h (cm)", "rejected"):
        table.add_column(col)
    counts: Counter[int] = Counter()
    for r in results:
        s = r.scene
        counts[len(s)] += 1
        tracked = "tracked" if str(s.meta.get("plane_tracked")) == "1" else "RANSAC"
        sizes = " ".join(f"{max(o.extent[:2]) * 100:.0f}x{o.height * 100:.0f}" for o in s.objects)
        table.add_row(esc(r.output.stem), tracked, str(len(s)), sizes, str(len(s.rejected)))
    console.print(table)
    summary = ", ".join(f"{n} object(s): {c} frame(s)" for n, c in sorted(counts.items()))
    console.print(f"{len(results)} frames; {summary}")
