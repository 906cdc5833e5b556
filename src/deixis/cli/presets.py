"""``deixis presets``: the paper's Tables 1-2 as error-model presets."""

from __future__ import annotations

import typer

from deixis.cli.options import Json

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add ``deixis presets`` to ``app``."""

    @app.command("presets")
    def presets_cmd(
        json_out: Json = False,
    ) -> None:
        """List the presets (the paper's Tables 1-2): mean and sigma of theta and psi, degrees."""
        from deixis.cli.common import echo_json
        from deixis.model.presets import preset_names, preset_row

        rows = []
        for name in preset_names():
            _, _, (mt, st, mp, sp), notes = preset_row(name)
            rows.append(
                {
                    "name": name,
                    "theta_mean_deg": mt,
                    "theta_std_deg": st,
                    "psi_mean_deg": mp,
                    "psi_std_deg": sp,
                    "notes": notes,
                }
            )
        if json_out:
            echo_json(rows)
            return
        from rich.console import Console
        from rich.table import Table

        table = Table(title="Presets: paper Tables 1-2 (degrees)")
        for col in ("name", "theta mu", "theta sigma", "psi mu", "psi sigma", "note"):
            table.add_column(
                col, justify="left" if col in ("name", "note") else "right", no_wrap=col == "name"
            )
        for r in rows:
            table.add_row(
                str(r["name"]),
                f"{r['theta_mean_deg']:.1f}",
                f"{r['theta_std_deg']:.1f}",
                f"{r['psi_mean_deg']:.2f}",
                f"{r['psi_std_deg']:.1f}",
                "printed negative sigma, |.| used" if r["notes"] else "",
            )
        Console().print(table)
