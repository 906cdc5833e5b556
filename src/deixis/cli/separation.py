"""``deixis separation``: the paper's object separation experiment (Sec. 8, Figure 7) in simulation."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    @app.command("separation")
    def separation_cmd(
        output: Annotated[
            Path,
            typer.Option("--output", "-o", help="Directory for figure7.png and the tables.", file_okay=False),
        ],
        gestures: Annotated[int, typer.Option(help="Gestures to each can per separation.")] = 5,
        separations: Annotated[
            str | None,
            typer.Option(help="Separations in cm, comma-separated (default: 2-15 by 1, then 20, 25, 30)."),
        ] = None,
        paper_metric: Annotated[
            bool, typer.Option("--paper-metric", help="Use the paper's literal S = diag(sigma) in degrees.")
        ] = False,
        d_thresh: Annotated[
            float, typer.Option("--d-thresh", help="The candidate threshold D_thresh.")
        ] = 2.0,
        seed: Annotated[int, typer.Option(help="Seed of the noise and the gestures.")] = 0,
        json_out: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
    ) -> None:
        """Render two cans at each separation, find them by perception, point at each, and report D."""
        from deixis.analysis.separation import SEPARATIONS, SeparationConfig, run_separation, write_separation
        from deixis.cli.common import echo_json
        from deixis.errors import InputError

        seps = SEPARATIONS
        if separations is not None:
            try:
                seps = tuple(round(float(v) / 100, 4) for v in separations.split(",") if v.strip())
            except ValueError:
                raise InputError(
                    f"--separations: expected comma-separated centimetres, got {separations!r}"
                ) from None
        config = SeparationConfig(
            separations=seps,
            gestures=gestures,
            metric="paper" if paper_metric else "mahalanobis",
            d_thresh=d_thresh,
            seed=seed,
        )
        from rich.progress import Progress

        with Progress(transient=True, disable=json_out) as bar:
            task = bar.add_task("separations", total=len(seps))
            result = run_separation(config, progress=lambda done, _total: bar.update(task, completed=done))
        paths = write_separation(result, output)
        if json_out:
            data = result.to_dict()
            data["files"] = {k: str(v) for k, v in paths.items()}
            echo_json(data)
            return
        from rich.console import Console
        from rich.table import Table

        console = Console()
        table = Table(title="Where ambiguity ends (simulation)", header_style="bold")
        for col in ("ray", "correction", "no other can within D_thresh from", "no ambiguous decision from"):
            table.add_column(col)
        top = f"not within {max(seps) * 100:g} cm"
        for ray in result.rays:
            for corrected in (True, False):
                e = result.ambiguity_ends(ray, corrected)
                d = result.decision_ambiguity_ends(ray, corrected)
                table.add_row(
                    ray,
                    "corrected" if corrected else "uncorrected",
                    top if e is None else f"{e * 100:g} cm",
                    top if d is None else f"{d * 100:g} cm",
                )
        console.print(table)
        missed = [f for f in result.frames if not f.matched]
        if missed:
            where = ", ".join(f"{f.separation * 100:g} cm" for f in missed)
            console.print(f"[yellow]perception did not separate the cans at {where}[/yellow]")
        console.print(f"wrote {', '.join(str(p) for p in paths.values())}")
