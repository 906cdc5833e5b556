"""``deixis convert``: published pointing datasets to the trials layout (:mod:`deixis.data.trials`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    convert_app = typer.Typer(
        help="Convert a pointing dataset to the trials layout (trials.csv, targets.csv, meta.json).",
        no_args_is_help=True,
    )
    app.add_typer(convert_app, name="convert")

    @convert_app.command("athcc")
    def athcc_cmd(
        src: Annotated[
            Path,
            typer.Argument(help="The ATHCC folder (endpoints/, raw_data/).", exists=True, file_okay=False),
        ],
        out: Annotated[Path, typer.Argument(help="Output folder for the trials dataset.", file_okay=False)],
        hold: Annotated[
            float | None,
            typer.Option(
                help="Write every raw 50 Hz frame of the last HOLD seconds (default: endpoints only)."
            ),
        ] = None,
        subject: Annotated[
            list[int] | None, typer.Option("--subject", help="Only these participant ids (repeatable).")
        ] = None,
        target_radius: Annotated[
            float | None, typer.Option("--target-radius", help="Targets' radius in metres, if known.")
        ] = None,
        json_out: Annotated[bool, typer.Option("--json", help="Print a JSON summary.")] = False,
    ) -> None:
        """Convert the ATHCC VR pointing dataset (endpoints, or hold frames with --hold)."""
        from deixis.cli.common import echo_json
        from deixis.data.convert import convert_athcc

        if hold is None or json_out:
            ds = convert_athcc(src, out, hold=hold, subjects=subject, target_radius=target_radius)
        else:
            from rich.progress import Progress

            with Progress(transient=True) as bar:
                task = bar.add_task("reading trajectories", total=None)

                def step(done: int, total: int) -> None:
                    bar.update(task, completed=done, total=total)

                ds = convert_athcc(
                    src, out, hold=hold, subjects=subject, target_radius=target_radius, progress=step
                )
        summary: dict[str, object] = {
            "out": str(out),
            "rows": ds.n_rows,
            "trials": ds.n_trials,
            "subjects": len(ds.subjects),
            "targets": len(ds.targets),
            "joints": [j.value for j in ds.joints],
        }
        if json_out:
            echo_json(summary)
            return
        typer.echo(
            f"wrote {out}: {ds.n_trials} trials ({ds.n_rows} rows) of {len(ds.subjects)} subjects, "
            f"{len(ds.targets)} targets, joints {', '.join(j.value for j in ds.joints)}"
        )
