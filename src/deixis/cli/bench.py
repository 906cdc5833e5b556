"""``deixis bench``: speed, as ratios against fixed anchors run in the same process."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from deixis.bench import ANCHORS, DEFAULT_DATA, MAX_REPEAT, MAX_THREADS
from deixis.cli.options import Json, choice, integer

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
        anchor: Annotated[
            list[str] | None,
            typer.Option(
                parser=choice(*ANCHORS),
                help="Also time this optional anchor on the same frames: open3d (the 'anchors' extra).",
            ),
        ] = None,
        data: Annotated[
            Path,
            typer.Option(
                file_okay=False,
                help="The real RGB-D frames (depth/*.png, cam_params_realsense.json); benchmarks on them "
                "say so when they skip.",
            ),
        ] = DEFAULT_DATA,
        json_out: Json = False,
        list_only: Annotated[bool, typer.Option("--list", help="List the benchmarks and exit.")] = False,
    ) -> None:
        """Run the benchmarks: median milliseconds, and each one's ratio to its anchor on the same input.

        Anchors are fixed pieces of work (a memory pass over the points, decoding the depth PNG, a
        command's start-up, Open3D's pipeline with --anchor open3d), timed interleaved with the product.
        """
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
        ctx = BenchContext(
            repeat=repeat, quick=quick, data=data, anchors=tuple(dict.fromkeys(anchor or ())), threads=threads
        )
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
                        "seconds_range": list(r.seconds_range) if r.seconds_range else None,
                        "anchor": r.anchor,
                        "anchor_seconds": r.anchor_seconds,
                        "anchor_ratio": r.anchor_ratio,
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
        for col in ("benchmark", "what", "ms", "range ms", "anchor ms", "vs anchor", "anchor"):
            table.add_column(col, justify="right" if "ms" in col or col == "vs anchor" else "left")
        for r in results:
            lo_hi = r.seconds_range
            table.add_row(
                esc(r.name),
                esc(r.description),
                f"{r.seconds * 1e3:.3f}",
                "" if lo_hi is None else f"{lo_hi[0] * 1e3:.2f}-{lo_hi[1] * 1e3:.2f}",
                "" if r.anchor_seconds is None else f"{r.anchor_seconds * 1e3:.2f}",
                _ratio(r.anchor_ratio),
                esc(r.anchor),
            )
        Console(width=170).print(table)


def _ratio(ratio: float | None) -> str:
    """``seconds / anchor_seconds``: ``5.20x`` (the anchor's time times 5.2), or ``1/420`` below a tenth."""
    if ratio is None:
        return ""
    return f"{ratio:.2f}x" if ratio >= 0.1 else f"1/{1 / ratio:.0f}"
