"""``rampgis map``: one self-contained offline HTML web map of an inventory."""

from __future__ import annotations

import logging
from enum import StrEnum
from pathlib import Path

import typer

from rampgis.errors import RampgisError

__all__ = ["register", "map_command"]

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


class Basemap(StrEnum):
    """Base map choices."""

    none = "none"
    osm = "osm"


_HELP = """Write one self-contained HTML web map of an inventory (works offline).

Leaflet, the map script and the data are inlined, so the file opens from a USB stick
without a network. Ramps are coloured by status; a popup per ramp shows its failed
features, QC, every value A1 ... N2 with its standard error beside the rule set's limit,
pass / fail per feature, its top-down figure and a link to reports/<ramp_id>.pdf when
that file exists beside the map. The panel filters by status and by failed feature;
--visits draws the field-visit routes of a plan by day.

Examples:

  rampgis map ramps.gpkg -o map.html

  rampgis map ramps.gpkg -o map.html --visits visits.gpkg --basemap osm
"""


def map_command(
    gpkg: Path = typer.Argument(..., metavar="RAMPS.gpkg", show_default=False,
                                help="Inventory GeoPackage written by rampgis assess."),
    out: Path = typer.Option(..., "--out", "-o", metavar="MAP.html", show_default=False,
                             help="The HTML file to write (replaced if it exists)."),
    visits: Path | None = typer.Option(None, "--visits", metavar="VISITS.gpkg",
                                       help="A plan written by rampgis plan (layers "
                                            "field_visits, field_routes): routes by day."),
    basemap: Basemap = typer.Option(Basemap.none, "--basemap",
                                    help="none: tile footprints on a plain background "
                                         "(offline); osm: add OpenStreetMap tiles "
                                         "(needs a network when viewed)."),
    reports: Path | None = typer.Option(None, "--reports", metavar="DIR",
                                        help="Folder of <ramp_id>.pdf reports (rampgis "
                                             "report --all) [default: reports/ beside the "
                                             "map]; a ramp links to its file if it exists."),
    figures: bool = typer.Option(True, "--figures/--no-figures",
                                 help="Embed each ramp's top-down figure (about 13 KB a "
                                      "ramp); --no-figures for a smaller file."),
    rules: str | None = typer.Option(None, "--rules",
                                     help="Limits from this rule set (name or .toml) "
                                          "instead of the one the inventory names."),
    title: str | None = typer.Option(None, "--title", help="Page title."),
) -> None:
    from rampgis.webmap import build_map

    try:
        path = build_map(gpkg, out, visits=visits, basemap=basemap.value,
                         reports_dir=reports, figures=figures, rules=rules, title=title)
    except RampgisError as exc:
        typer.secho(f"error: {exc}", err=True, fg="red")
        raise typer.Exit(code=2) from None
    typer.echo(f"map -> {path} ({path.stat().st_size / 1e6:.1f} MB)")


map_command.__doc__ = _HELP


def register(app: typer.Typer) -> None:
    """Add ``rampgis map`` to *app*."""
    app.command("map", help=_HELP)(map_command)
