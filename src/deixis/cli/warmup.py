"""``deixis warmup``: compile the numba kernels now, once, so that no later command waits for them."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from deixis.cli.options import Json

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add ``deixis warmup`` to ``app``."""

    @app.command("warmup")
    def warmup_cmd(
        cache_dir: Annotated[
            Path | None,
            typer.Option(
                "--cache-dir",
                file_okay=False,
                help="Cache the kernels in this folder (sets NUMBA_CACHE_DIR for this run; keep it set "
                "for later runs, which find the cache by it). For read-only installs.",
            ),
        ] = None,
        json_out: Json = False,
    ) -> None:
        """Compile (or load) every numba kernel ahead of first use: about 7 s once after an install.

        Later commands load the kernels from numba's on-disk cache (beside the package, or
        ~/.cache/numba when that is read-only, or NUMBA_CACHE_DIR). `make demo` runs it first.
        """
        import os
        import sys

        from deixis.errors import OutputError

        if cache_dir is not None:
            try:
                cache_dir.mkdir(parents=True, exist_ok=True)
            except OSError as err:
                raise OutputError(f"{cache_dir}: cannot create the cache folder: {err.strerror}") from err
            if not os.access(cache_dir, os.W_OK):
                raise OutputError(f"{cache_dir}: the cache folder is not writable")
            os.environ["NUMBA_CACHE_DIR"] = str(cache_dir.resolve())
            if "numba" in sys.modules:  # imported already (in-process callers): make it read the variable
                import numba.core.config

                numba.core.config.reload_config()  # type: ignore[no-untyped-call]
        from rich.console import Console

        from deixis.bench.warmup import warm_kernels
        from deixis.cli.common import echo_json, esc

        console = Console(stderr=True)
        with console.status("compiling", spinner="dots") as status:
            groups = warm_kernels(
                progress=None if json_out else lambda name: status.update(f"compiling the {name} kernels")
            )
        if json_out:
            echo_json([g.to_dict() for g in groups])
            return
        from rich.table import Table

        table = Table(title="deixis warmup: numba kernels")
        numeric = ("compiled", "loaded from cache", "in memory", "seconds")
        for col in ("kernels", *numeric, "cache folder"):
            table.add_column(col, justify="right" if col in numeric else "left", overflow="fold")
        for g in groups:
            table.add_row(
                esc(g.name),
                str(g.compiled),
                str(g.loaded),
                str(g.ready),
                f"{g.seconds:.2f}",
                esc(g.cache_dir or ""),
            )
        Console(width=150).print(table)
        total = sum(g.compiled for g in groups)
        typer.echo(
            f"{total} kernel signature(s) compiled and cached" if total else "every kernel was cached already"
        )
