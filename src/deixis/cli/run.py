"""``deixis run``: the whole pipeline on RGB-D frames (a PNG folder, a ROS bag, or a live RealSense).

The command parses, checks its outputs, calls :func:`deixis.rgbd.run.run_pipeline` and prints: a line per
gesture as it happens (the answer when the hold completes, then the final update when it ends; or JSON
lines), a progress bar on stderr, and the rate and median stage times at the end. What it assumed (the
sensor preset, a frame rate without timestamps) it says on stderr as ``deixis: note:`` lines.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Annotated, Any

import typer

from deixis.cli.options import DThresh, HoldTime, Model, Ratio, Ray, Rule, choice, integer, number

__all__ = ["register"]


def _frame_names(text: str) -> frozenset[str]:
    names = frozenset(n.strip() for n in text.split(","))
    if "" in names:
        raise typer.BadParameter(f"expected comma-separated frame names or numbers, got {text!r}")
    return names


def _note(text: str) -> None:
    typer.echo(f"deixis: note: {text}", err=True)


def _gesture_line(result: Any, g: Any) -> str:
    """One human line for a gesture event: the answer (as fired) or the final update."""
    data = g.to_dict()
    target = f" -> {data['target']}" if data.get("target") else ""
    question = f"  {data['question']}" if data.get("question") else ""
    if not g.final:
        when = f"{g.gesture.fired:7.2f} s"
        return (
            f"{when}  {g.arm} arm: {data['decision']}{target}{question}  "
            f"(frame {result.name}, hold from {g.onset:.2f} s)"
        )
    when = "    end  " if result.end_of_stream else f"{result.time:7.2f} s"
    return (
        f"{when}  {g.arm} arm, final over the hold {g.onset:.2f}-{g.end:.2f} s: "
        f"{data['decision']}{target}{question}"
    )


def _frame_line(result: Any) -> str | None:
    r = result.instant
    if r is None:
        return None
    ev = result.evidence
    if ev is not None and ev.arm is None:
        reasons = "; ".join(a.reasons[0] for a in ev.arms if a.reasons)
        return f"  frame {result.name}: none (not pointing: {reasons})"
    best = r.candidates[0] if r.candidates else None
    d = f" (best {best.id} D={best.distance:.2f})" if best is not None else ""
    return f"  frame {result.name}: {r.arm} arm: {r.decision} {r.target or ''}{d}"


def register(app: typer.Typer) -> None:
    """Add ``deixis run`` to ``app``."""

    @app.command("run")
    def run_cmd(
        source: Annotated[
            Path | None,
            typer.Argument(help="Folder with color/ and depth/ PNGs, or a ROS bag (or --camera)."),
        ] = None,
        camera: Annotated[
            str | None,
            typer.Option(
                "--camera",
                parser=choice("realsense"),
                metavar="realsense",
                help="Read a connected camera live instead of SOURCE (needs deixis[camera]).",
            ),
        ] = None,
        record: Annotated[
            Path | None,
            typer.Option(
                "--record",
                help="Save the frames into this folder in the layout `deixis run DIR` reads (appears whole "
                "when the run ends).",
                file_okay=False,
            ),
        ] = None,
        max_frames: Annotated[
            int | None,
            typer.Option(
                "--max-frames",
                parser=integer(ge=1),
                help="Stop after this many frames (a camera runs until Ctrl-C otherwise).",
            ),
        ] = None,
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
        sensor: Annotated[
            str | None,
            typer.Option(
                parser=choice("kinect", "realsense"),
                metavar="kinect|realsense",
                help="Segmentation preset (default: inferred from the intrinsics, and said).",
            ),
        ] = None,
        fps: Annotated[
            float | None,
            typer.Option(parser=number(gt=0), help="Frame rate of a folder without times.csv (default 30)."),
        ] = None,
        hold_time: HoldTime = 0.5,
        every_frame: Annotated[
            bool, typer.Option("--every-frame", help="Also judge every frame's pose on its own.")
        ] = False,
        skip_bad_frames: Annotated[
            bool,
            typer.Option(
                "--skip-bad-frames", help="Skip frames that cannot be read (counted) instead of stopping."
            ),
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
            typer.Option(
                "--json", help="JSON lines: one per gesture event (and per frame with --every-frame)."
            ),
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
        from deixis.rgbd.sources import infer_sensor, open_rgbd

        if (source is None) == (camera is None):
            raise InputError("give either SOURCE (a folder or a bag) or --camera realsense")
        if record is not None and camera is None:
            raise InputError("--record saves a camera's frames; a folder or bag is already recorded")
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
        if record is not None:
            check_output(record, kind="folder", inputs=inputs, option="--record")
        if rerun_path is not None:
            check_output(rerun_path, kind="file", inputs=inputs, option="--rerun")
        pm = model_for(ray, model)
        config = ResolverConfig(d_thresh=d_thresh, rule=rule, ratio=ratio)  # type: ignore[arg-type]
        with contextlib.ExitStack() as stack:
            if camera is not None:
                from deixis.rgbd.realsense import open_camera

                src = stack.enter_context(open_camera())
            else:
                assert source is not None
                src = open_rgbd(
                    source,
                    intrinsics=load_intrinsics(intrinsics) if intrinsics is not None else None,
                    fps=fps,
                    color_topic=color_topic,
                    depth_topic=depth_topic,
                    skip_bad=skip_bad_frames,
                )
            for note in src.notes:
                _note(note)
            if sensor is None:
                if src.sensor is not None:
                    sensor = src.sensor
                else:
                    sensor, why = infer_sensor(src.intrinsics)
                    _note(f"no --sensor: the {sensor} segmentation preset, since {why}")
            console = Console(stderr=True)
            sinks: list[Any] = []
            if rerun_path is not None:
                from deixis.viz.rerun import RerunLogger

                sinks.append(stack.enter_context(RerunLogger(rerun_path, src.intrinsics)))
            progress = stack.enter_context(
                Progress(transient=True, disable=json_out or camera is not None, console=console)
            )
            task = progress.add_task(esc(src.description), total=src.n_frames)

            def show(result: FrameResult) -> None:
                if not result.end_of_stream:
                    progress.advance(task)
                for g in result.gestures:
                    if json_out:
                        where = {"frame": result.name, "time": round(result.time, 6)}
                        echo_json({"event": "gesture", **where, "end_of_stream": result.end_of_stream,
                                   **g.to_dict()})  # fmt: skip
                    else:
                        typer.echo(_gesture_line(result, g))
                if not every_frame or result.end_of_stream:
                    return
                if json_out:
                    echo_json({"event": "frame", **result.to_dict()})
                elif (line := _frame_line(result)) is not None:
                    typer.echo(line)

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
                record=record,
                sinks=sinks,
                on_result=show,
                max_frames=max_frames,
            )
        if summary.skipped:
            typer.echo(
                f"deixis: warning: skipped {len(summary.skipped)} frame(s) that could not be read; "
                f"the first: {summary.skipped[0]}",
                err=True,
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
            ms = dict(summary.stage_ms)
            loop = ms.pop("frame", None)
            stages = ", ".join(f"{k} {v:.1f} ms" for k, v in ms.items())
            tail = (
                f"; loop {loop:.1f} ms a frame (read and scene run beside pose)" if loop is not None else ""
            )
            typer.echo(f"median per frame after the first: {stages}{tail}")
