"""``rampgis report``: one PDF page per ramp of an inventory, like a CEM-5773ADE record."""

from __future__ import annotations

import logging
from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["register", "report_command"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

_HELP = """Write inspection-record PDFs (one page per ramp) from an inventory GeoPackage.

Each page holds the ramp's location (lon / lat and a locator map of its neighbours
within 150 m), a top-down figure (points by component when the inventory stores them,
corners P1-P6, reference lines coloured by pass / fail), every value A1 ... N2 with
its unit, standard error, the limit of the run's rule set and the feature's result, the
status, failed features, QC and how the record was made (rampgis version, rules, model
sha256, processed_at, source tile).

--ramp ID -o ramp.pdf writes one ramp; --all -o DIR writes DIR/<ramp_id>.pdf for every
ramp, DIR/all.pdf (every page, in index order) and DIR/index.csv.

Examples:

  rampgis report ramps.gpkg --ramp 9qc7m8xnqf -o 9qc7m8xnqf.pdf

  rampgis report ramps.gpkg --all -o reports/
"""


def report_command(
    gpkg: Path = typer.Argument(..., metavar="RAMPS.gpkg", show_default=False,
                                help="Inventory GeoPackage written by rampgis assess."),
    out: Path = typer.Option(..., "--out", "-o", show_default=False,
                             help="Output PDF (with --ramp) or output folder (with --all)."),
    ramp: str | None = typer.Option(None, "--ramp", metavar="ID",
                                    help="Report this ramp_id to one PDF."),
    all_ramps: bool = typer.Option(False, "--all",
                                   help="Report every ramp: DIR/<ramp_id>.pdf, all.pdf, "
                                        "index.csv."),
    rules: str | None = typer.Option(None, "--rules",
                                     help="Limits from this rule set (name or .toml file) "
                                          "instead of the one the inventory names; needed "
                                          "when the run used a TOML file of its own."),
    combined: bool = typer.Option(True, "--combined/--no-combined",
                                  help="With --all, also write every page into all.pdf."),
    dpi: int = typer.Option(150, "--dpi", min=50, max=600,
                            help="Resolution of the figures on the page."),
    progress: bool = typer.Option(True, "--progress/--no-progress",
                                  help="Show a progress bar (with --all)."),
) -> None:
    from rampgis.report import report_all, report_ramp

    if (ramp is None) == (not all_ramps):
        typer.secho("error: give --ramp ID (one PDF) or --all (one PDF per ramp), not "
                    f"{'both' if all_ramps else 'neither'}", err=True, fg="red")
        raise typer.Exit(2)
    try:
        if all_ramps:
            paths = report_all(gpkg, out, progress=progress, combined=combined, rules=rules,
                               dpi=dpi)
            typer.echo(f"{len(paths)} ramp reports -> {out}"
                       + (" (all.pdf, index.csv)" if combined else " (index.csv)"))
        else:
            path = report_ramp(gpkg, ramp, out, rules=rules, dpi=dpi)  # type: ignore[arg-type]
            typer.echo(f"ramp {ramp} -> {path}")
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(code=2) from None


report_command.__doc__ = _HELP


def register(app: typer.Typer) -> None:
    """Add the ``report`` subcommand to *app*."""
    app.command("report", help=_HELP)(report_command)
