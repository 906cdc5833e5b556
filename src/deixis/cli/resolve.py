"""``deixis resolve``: which target does a pointing posture (or every gesture of a recording) refer to?"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def _print_resolution(data: dict[str, object], title: str) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    decision = data["decision"]
    colour = {"unique": "green", "ambiguous": "yellow", "none": "red"}[str(decision)]
    console.print(f"[bold]{title}[/bold]: [{colour}]{decision}[/{colour}]", end="")
    if data.get("target"):
        console.print(f" -> [bold]{data['target']}[/bold]")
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
            str(c["id"]), str(c["label"] or ""), "inf" if d is None else f"{d:.3f}", f"{c['probability']:.3f}"
        )
    if len(candidates) > 10:
        table.add_row(f"... {len(candidates) - 10} more", "", "", "")
    table.add_row("(none of these)", "", "", f"{data['probability_none']:.3f}")
    console.print(table)
    if data.get("question"):
        console.print(f"[bold yellow]{data['question']}[/bold yellow]")


def register(app: typer.Typer) -> None:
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
                "--objects", "-o", help="Object cloud with per-point ids (.npz, .ply, .pcd).", dir_okay=False
            ),
        ] = None,
        ray: Annotated[
            str | None, typer.Option(help="Ray: elbow-hand (default), head-hand or A-B joint names.")
        ] = None,
        model: Annotated[
            str | None,
            typer.Option(help="Preset (NI-Elbow-Hand, MS-Head-Hand/T2...) or model JSON. Default: NI-<ray>."),
        ] = None,
        no_correction: Annotated[
            bool, typer.Option("--no-correction", help="Do not subtract the mean error.")
        ] = False,
        up: Annotated[
            str | None, typer.Option(help="Up vector of the joints' frame, e.g. 0,0,1 (default) or 0,-1,0.")
        ] = None,
        arm: Annotated[
            str | None, typer.Option(help="right or left (default: the more extended arm).")
        ] = None,
        frame: Annotated[
            str, typer.Option(help="Hand frame: gravity (default) or axis-angle (paper's literal).")
        ] = "gravity",
        paper_metric: Annotated[
            bool, typer.Option("--paper-metric", help="Use the paper's literal S = diag(sigma) in degrees.")
        ] = False,
        d_thresh: Annotated[
            float, typer.Option("--d-thresh", help="Reject candidates with D above this.")
        ] = 2.0,
        rule: Annotated[str, typer.Option(help="Ambiguity rule: ratio, threshold or probability.")] = "ratio",
        ratio: Annotated[float, typer.Option(help="Ratio test: ambiguous when D1/D2 exceeds this.")] = 0.5,
        hold_time: Annotated[
            float, typer.Option("--hold-time", help="Delta t_g (s): how long a --skeleton gesture must hold.")
        ] = 0.5,
        fmt: Annotated[
            str | None, typer.Option("--format", help="Recording format, if not from the extension.")
        ] = None,
        json_out: Annotated[bool, typer.Option("--json", help="Print JSON (one line per gesture).")] = False,
    ) -> None:
        """Resolve one pointing posture (--joints) or every gesture in a recording (--skeleton)."""
        from deixis.cli.common import echo_json, model_for, parse_vector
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
        up_vec = parse_vector(up, "--up") if up is not None else None
        if arm is not None and arm not in ("right", "left"):
            raise InputError(f"--arm must be right or left, got {arm!r}")

        if joints is not None:
            pose = read_joints_json(joints, up=up_vec)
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
        stream = read_skeleton(skeleton, format=fmt, up=up_vec)
        results = resolve_recording(
            stream, pm, cands, config=config, recognizer=GestureConfig(hold_time=hold_time)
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
