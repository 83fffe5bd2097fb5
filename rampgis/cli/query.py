"""``rampgis query``: the ramps of an inventory that match filters, as a table or a file."""

from __future__ import annotations

import logging
from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["register", "query_command", "TABLE_FIELDS"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Columns of the printed table (the output files keep every field).
TABLE_FIELDS: tuple[str, ...] = ("ramp_id", "status", "failed_features", "qc_pass",
                                 "A2", "B2", "C2", "L2", "lon", "lat")


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        if v != v:  # NaN
            return "—"
        return f"{v:.6f}" if abs(v) >= 90 or abs(v) < 1e-3 and v != 0 else f"{v:.2f}"
    return str(v)


def _print_table(ramps) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{len(ramps)} ramps")
    cols = [c for c in TABLE_FIELDS if c in ramps.columns]
    for c in cols:
        table.add_column(c, justify="right" if c not in ("ramp_id", "status",
                                                         "failed_features") else "left")
    for _, row in ramps.iterrows():
        table.add_row(*[_fmt(row[c]) if c not in ("lon", "lat") or row[c] != row[c]
                        else f"{row[c]:.6f}" for c in cols])
    Console(width=200).print(table)


def query_command(
    gpkg: Path = typer.Argument(..., metavar="RAMPS.gpkg",
                                help="An inventory written by rampgis assess."),
    status: str = typer.Option(
        None, "--status", help="Statuses, any of: compliant, non_compliant, review, "
                               "qc_failed (comma-separated)."),
    feature: str = typer.Option(
        None, "--feature", help="Failed features, e.g. A,C: ramps that failed any of them "
                                "(all of them with --all-features)."),
    all_features: bool = typer.Option(False, "--all-features",
                                      help="--feature needs every listed feature failed."),
    bbox: str = typer.Option(None, "--bbox", metavar="MINLON,MINLAT,MAXLON,MAXLAT",
                             help="A WGS84 box (transformed to the layer CRS)."),
    within: Path = typer.Option(None, "--within", metavar="AREA.gpkg|AREA.geojson",
                                help="Ramps inside the polygons of this layer (any CRS)."),
    near: str = typer.Option(None, "--near", metavar="LON,LAT",
                             help="Ramps within --radius of this WGS84 point."),
    radius: str = typer.Option(None, "--radius",
                               help="Radius for --near with its unit: 500m, 1km, 800ft, 0.5mi."),
    qc_pass: bool = typer.Option(None, "--qc-pass/--qc-failed",
                                 help="Only ramps that passed (or failed) quality control."),
    out: Path = typer.Option(None, "--out", "-o", metavar="OUT.gpkg|OUT.geojson|OUT.csv",
                             help="Write the selection (every field) instead of a table."),
) -> None:
    """Select ramps of an inventory; all filters must hold (AND).

    A ramp is in an area (--bbox, --within, --near) when the centroid of its outline is.
    Without -o the selection is printed as a table. No match is not an error: it says
    so and exits 0.
    """
    from rampgis.gis.query import (
        parse_bbox,
        parse_features,
        parse_lonlat,
        parse_radius_m,
        parse_statuses,
        query_file,
        write_selection,
    )

    try:
        filters = {
            "statuses": parse_statuses(status),
            "features": parse_features(feature),
            "all_features": all_features,
            "qc_pass": qc_pass,
            "bbox_lonlat": parse_bbox(bbox) if bbox is not None else None,
            "near_lonlat": parse_lonlat(near, "--near") if near is not None else None,
            "radius_m": parse_radius_m(radius) if radius is not None else None,
        }
        if (near is None) != (radius is None):
            raise typer.BadParameter("--near and --radius go together")
        if out is not None:
            from rampgis.errors import OutputError
            from rampgis.gis.query import OUTPUT_FORMATS

            if out.suffix.lower() not in OUTPUT_FORMATS:
                raise OutputError(f"{out}: unknown output format {out.suffix!r}; use .gpkg, "
                                  ".geojson or .csv")
        sel = query_file(gpkg, within_path=within, **filters)
        if out is not None:
            write_selection(sel, out)
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(code=2) from None
    if sel.empty:
        typer.echo(f"no ramp of {gpkg} matches the filters")
        if out is not None:
            typer.echo(f"-> {out} (empty)", err=True)
        return
    if out is None:
        _print_table(sel)
    else:
        typer.echo(f"{len(sel)} ramps -> {out}")


def register(app: typer.Typer) -> None:
    """Add the ``query`` subcommand to *app*."""
    app.command("query")(query_command)
