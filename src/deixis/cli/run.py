"""``deixis run``: the whole pipeline on RGB-D frames (a PNG folder or a ROS bag).

The command parses, checks its outputs, calls :func:`deixis.rgbd.pipeline.run_pipeline` and prints: a
line per gesture (or JSON lines), a progress bar on stderr, and the rate and median stage times at the
end.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated, Any

import typer

from deixis.cli.options import DThresh, HoldTime, Model, Ratio, Ray, Rule, number

__all__ = ["register"]


def _frame_names(text: str) -> frozenset[str]:
    names = frozenset(n.strip() for n in text.split(","))
    if "" in names:
        raise typer.BadParameter(f"expected comma-separated frame names or numbers, got {text!r}")
    return names


def register(app: typer.Typer) -> None:
    """Add ``deixis run`` to ``app``."""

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
        ray: Ray = None,
        model: Model = None,
        sensor: Annotated[str, typer.Option(help="Segmentation preset: kinect or realsense.")] = "kinect",
        fps: Annotated[
            float, typer.Option(parser=number(gt=0), help="Frame rate of a folder without times.csv (> 0).")
        ] = 30.0,
        hold_time: HoldTime = 0.5,
        every_frame: Annotated[
            bool, typer.Option("--every-frame", help="Also resolve every frame's pose.")
        ] = False,
        d_thresh: DThresh = 2.0,
        rule: Rule = "ratio",
        ratio: Ratio = 0.5,
        annotate_dir: Annotated[
            Path | None,
            typer.Option(
                "--annotate",
                help="Write annotated PNGs into this folder (it appears whole when the run ends).",
                file_okay=False,
            ),
        ] = None,
        annotate_frames: Annotated[
            Any,  # frozenset[str] | None
            typer.Option(
                "--annotate-frames",
                parser=_frame_names,
                metavar="A,B,...",
                help="Only these frames: names or numbers (8 is 00008), comma-separated.",
            ),
        ] = None,
        annotate_scale: Annotated[
            float,
            typer.Option(
                "--annotate-scale", parser=number(ge=0.05, le=4), help="Scale of the annotated PNGs (0.05-4)."
            ),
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

        from deixis.cli.common import echo_json, esc, model_for
        from deixis.errors import InputError
        from deixis.gesture.recognizer import GestureConfig
        from deixis.outputs import check_output
        from deixis.perception.intrinsics import load_intrinsics
        from deixis.perception.segment import preset
        from deixis.pose.mediapipe import default_model_path, missing_model_message
        from deixis.resolve.decide import ResolverConfig
        from deixis.rgbd.pipeline import FrameResult
        from deixis.rgbd.run import run_pipeline
        from deixis.rgbd.sources import open_rgbd

        path = pose_model or default_model_path()
        if path is None:
            raise InputError(missing_model_message("--pose-model"))
        inputs = [p for p in (source, Path(path), intrinsics) if p is not None]
        if annotate_dir is not None:
            check_output(
                annotate_dir,
                kind="folder",
                inputs=inputs,
                option="--annotate",
                names=lambda n: n.endswith(".png"),
            )
        if rerun_path is not None:
            check_output(rerun_path, kind="file", inputs=inputs, option="--rerun")
        pm = model_for(ray, model)
        config = ResolverConfig(d_thresh=d_thresh, rule=rule, ratio=ratio)  # type: ignore[arg-type]
        src = open_rgbd(
            source,
            intrinsics=load_intrinsics(intrinsics) if intrinsics is not None else None,
            fps=fps,
            color_topic=color_topic,
            depth_topic=depth_topic,
        )
        console = Console(stderr=True)
        with contextlib.ExitStack() as stack:
            sinks: list[Any] = []
            if rerun_path is not None:
                from deixis.viz.rerun import RerunLogger

                sinks.append(stack.enter_context(RerunLogger(rerun_path, src.intrinsics)))
            progress = stack.enter_context(Progress(transient=True, disable=json_out, console=console))
            task = progress.add_task(esc(src.description), total=src.n_frames)

            def show(result: FrameResult) -> None:
                progress.advance(task)
                for g in result.gestures:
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

            summary = run_pipeline(
                src,
                pm,
                path,
                gesture=GestureConfig(hold_time=hold_time),
                resolver=config,
                segment=preset(sensor),
                every_frame=every_frame,
                annotate=annotate_dir,
                annotate_frames=annotate_frames,
                annotate_scale=annotate_scale,
                sinks=sinks,
                on_result=show,
            )
        if summary.not_annotated:
            missing = ", ".join(summary.not_annotated)
            typer.echo(f"deixis: warning: --annotate-frames: no frame {missing} in the source", err=True)
        if json_out:
            return
        per = 1000 * summary.seconds / max(summary.n_frames, 1)
        rate = (
            f"{summary.n_frames} frames in {summary.seconds:.1f} s ({per:.0f} ms/frame, with model load and "
            "compilation)"
        )
        typer.echo(f"{summary.n_gestures} gesture(s) in {src.description}; {rate}")
        if summary.stage_ms:
            stages = ", ".join(f"{k} {v:.1f} ms" for k, v in summary.stage_ms.items())
            typer.echo(f"median per frame after the first: {stages}")
