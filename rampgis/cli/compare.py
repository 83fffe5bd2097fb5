"""``rampgis compare``: rampgis records against an inspector's field sheet."""

from __future__ import annotations

import logging
from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["register", "compare_command"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


def compare_command(
    records: list[Path] = typer.Argument(
        ..., metavar="RECORDS",
        help="`rampgis measure --json` records, folders of them, or a GeoPackage (layer ramps)."),
    field_csv: Path = typer.Argument(
        ..., metavar="FIELD.csv",
        help="Field sheet: one row per ramp, column 'File Name' or 'ramp_id', columns A1..N2."),
    out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
    rules: str = typer.Option("caltrans", "--rules",
                              help="Rule set: caltrans, ada2010, prowag2023 or a .toml file."),
    margins: str = typer.Option("0,5,10", "--margins",
                                help="Tolerance margins, percent of each limit."),
    allow_missing: bool = typer.Option(False, "--allow-missing",
                                       help="Accept field rows that have no record."),
) -> None:
    """Compare records with field measurements, as in the paper's evaluation.

    Writes subfeatures.csv (n, mean and mean |auto - field|, min, max per A1..N2),
    features.csv (per feature: compared, conflicts, unsafe, agreement per margin),
    pairs.csv, assessments.csv, summary.json and the figures differences.png,
    conflicts.png, agreement.png into the -o folder; prints a table and a summary line.
    "unsafe" counts features the sheet fails whose value passes; "by verdict" those the
    record's own verdict passes (not failed, not review), and the ramps the sheet fails
    that the record calls compliant.
    """
    from rampgis.evaluate.compare import (
        compare_records,
        format_feature_table,
        format_summary,
        load_field_sheet,
        load_records,
        parse_margins,
        write_comparison,
    )

    try:
        margin_values = parse_margins(margins)
        field = load_field_sheet(field_csv)
        recs = load_records(records)
        cmp = compare_records(recs, field, rules=rules, margins=margin_values,
                              allow_missing=allow_missing)
        write_comparison(cmp, out)
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(code=2) from None
    for line in cmp.warnings:
        typer.secho(f"warning: {line}", err=True, fg="yellow")
    typer.echo(format_feature_table(cmp))
    typer.echo(format_summary(cmp))
    typer.echo(f"-> {out}", err=True)


def register(app: typer.Typer) -> None:
    """Add the ``compare`` subcommand to *app*."""
    app.command("compare")(compare_command)
