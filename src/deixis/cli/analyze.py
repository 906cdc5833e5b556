"""``deixis analyze``: the paper's Sec. 7 error analysis (Tables 1-2, Figures 5-6) of any trials dataset."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer

from deixis.cli.options import Json, OutputFolder, integer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add ``deixis analyze`` to ``app``."""

    @app.command("analyze")
    def analyze_cmd(
        dataset: Annotated[
            Path,
            typer.Argument(
                help="A trials dataset folder (see `deixis convert`).", exists=True, file_okay=False
            ),
        ],
        output: OutputFolder,
        ray: Annotated[
            list[str] | None, typer.Option("--ray", help="Rays to analyse (repeatable; default: all it has).")
        ] = None,
        figures: Annotated[bool, typer.Option(help="Draw Figures 5-6 (PNG).")] = True,
        block: Annotated[
            int, typer.Option(parser=integer(ge=1, le=10**4), help="Targets per Markdown table block (>= 1).")
        ] = 4,
        json_out: Json = False,
    ) -> None:
        """Write angular error tables (Markdown, CSV) and Figures 5-6 for DATASET into --output.

        --json prints a summary; a statistic without valid rows (NaN) is written as null.
        """
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        from deixis.analysis.tables import analyze, is_analysis_file
        from deixis.cli.common import echo_json, esc
        from deixis.data.trials import read_trials
        from deixis.outputs import check_output

        check_output(output, kind="folder", inputs=[dataset], names=is_analysis_file)
        ds = read_trials(dataset)
        with Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TimeElapsedColumn(),
            transient=True,
            disable=json_out,
        ) as bar:
            task = bar.add_task("analysing", total=None)

            def step(done: int, total: int, label: str) -> None:
                bar.update(task, completed=done, total=total, description=label)

            result = analyze(ds, output, rays=ray, figures=figures, targets_per_block=block, progress=step)
        all_rows: list[dict[str, Any]] = [
            {
                "ray": s.method,
                "theta_mean_deg": round(s.mean_deg[0], 3),
                "theta_std_deg": round(s.std_deg[0], 3),
                "psi_mean_deg": round(s.mean_deg[1], 3),
                "psi_std_deg": round(s.std_deg[1], 3),
                "n": s.n,
                "n_invalid": s.n_invalid,
            }
            for s in result.stats
            if s.target == "ALL"
        ]
        if json_out:
            echo_json(
                {
                    "out": str(result.folder),
                    "rays": list(result.rays),
                    "files": [str(f) for f in result.files],
                    "all_targets": all_rows,
                }
            )
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title=f"All targets ({ds.n_rows} rows): angular error, degrees")
        for col in ("ray", "theta mu", "theta sigma", "psi mu", "psi sigma", "behind hand"):
            table.add_column(col, justify="left" if col == "ray" else "right")
        keys = ("theta_mean_deg", "theta_std_deg", "psi_mean_deg", "psi_std_deg")
        for row in all_rows:
            cells = ("-" if not math.isfinite(row[k]) else f"{row[k]:.1f}" for k in keys)
            table.add_row(esc(row["ray"]), *cells, str(row["n_invalid"]))
        console = Console()
        console.print(table)
        for f in result.files:
            console.print(f"wrote {esc(f)}")
