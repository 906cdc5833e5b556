"""``deixis separation``: the paper's object separation experiment (Sec. 8, Figure 7) in simulation."""

from __future__ import annotations

from typing import Annotated, Any

import typer

from deixis.cli.options import DThresh, Json, OutputFolder, PaperMetric, Seed, integer
from deixis.parsing import strict_float

__all__ = ["MAX_GESTURES", "register", "separations_cm"]

#: Most gestures per can and separation (beyond: hours of simulation, a typo).
MAX_GESTURES = 1000
#: Largest separation the simulated table holds (cm): two cans 2 r + separation apart on a 1.2 m table.
MAX_SEPARATION_CM = 100.0


def separations_cm(text: str | tuple[float, ...]) -> tuple[float, ...]:
    """Parse ``"2,3,10"`` (centimetres, each in (0, 100]) into separations in metres."""
    if isinstance(text, tuple):
        return text
    try:
        values = [strict_float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise typer.BadParameter(f"expected comma-separated centimetres like 2,5,10, got {text!r}") from None
    if not values or not all(0 < v <= MAX_SEPARATION_CM for v in values):
        raise typer.BadParameter(
            f"expected centimetres in (0, {MAX_SEPARATION_CM:g}], comma-separated, got {text!r}"
        )
    return tuple(round(v / 100, 4) for v in values)


def register(app: typer.Typer) -> None:
    """Add ``deixis separation`` to ``app``."""

    @app.command("separation")
    def separation_cmd(
        output: OutputFolder,
        gestures: Annotated[
            int,
            typer.Option(
                parser=integer(ge=1, le=MAX_GESTURES), help="Gestures to each can per separation (1-1000)."
            ),
        ] = 5,
        separations: Annotated[
            Any,  # tuple[float, ...] | None: Typer would read a tuple annotation as several values
            typer.Option(
                parser=separations_cm,
                metavar="CM,CM,...",
                help="Separations in cm, comma-separated (default: 2-15 by 1, then 20, 25, 30).",
            ),
        ] = None,
        paper_metric: PaperMetric = False,
        d_thresh: DThresh = 2.0,
        seed: Seed = 0,
        json_out: Json = False,
    ) -> None:
        """Render two cans at each separation, find them by perception, point at each, and report D.

        Writes figure7.png, separation.csv, separation.md and separation.json into --output.
        """
        from deixis.analysis.separation import (
            SEPARATION_FILES,
            SEPARATIONS,
            SeparationConfig,
            run_separation,
            write_separation,
        )
        from deixis.cli.common import echo_json, esc
        from deixis.outputs import check_output

        check_output(output, kind="folder", names=SEPARATION_FILES.values())
        seps = SEPARATIONS if separations is None else separations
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
        console.print(f"wrote {esc(', '.join(str(p) for p in paths.values()))}")
