"""``deixis run``: the whole pipeline on RGB-D frames (a PNG folder or a ROS bag)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    @app.command("run")
    def run_cmd(
        source: Annotated[Path, typer.Argument(help="Folder with color/ and depth/ PNGs, or a ROS bag.")],
        pose_model: Annotated[
            Path | None,
            typer.Option(
                "--pose-model",
                help="MediaPipe pose_landmarker .task file (or $DEIXIS_POSE_MODEL).",
                dir_okay=False,
            ),
        ] = None,
        intrinsics: Annotated[
            Path | None,
            typer.Option(
                help="Intrinsics JSON (default: the one JSON in the folder / the bag's CameraInfo).",
                dir_okay=False,
            ),
        ] = None,
        ray: Annotated[
            str | None, typer.Option(help="Ray: elbow-hand (default) or head-hand; picks the preset model.")
        ] = None,
        model: Annotated[str | None, typer.Option(help="Preset or model JSON (default: NI-<ray>).")] = None,
        sensor: Annotated[str, typer.Option(help="Segmentation preset: kinect or realsense.")] = "kinect",
        fps: Annotated[float, typer.Option(help="Frame rate of a folder without times.csv.")] = 30.0,
        hold_time: Annotated[
            float, typer.Option("--hold-time", help="Delta t_g (s) of the gesture hold.")
        ] = 0.5,
        every_frame: Annotated[
            bool, typer.Option("--every-frame", help="Also resolve every frame's pose.")
        ] = False,
        d_thresh: Annotated[float, typer.Option("--d-thresh")] = 2.0,
        rule: Annotated[str, typer.Option(help="ratio, threshold or probability.")] = "ratio",
        ratio: Annotated[float, typer.Option()] = 0.5,
        annotate_dir: Annotated[
            Path | None,
            typer.Option("--annotate", help="Write annotated PNGs into this folder.", file_okay=False),
        ] = None,
        annotate_frames: Annotated[
            str | None, typer.Option("--annotate-frames", help="Only these frames (comma-separated names).")
        ] = None,
        annotate_scale: Annotated[
            float, typer.Option("--annotate-scale", help="Scale of the annotated PNGs.")
        ] = 1.0,
        rerun_path: Annotated[
            Path | None,
            typer.Option("--rerun", help="Also write a Rerun recording (.rrd) here.", dir_okay=False),
        ] = None,
        color_topic: Annotated[str | None, typer.Option(help="Bag colour Image topic.")] = None,
        depth_topic: Annotated[str | None, typer.Option(help="Bag aligned depth Image topic.")] = None,
        json_out: Annotated[
            bool,
            typer.Option("--json", help="JSON lines: one per gesture (and per frame with --every-frame)."),
        ] = False,
    ) -> None:
        """Find the person, their pointing gestures and the objects, and say which object is meant."""
        from rich.console import Console
        from rich.progress import Progress

        from deixis.cli.common import echo_json, model_for
        from deixis.errors import InputError
        from deixis.gesture.recognizer import GestureConfig
        from deixis.perception.intrinsics import load_intrinsics
        from deixis.perception.segment import preset
        from deixis.pose.mediapipe import default_model_path, missing_model_message
        from deixis.resolve.decide import ResolverConfig
        from deixis.rgbd.pipeline import RGBDPipeline
        from deixis.rgbd.sources import open_rgbd

        path = pose_model or default_model_path()
        if path is None:
            raise InputError(missing_model_message("--pose-model"))
        pm = model_for(ray, model)
        config = ResolverConfig(d_thresh=d_thresh, rule=rule, ratio=ratio)  # type: ignore[arg-type]
        src = open_rgbd(
            source,
            intrinsics=load_intrinsics(intrinsics) if intrinsics is not None else None,
            fps=fps,
            color_topic=color_topic,
            depth_topic=depth_topic,
        )
        if annotate_dir is not None:
            annotate_dir.mkdir(parents=True, exist_ok=True)
        if not 0.05 <= annotate_scale <= 4:
            raise InputError(f"--annotate-scale must be between 0.05 and 4, got {annotate_scale}")
        only = {n.strip() for n in annotate_frames.split(",")} if annotate_frames else None
        import time

        console = Console(stderr=True)
        n_gestures = 0
        n_frames = 0
        stage_times: list[dict[str, float]] = []
        started = time.perf_counter()
        with (
            RGBDPipeline(
                src.intrinsics, pm, str(path), gesture=GestureConfig(hold_time=hold_time), resolver=config,
                segment=preset(sensor), every_frame=every_frame,
            ) as pipeline,
            Progress(transient=True, disable=json_out, console=console) as progress,
            contextlib.ExitStack() as stack,
        ):  # fmt: skip
            viz = None
            if rerun_path is not None:
                from deixis.viz.rerun import RerunLogger

                viz = stack.enter_context(RerunLogger(rerun_path, src.intrinsics))
            task = progress.add_task(f"{src.description}", total=src.n_frames)
            frames: dict[str, Any] = {}
            depths: dict[str, Any] = {}
            for result in pipeline.run(_remember(src.frames, frames, depths)):
                progress.advance(task)
                if viz is not None:
                    viz.log(result, frames.get(result.name), depths.get(result.name))
                n_frames += result.name != "end"
                if result.timings:
                    stage_times.append(result.timings)
                if (
                    annotate_dir is not None
                    and result.name in frames
                    and (only is None or result.name in only)
                ):
                    from deixis.rgbd.annotate import write_annotated

                    image = frames[result.name]
                    path_png = annotate_dir / f"{result.name}.png"
                    write_annotated(path_png, image, result, src.intrinsics, scale=annotate_scale)
                for g in result.gestures:
                    n_gestures += 1
                    data = g.to_dict()
                    if json_out:
                        echo_json({"event": "gesture", "frame": result.name, **data})
                    else:
                        target = f" -> {data['target']}" if data.get("target") else ""
                        question = f"  {data['question']}" if data.get("question") else ""
                        when = f"{data['onset']:7.2f}-{data['end']:.2f} s"
                        typer.echo(f"{when}  {data['arm']} arm: {data['decision']}{target}{question}")
                if every_frame and json_out:
                    echo_json({"event": "frame", **result.to_dict()})
                elif every_frame and result.instant is not None:
                    r = result.instant
                    best = r.candidates[0] if r.candidates else None
                    d = f"{best.id} D={best.distance:.2f}" if best is not None else ""
                    typer.echo(f"  frame {result.name}: {r.decision} {r.target or ''} (best {d})")
        if not json_out:
            took = time.perf_counter() - started
            per = 1000 * took / max(n_frames, 1)
            rate = f"{n_frames} frames in {took:.1f} s ({per:.0f} ms/frame, with model load and compilation)"
            typer.echo(f"{n_gestures} gesture(s) in {src.description}; {rate}")
            steady = stage_times[1:] or stage_times
            if steady:
                import numpy as np

                med = {k: 1000 * float(np.median([t[k] for t in steady])) for k in steady[0]}
                typer.echo(
                    "median per frame after the first: "
                    + ", ".join(f"{k} {v:.1f} ms" for k, v in med.items())
                )


def _remember(frames: Iterator[Any], colors: dict[str, Any], depths: dict[str, Any]) -> Iterator[Any]:
    """Pass frames through, keeping the last few images for the annotations and the Rerun log."""
    for f in frames:
        colors[f.name] = f.color
        depths[f.name] = f.depth
        for store in (colors, depths):
            if len(store) > 4:
                store.pop(next(iter(store)))
        yield f
