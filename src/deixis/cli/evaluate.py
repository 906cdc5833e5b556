"""``deixis evaluate``: leave-one-subject-out (or fixed-model) evaluation against every target."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    @app.command("evaluate")
    def evaluate_cmd(
        dataset: Annotated[
            Path,
            typer.Argument(
                help="A trials dataset folder (see `deixis convert`).", exists=True, file_okay=False
            ),
        ],
        ray: Annotated[
            list[str] | None,
            typer.Option("--ray", help="Ray(s) of the single-ray methods (repeatable). Default head-hand."),
        ] = None,
        model: Annotated[
            str | None, typer.Option(help="Evaluate this fitted model (JSON or preset) instead of --cv.")
        ] = None,
        cv: Annotated[
            str, typer.Option(help="subject (leave one subject out) or none (optimistic).")
        ] = "subject",
        method: Annotated[
            list[str] | None,
            typer.Option(
                "--method",
                help="Methods (repeatable): uncorrected, perpendicular, paper, directional, fused, "
                "fused-directional, adaptive. Default: all.",
            ),
        ] = None,
        p_unique: Annotated[
            float,
            typer.Option("--p-unique", help="Probability rule: unique when the best has at least this."),
        ] = 0.95,
        d_thresh: Annotated[
            float, typer.Option("--d-thresh", help="D threshold (in 2-D; scaled per model).")
        ] = 2.0,
        ratio: Annotated[float, typer.Option(help="Ratio rule: ambiguous when D1/D2 exceeds this.")] = 0.5,
        adapt_labels: Annotated[
            str,
            typer.Option(
                "--adapt-labels", help="Adaptive model learns from: asked (answered questions), all, none."
            ),
        ] = "asked",
        adapt_rule: Annotated[
            str, typer.Option("--adapt-rule", help="Rule whose non-unique decisions make the robot ask.")
        ] = "ratio",
        fused_ray: Annotated[
            list[str] | None,
            typer.Option("--fused-ray", help="Rays of the fused models (repeatable; default: 4 rays)."),
        ] = None,
        fused_degree: Annotated[
            int, typer.Option("--fused-degree", help="Direction degree of fused-directional.")
        ] = 1,
        adaptive_ray: Annotated[
            list[str] | None,
            typer.Option("--adaptive-ray", help="Rays of the adaptive model (repeatable; default: 2 rays)."),
        ] = None,
        adaptive_degree: Annotated[
            int, typer.Option("--adaptive-degree", help="Direction degree of the adaptive model.")
        ] = 1,
        directional_degree: Annotated[
            int, typer.Option("--directional-degree", help="Direction degree of the directional model.")
        ] = 1,
        markdown: Annotated[
            Path | None, typer.Option(help="Also write the results table as Markdown here.", dir_okay=False)
        ] = None,
        json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    ) -> None:
        """Resolve every trial of DATASET against all its targets and score each method and rule."""
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        from deixis.analysis.evaluate import EvalConfig, evaluate
        from deixis.analysis.tables import evaluation_markdown
        from deixis.cli.common import echo_json
        from deixis.data.trials import read_trials
        from deixis.errors import InputError
        from deixis.model.base import load_model
        from deixis.outputs import write_text

        if cv not in ("subject", "none"):
            raise InputError(f"--cv must be 'subject' or 'none', got {cv!r}")
        if adapt_labels not in ("asked", "all", "none"):
            raise InputError(f"--adapt-labels must be asked, all or none, got {adapt_labels!r}")
        if adapt_rule not in ("ratio", "threshold", "probability"):
            raise InputError(f"--adapt-rule must be ratio, threshold or probability, got {adapt_rule!r}")
        from deixis.geometry.rays import RaySpec
        from deixis.model.adaptive import DEFAULT_ADAPTIVE_RAYS
        from deixis.model.fused import DEFAULT_FUSED_RAYS

        config = EvalConfig(
            fused_rays=tuple(RaySpec.parse(r).name for r in fused_ray) if fused_ray else DEFAULT_FUSED_RAYS,
            adaptive_rays=(
                tuple(RaySpec.parse(r).name for r in adaptive_ray) if adaptive_ray else DEFAULT_ADAPTIVE_RAYS
            ),
            fused_degree=fused_degree,
            adaptive_degree=adaptive_degree,
            directional_degree=directional_degree,
            d_thresh=d_thresh,
            ratio=ratio,
            p_unique=p_unique,
            adapt_labels=adapt_labels,  # type: ignore[arg-type]
            adapt_rule=adapt_rule,  # type: ignore[arg-type]
        )
        ds = read_trials(dataset)
        fixed = load_model(model) if model is not None else None
        with Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TimeElapsedColumn(),
            transient=True,
            disable=json_out,
        ) as bar:
            task = bar.add_task("evaluating", total=None)

            def step(done: int, total: int, label: str) -> None:
                bar.update(task, completed=done, total=total, description=label)

            result = evaluate(
                ds,
                rays=ray or ["head-hand"],
                methods=method,
                model=fixed,
                cv=cv,  # type: ignore[arg-type]
                config=config,
                progress=step,
            )
        if markdown is not None:
            write_text(markdown, evaluation_markdown(result))
        if json_out:
            data = result.to_dict()
            data["dataset"] = str(dataset)
            echo_json(data)
            return
        from rich.console import Console
        from rich.table import Table

        def pct(x: float | None) -> str:
            return "-" if x is None else f"{100 * x:.1f}"

        table = Table(
            title=f"{result.protocol}: {result.n_trials} trials, {result.n_subjects} subjects, "
            f"{result.n_targets} candidate targets (headline rule; see --json for all rules)"
        )
        table.add_column("method", no_wrap=True)
        table.add_column("ray(s)", max_width=28, overflow="fold")
        table.add_column("rule", no_wrap=True)
        for col in ("top-1%", "uniq%", "amb%", "none%", "ok|uniq%", "Brier", "ECE"):
            table.add_column(col, justify="right", no_wrap=True, min_width=len(col))
        for m in result.methods:
            x = m.headline
            table.add_row(
                m.name,
                m.ray,
                m.rule,
                pct(x.accuracy_top1),
                pct(x.rate_unique),
                pct(x.rate_ambiguous),
                pct(x.rate_none),
                pct(x.accuracy_unique),
                f"{x.brier:.3f}",
                f"{x.ece:.3f}",
            )
        console = Console()
        Console(width=max(console.width, 130)).print(table)
