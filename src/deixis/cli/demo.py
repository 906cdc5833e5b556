"""``deixis demo``: the built-in default run, a simulated replica of the paper's Sec. 8 set-up."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from deixis.cli.options import OutputFolder, PaperMetric, Seed, integer
from deixis.cli.separation import MAX_GESTURES

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add ``deixis demo`` to ``app``."""

    @app.command("demo")
    def demo_cmd(
        output: OutputFolder = Path("demo-output"),
        gestures: Annotated[
            int,
            typer.Option(
                parser=integer(ge=1, le=MAX_GESTURES), help="Gestures per can and separation (the paper: 5)."
            ),
        ] = 5,
        seed: Seed = 0,
        paper_metric: PaperMetric = False,
    ) -> None:
        """Two cans on a table between robot and person, 2-30 cm apart; both rays, corrected and not.

        A simulated person (errors drawn from the paper's Target-2 statistics) points 5 times at each can;
        the robot renders its RGB-D view, finds the cans by segmentation, and resolves every gesture.
        Prints the distances and decisions, writes Figure 7 and the tables into --output.
        """
        from rich.console import Console
        from rich.progress import Progress
        from rich.table import Table

        from deixis.analysis.separation import (
            SEPARATION_FILES,
            SeparationConfig,
            run_separation,
            write_separation,
        )
        from deixis.cli.common import esc
        from deixis.outputs import check_output

        check_output(output, kind="folder", names=SEPARATION_FILES.values())
        console = Console(width=120)
        config = SeparationConfig(
            gestures=gestures, seed=seed, metric="paper" if paper_metric else "mahalanobis"
        )
        console.print(
            "[bold]deixis demo[/bold]: the paper's object separation test (Sec. 8), simulated. A person 1.7 m"
            " from the robot points at one of two cans on a table; the robot sees a rendered RGB-D frame, "
            "segments the cans, and resolves each gesture with the paper's Target-2 statistics "
            f"({'paper metric' if paper_metric else 'Mahalanobis'}, D_thresh = {config.d_thresh})."
        )
        with Progress(transient=True, console=console) as progress:
            task = progress.add_task("separations", total=len(config.separations))
            result = run_separation(
                config, progress=lambda done, total: progress.update(task, completed=done)
            )
        paths = write_separation(result, output)
        rows = {(r["separation_cm"], r["ray"], r["corrected"]): r for r in result.summary()}
        table = Table(
            title="Mean D of the intended / the other can, and the share of gestures decided ambiguous"
        )
        table.add_column("gap (cm)", justify="right")
        for ray in result.rays:
            for corrected in (True, False):
                table.add_column(f"{ray}\n{'corrected' if corrected else 'uncorrected'}", justify="right")
        for sep in config.separations:
            cells = [f"{sep * 100:.0f}"]
            for ray in result.rays:
                for corrected in (True, False):
                    r = rows.get((round(sep * 100, 1), ray, corrected))
                    cells.append(
                        "-" if r is None else
                        f"{r['d_intended_mean']:.2f} / {r['d_other_mean']:.2f}  {100 * r['ambiguous']:.0f}%"
                    )  # fmt: skip
            table.add_row(*cells)
        console.print(table)
        for ray in result.rays:
            end = result.ambiguity_ends(ray, corrected=True)
            where = f"from {end * 100:.0f} cm on" if end is not None else "not within 30 cm"
            console.print(f"{ray} (corrected): the other can is never within D_thresh {where}.")
        asked = [r for r in result.rows if r.question]
        if asked:
            first = asked[0]
            console.print(
                f"\nAt {first.separation * 100:.0f} cm the robot could not tell with the {first.ray} ray and "
                f"asks: [bold yellow]{esc(first.question)}[/bold yellow]"
            )
        missed = [f for f in result.frames if not f.matched]
        if missed:
            console.print(f"[red]perception missed a can at {len(missed)} separation(s)[/red]")
        console.print(f"\nWrote {esc(', '.join(str(p) for p in paths.values()))}")
