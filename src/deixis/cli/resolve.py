"""``deixis resolve``: the target a pointing posture (or every gesture of a recording) refers to."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from deixis.cli.options import (
    DThresh,
    HoldTime,
    Json,
    Model,
    NoCorrection,
    PaperMetric,
    Ratio,
    Ray,
    Rule,
    Up,
    choice,
)

__all__ = ["register"]


def _print_resolution(data: dict[str, object], title: str) -> None:
    """The decision, the candidates table and the question; every label, id and name printed literally."""
    from rich.console import Console
    from rich.table import Table

    from deixis.cli.common import esc

    console = Console()
    decision = data["decision"]
    colour = {"unique": "green", "ambiguous": "yellow", "none": "red"}[str(decision)]
    console.print(f"[bold]{esc(title)}[/bold]: [{colour}]{decision}[/{colour}]", end="")
    if data.get("target"):
        console.print(f" -> [bold]{esc(data['target'])}[/bold]")
    else:
        console.print()
    table = Table(show_header=True, header_style="bold")
    for col in ("id", "label", "D", "probability"):
        table.add_column(col, justify="right" if col in ("D", "probability") else "left")
    candidates = data["candidates"]
    assert isinstance(candidates, list)
    for c in candidates[:10]:
        d = c["distance"]
        table.add_row(
            esc(c["id"]), esc(c["label"]), "inf" if d is None else f"{d:.3f}", f"{c['probability']:.3f}"
        )
    if len(candidates) > 10:
        table.add_row(f"... {len(candidates) - 10} more", "", "", "")
    table.add_row("(none of these)", "", "", f"{data['probability_none']:.3f}")
    console.print(table)
    if data.get("question"):
        console.print(f"[bold yellow]{esc(data['question'])}[/bold yellow]")


def register(app: typer.Typer) -> None:
    """Add ``deixis resolve`` to ``app``."""

    @app.command("resolve")
    def resolve_cmd(
        joints: Annotated[
            Path | None,
            typer.Option(
                "--joints", "-j", help="Joints JSON: {joint: [x, y, z], ...} in metres.", dir_okay=False
            ),
        ] = None,
        skeleton: Annotated[
            Path | None,
            typer.Option(
                "--skeleton",
                "-s",
                help="A recording (CSV, JSONL, ROS bag, MCAP, Azure JSON): resolve every gesture.",
            ),
        ] = None,
        targets: Annotated[
            Path | None,
            typer.Option("--targets", "-t", help="Point targets CSV: id,x,y,z[,label].", dir_okay=False),
        ] = None,
        objects: Annotated[
            Path | None,
            typer.Option(
                "--objects", help="Object cloud with per-point ids (.npz, .ply, .pcd).", dir_okay=False
            ),
        ] = None,
        ray: Ray = None,
        model: Model = None,
        no_correction: NoCorrection = False,
        up: Up = None,
        arm: Annotated[
            str | None,
            typer.Option(
                parser=choice("right", "left"), help="right or left (default: the more extended arm)."
            ),
        ] = None,
        frame: Annotated[
            str,
            typer.Option(
                parser=choice("gravity", "axis-angle"),
                help="Hand frame: gravity (default) or axis-angle (paper's literal).",
            ),
        ] = "gravity",
        paper_metric: PaperMetric = False,
        d_thresh: DThresh = 2.0,
        rule: Rule = "ratio",
        ratio: Ratio = 0.5,
        hold_time: HoldTime = 0.5,
        fmt: Annotated[
            str | None, typer.Option("--format", help="Recording format, if not from the extension.")
        ] = None,
        fired: Annotated[
            bool,
            typer.Option(
                "--fired",
                help="--skeleton: also each gesture as it fired (final false), before its final resolution.",
            ),
        ] = False,
        json_out: Json = False,
    ) -> None:
        """Resolve one pointing posture (--joints) or every gesture in a recording (--skeleton).

        --json prints one JSON object per posture or gesture, one per line.
        """
        from deixis.cli.common import echo_json, model_for
        from deixis.errors import InputError
        from deixis.model.angular import AngularErrorModel
        from deixis.perception.io import read_object_cloud
        from deixis.resolve.decide import ResolverConfig, resolve
        from deixis.resolve.io import read_joints_json, read_targets_csv

        if (joints is None) == (skeleton is None):
            raise InputError("give exactly one of --joints (one posture) or --skeleton (a recording)")
        if (targets is None) == (objects is None):
            raise InputError("give exactly one of --targets (point targets) or --objects (a labelled cloud)")
        pm = model_for(ray, model, metric="paper" if paper_metric else None)
        if isinstance(pm, AngularErrorModel) and frame != pm.frame:
            pm = AngularErrorModel.from_dict({**pm.to_dict(), "frame": frame})
        config = ResolverConfig(d_thresh=d_thresh, rule=rule, ratio=ratio, correction=not no_correction)  # type: ignore[arg-type]
        cands = read_targets_csv(targets) if targets is not None else read_object_cloud(objects)  # type: ignore[arg-type]

        if joints is not None:
            pose = read_joints_json(joints, up=up)
            result = resolve(pm, pose, cands, arm=arm, config=config).to_dict()
            if json_out:
                echo_json(result)
            else:
                _print_resolution(result, f"{joints.name} ({pm.rays[0]})")
            return

        from deixis.gesture.pipeline import resolve_recording
        from deixis.gesture.recognizer import GestureConfig
        from deixis.skeleton.readers import read_skeleton

        assert skeleton is not None
        stream = read_skeleton(skeleton, format=fmt, up=up)
        results = resolve_recording(
            stream, pm, cands, config=config, recognizer=GestureConfig(hold_time=hold_time), fired=fired
        )
        for r in results:
            data = r.to_dict()
            if json_out:
                echo_json(data)
            else:
                _print_resolution(
                    data,
                    f"person {data['person']} {data['arm']} arm, {data['onset']:.2f}-{data['end']:.2f} s",
                )
        if not results and not json_out:
            typer.echo("no pointing gesture detected")
