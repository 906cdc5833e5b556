"""``deixis convert``: published pointing datasets to the trials layout (:mod:`deixis.data.trials`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from deixis.cli.options import Json, integer, number

__all__ = ["register"]

#: The files of a trials dataset folder (an earlier conversion's folder may be replaced).
TRIALS_FILES = ("trials.csv", "targets.csv", "meta.json")


def register(app: typer.Typer) -> None:
    """Add the ``deixis convert`` group (``deixis convert athcc``) to ``app``."""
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
        out: Annotated[
            Path,
            typer.Argument(
                help="Output folder for the trials dataset; it appears whole, once every file is written.",
                file_okay=False,
            ),
        ],
        hold: Annotated[
            float | None,
            typer.Option(
                parser=number(gt=0),
                help="Write every raw 50 Hz frame of the last HOLD seconds (default: endpoints only).",
            ),
        ] = None,
        subject: Annotated[
            list[int] | None,
            typer.Option(
                "--subject", parser=integer(ge=0, le=10**9), help="Only these participant ids (repeatable)."
            ),
        ] = None,
        target_radius: Annotated[
            float | None,
            typer.Option("--target-radius", parser=number(gt=0), help="Targets' radius in metres, if known."),
        ] = None,
        json_out: Json = False,
    ) -> None:
        """Convert the ATHCC VR pointing dataset (endpoints, or hold frames with --hold)."""
        from deixis.cli.common import echo_json
        from deixis.data.convert import convert_athcc
        from deixis.outputs import check_output, staged_directory

        check_output(out, kind="folder", inputs=[src], names=TRIALS_FILES, option="OUT")
        with staged_directory(out, names=TRIALS_FILES) as staging:
            if hold is None or json_out:
                ds = convert_athcc(src, staging, hold=hold, subjects=subject, target_radius=target_radius)
            else:
                from rich.progress import Progress

                with Progress(transient=True) as bar:
                    task = bar.add_task("reading trajectories", total=None)

                    def step(done: int, total: int) -> None:
                        bar.update(task, completed=done, total=total)

                    ds = convert_athcc(
                        src, staging, hold=hold, subjects=subject, target_radius=target_radius, progress=step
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
