"""``deixis fit``: learn a pointing error model (the paper's Sec. 5 statistics, or beyond) from trials."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add ``deixis fit`` to ``app``."""

    @app.command("fit")
    def fit_cmd(
        dataset: Annotated[
            Path,
            typer.Argument(
                help="A trials dataset folder (see `deixis convert`).", exists=True, file_okay=False
            ),
        ],
        out: Annotated[Path, typer.Option("--output", "-o", help="Model JSON to write.", dir_okay=False)],
        ray: Annotated[
            list[str] | None,
            typer.Option(
                "--ray",
                help="Ray (repeat for fused/adaptive): head-hand (default), elbow-hand, head-index...",
            ),
        ] = None,
        kind: Annotated[
            str, typer.Option(help="angular (the paper's), directional, fused or adaptive.")
        ] = "angular",
        per_target: Annotated[
            bool, typer.Option("--per-target", help="Also learn per-target statistics (angular).")
        ] = False,
        degree: Annotated[
            int | None, typer.Option(help="Degree of the direction features (directional/fused/adaptive).")
        ] = None,
        json_out: Annotated[bool, typer.Option("--json", help="Print the model JSON.")] = False,
    ) -> None:
        """Fit an error model to every row of DATASET and write it to --out."""
        import numpy as np
        from rich.markup import escape

        from deixis.analysis.evaluate import fit_model
        from deixis.cli.common import echo_json
        from deixis.data.trials import read_trials
        from deixis.model.angular import AngularErrorModel
        from deixis.outputs import check_output

        # Before any work: the model must not land on one of the dataset's files.
        check_output(out, inputs=[dataset, *dataset.iterdir()], option="--output")
        ds = read_trials(dataset)
        model = fit_model(ds, kind=kind, rays=ray or None, per_target=per_target, degree=degree)
        model.save(out)
        data = model.to_dict()
        if json_out:
            echo_json(data)
            return
        from rich.console import Console
        from rich.table import Table

        console = Console()
        if isinstance(model, AngularErrorModel):
            table = Table(title=escape(f"{model.rays[0]}: angular error (degrees), {model.n_samples_} rows"))
            for col in ("target", "n", "theta mu", "theta sigma", "psi mu", "psi sigma"):
                table.add_column(col, justify="left" if col == "target" else "right")
            rows = [("ALL", model.n_samples_, model.mean_, model.std_)]
            rows += [(k, s.n_samples, s.mean, s.std) for k, s in model.per_target_.items()]
            for name, n, mu, sd in rows:
                m, s = np.rad2deg(mu), np.rad2deg(sd)
                table.add_row(
                    escape(name), str(n), f"{m[0]:.1f}", f"{s[0]:.1f}", f"{m[1]:.1f}", f"{s[1]:.1f}"
                )
            console.print(table)
            for note in model.notes_:
                console.print(escape(f"note: {note}"))
        else:
            console.print(escape(f"{model!r} fitted on {data.get('n_samples', '?')} rows"))
        console.print(escape(f"wrote {out}"))
