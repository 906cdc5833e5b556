"""``deixis bench``: speed, as ratios against a reference run in the same process."""

from __future__ import annotations

from typing import Annotated

import typer

from deixis.bench import MAX_REPEAT, MAX_THREADS
from deixis.cli.options import Json, integer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add ``deixis bench`` to ``app``."""

    @app.command("bench")
    def bench_cmd(
        names: Annotated[
            list[str] | None, typer.Argument(help="Benchmarks to run (prefix match); default all.")
        ] = None,
        repeat: Annotated[
            int,
            typer.Option(
                parser=integer(ge=1, le=MAX_REPEAT), help="Timed runs per benchmark (median reported; >= 1)."
            ),
        ] = 20,
        quick: Annotated[bool, typer.Option(help="Smaller inputs (for smoke tests).")] = False,
        threads: Annotated[
            int,
            typer.Option(
                parser=integer(ge=1, le=MAX_THREADS),
                help="numba/BLAS threads (1 = single-threaded, the default).",
            ),
        ] = 1,
        json_out: Json = False,
        list_only: Annotated[bool, typer.Option("--list", help="List the benchmarks and exit.")] = False,
    ) -> None:
        """Run the benchmarks: median seconds, and the speed-up over each in-process reference."""
        import os

        for var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = str(threads)
        from deixis.bench import BenchContext, all_benchmarks
        from deixis.cli.common import echo_json, esc
        from deixis.errors import InputError

        found = all_benchmarks()
        chosen = [n for n in found if not names or any(n.startswith(p) for p in names)]
        if names and not chosen:
            raise InputError(f"no benchmark matches {', '.join(names)}; have: {', '.join(found)}")
        if list_only:
            for n in chosen:
                typer.echo(n)
            return
        ctx = BenchContext(repeat=repeat, quick=quick)
        results = []
        from rich.progress import Progress

        with Progress(transient=True, disable=json_out) as progress:
            task = progress.add_task("benchmarks", total=len(chosen))
            for n in chosen:
                progress.update(task, description=n)
                results.append(found[n](ctx))
                progress.advance(task)
        if json_out:
            echo_json(
                [
                    {
                        "name": r.name,
                        "description": r.description,
                        "seconds": r.seconds,
                        "reference": r.reference,
                        "reference_seconds": r.reference_seconds,
                        "speedup": r.speedup,
                        **r.extra,
                    }
                    for r in results
                ]
            )
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(
            title=f"deixis bench ({threads} thread{'s' if threads > 1 else ''}, median of {repeat})"
        )
        for col in ("benchmark", "what", "ms", "reference ms", "speed-up", "reference"):
            table.add_column(col, justify="right" if "ms" in col or col == "speed-up" else "left")
        for r in results:
            table.add_row(
                esc(r.name),
                esc(r.description),
                f"{r.seconds * 1e3:.3f}",
                "" if r.reference_seconds is None else f"{r.reference_seconds * 1e3:.2f}",
                "" if r.speedup is None else f"{r.speedup:.1f}x",
                esc(r.reference),
            )
        Console(width=160).print(table)
