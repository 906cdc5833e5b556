"""``deixis evaluate``: leave-one-subject-out (or fixed-model) evaluation against every target."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add ``deixis evaluate`` to ``app``."""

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
            typer.Option(
                "--ray",
                help="Ray(s) of the single-ray methods (repeatable). Default head-hand; with --model, "
                "the model's own.",
            ),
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
                help="Methods (repeatable): uncorrected, perpendicular, paper, per-target, directional, "
                "fused, fused-directional, adaptive, adaptive-nested. Default: all but adaptive-nested.",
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
        nested_ray: Annotated[
            list[str] | None,
            typer.Option(
                "--nested-ray",
                help="adaptive-nested: the rays whose pairs it chooses from (repeatable; default: 4 rays).",
            ),
        ] = None,
        nested_degree: Annotated[
            list[int] | None,
            typer.Option(
                "--nested-degree", help="adaptive-nested: the degrees it chooses from (default 0 1 2)."
            ),
        ] = None,
        markdown: Annotated[
            Path | None, typer.Option(help="Also write the results table as Markdown here.", dir_okay=False)
        ] = None,
        csv_out: Annotated[
            Path | None,
            typer.Option("--csv", help="Also write every method x rule as CSV here.", dir_okay=False),
        ] = None,
        figures: Annotated[
            Path | None,
            typer.Option(
                help="Also write figures into this folder: reliability of the probabilities, per-target "
                "accuracy and decisions, confusion between targets.",
                file_okay=False,
            ),
        ] = None,
        json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    ) -> None:
        """Resolve every trial of DATASET against all its targets and score each method and rule."""
        from rich.markup import escape
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        from deixis.analysis.evaluate import EvalConfig, evaluate
        from deixis.analysis.tables import evaluation_csv, evaluation_markdown
        from deixis.cli.common import echo_json
        from deixis.data.trials import read_trials
        from deixis.errors import InputError, OutputError
        from deixis.geometry.rays import RaySpec
        from deixis.model import load_model
        from deixis.model.adaptive import DEFAULT_ADAPTIVE_RAYS
        from deixis.model.fused import DEFAULT_FUSED_RAYS
        from deixis.outputs import check_output, write_text

        if cv not in ("subject", "none"):
            raise InputError(f"--cv must be 'subject' or 'none', got {cv!r}")
        if adapt_labels not in ("asked", "all", "none"):
            raise InputError(f"--adapt-labels must be asked, all or none, got {adapt_labels!r}")
        if adapt_rule not in ("ratio", "threshold", "probability"):
            raise InputError(f"--adapt-rule must be ratio, threshold or probability, got {adapt_rule!r}")

        def names(rays: list[str] | None, default: tuple[str, ...]) -> tuple[str, ...]:
            return tuple(RaySpec.parse(r).name for r in rays) if rays else default

        config = EvalConfig(
            fused_rays=names(fused_ray, DEFAULT_FUSED_RAYS),
            adaptive_rays=names(adaptive_ray, DEFAULT_ADAPTIVE_RAYS),
            nested_rays=names(nested_ray, DEFAULT_FUSED_RAYS),
            nested_degrees=tuple(nested_degree) if nested_degree else (0, 1, 2),
            fused_degree=fused_degree,
            adaptive_degree=adaptive_degree,
            directional_degree=directional_degree,
            d_thresh=d_thresh,
            ratio=ratio,
            p_unique=p_unique,
            adapt_labels=adapt_labels,  # type: ignore[arg-type]
            adapt_rule=adapt_rule,  # type: ignore[arg-type]
        )
        # Every output is checked before any work: writable, of the right kind, not one of the inputs.
        inputs: list[Path] = [dataset, *dataset.iterdir()]
        if model is not None and Path(model).exists():
            inputs.append(Path(model))
        files = [(p, opt) for p, opt in ((markdown, "--markdown"), (csv_out, "--csv")) if p is not None]
        for path, option in files:
            check_output(path, inputs=inputs, option=option)
        if len(files) == 2 and files[0][0].resolve() == files[1][0].resolve():
            raise OutputError(f"--markdown and --csv name the same file {files[0][0]}")
        if figures is not None:
            from deixis.analysis.evaluation_figures import is_figure

            check_output(figures, kind="folder", inputs=inputs, option="--figures", names=is_figure)
            for path, option in files:
                if path.resolve().is_relative_to(figures.resolve()):
                    raise OutputError(
                        f"{option} {path}: is inside --figures {figures}, which is replaced as a whole"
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
                bar.update(task, completed=done, total=total, description=escape(label))

            result = evaluate(
                ds,
                rays=ray or None,
                methods=method,
                model=fixed,
                cv=cv,  # type: ignore[arg-type]
                config=config,
                progress=step,
            )
        if markdown is not None:
            text = evaluation_markdown(result)
            if result.skipped:
                text += "\n" + "".join(f"- skipped {k}: {why}\n" for k, why in result.skipped)
            write_text(markdown, text)
        if csv_out is not None:
            write_text(csv_out, evaluation_csv(result))
        if figures is not None:
            from deixis.analysis.evaluation_figures import evaluation_figures

            evaluation_figures(result, figures)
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
            title=f"{escape(result.protocol)}: {result.n_trials} trials, {result.n_subjects} subjects, "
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
                escape(m.name),
                escape(m.ray),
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
        wide = Console(width=max(console.width, 130))
        wide.print(table)
        for m in result.methods:
            for note in m.notes:
                wide.print(escape(f"{m.key}: {note}"))
        for key, why in result.skipped:
            wide.print(escape(f"skipped {key}: {why}"))
